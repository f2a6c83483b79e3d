"""Helpers for node tests: start installed executables as real processes, wait on topics.

Every process started here inherits this test process's ROS_DOMAIN_ID and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (set in conftest.py).
"""
from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
INSTALL = ROOT / "ros_ws" / "install"
SOURCES = (ROOT / "ros_ws" / "src" / "intuphys_agent", ROOT / "ros_ws" / "src" / "intuphys_sim")


def source_env(*first) -> dict:
    """This process's environment with `first` and the source packages ahead on PYTHONPATH: a Python child
    imports what the test process imports (the source tree: pytest.ini's pythonpath), not the install."""
    rest = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return {**os.environ, "PYTHONPATH": os.pathsep.join([*map(str, first), *map(str, SOURCES), *rest])}


def run_script(rel: str, *args, timeout: float = 300, check: bool = True) -> subprocess.CompletedProcess:
    """A repository script (e.g. "benchmarks/bench_envs.py") run to its end as users run it, in its own
    process on the source tree (source_env): its output as text; with `check`, a failure fails the test
    with that output. Tests run scripts this way and never import them (issue 39)."""
    out = subprocess.run([sys.executable, str(ROOT / rel), *map(str, args)], capture_output=True, text=True,
                         timeout=timeout, env=source_env(), cwd=ROOT)
    if check:
        assert out.returncode == 0, f"{rel} exited with {out.returncode}:\n{out.stdout}\n{out.stderr}"
    return out


def executable(pkg: str, name: str) -> pathlib.Path:
    """The `ros2 run <pkg> <name>` executable of the colcon install (lib/<pkg>/<name>)."""
    path = INSTALL / pkg / "lib" / pkg / name
    if not path.is_file():
        raise FileNotFoundError(f"{path} missing: run `make setup` (colcon build) first")
    return path


def experiment(runs_dir: pathlib.Path, *args, timeout=240):
    """One run of the installed `experiment` into runs_dir (which must hold no other run):
    (its run folder, the runner's stdout); a failed run fails the test with the runner's output."""
    cmd = [str(executable("intuphys_agent", "experiment")), "--runs-dir", str(runs_dir), "--quiet", *map(str, args)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stdout + out.stderr
    (run_dir,) = [p for p in pathlib.Path(runs_dir).iterdir() if p.is_dir()]
    return run_dir, out.stdout


class Proc:
    """A node process with its output captured to a file; stopped with SIGINT, then SIGKILL."""

    def __init__(self, pkg: str, name: str, *ros_args: str, log_dir: pathlib.Path, args=()):
        self.log_path = log_dir / f"{name}-{time.monotonic_ns()}.log"
        self._log = open(self.log_path, "wb")
        cmd = [str(executable(pkg, name)), *args]
        if ros_args:
            cmd += ["--ros-args", *ros_args]
        self.popen = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, sig=signal.SIGINT, timeout=10.0) -> int:
        if self.alive():
            os.killpg(self.popen.pid, sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(5)
        self._log.close()
        return self.popen.returncode


def spin_until(node, predicate, timeout=10.0, what="condition"):
    """Spin `node` until predicate() is true; fail with `what` after `timeout` seconds."""
    import rclpy

    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
        rclpy.spin_once(node, timeout_sec=0.05)


def publish_times(run_dir: pathlib.Path, topic: str) -> list[int]:
    """The publishers' own send times [ns] (MCAP publish_time: the source timestamp) of a topic in a
    run's recording, in file order."""
    from mcap.reader import make_reader

    out = []
    for f in sorted((run_dir / "recording").glob("*.mcap")):
        with open(f, "rb") as h:
            out += [m.publish_time for _, _, m in make_reader(h).iter_messages(topics=[topic], log_time_order=False)]
    return out


def recorded(run_dir: pathlib.Path) -> dict:
    """Messages per topic in a run's recording so far (a bag being written: read through, truncated)."""
    import warnings

    from intuphys_agent.recording import topic_counts

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return topic_counts(run_dir / "recording")


class Launched:
    """The processes of a launch, each in its own session (as launch starts them), logs to files."""

    def __init__(self, launch, log_dir: pathlib.Path, cwd: pathlib.Path):
        self.procs = {}
        try:
            for p in launch.processes:
                log = open(log_dir / f"{p.executable}.log", "wb")
                self.procs[p.executable] = (subprocess.Popen(p.cmd, stdout=log, stderr=subprocess.STDOUT, cwd=cwd,
                                                             start_new_session=True), log)
        except BaseException:
            self.stop()  # none left behind
            raise

    def log(self, name) -> str:
        popen, log = self.procs[name]
        if not log.closed:
            log.flush()
        return pathlib.Path(log.name).read_text(errors="replace")

    def dead(self) -> list:
        return [n for n, (popen, _) in self.procs.items() if popen.poll() is not None]

    def stop(self) -> dict:
        """SIGINT to each (what launch sends on shutdown), SIGKILL after 15 s; the exit codes."""
        for popen, _ in self.procs.values():
            if popen.poll() is None:
                os.killpg(popen.pid, signal.SIGINT)
        deadline = time.monotonic() + 15
        for popen, log in self.procs.values():
            try:
                popen.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(popen.pid, signal.SIGKILL)
                popen.wait(5)
            log.close()
        return {n: popen.returncode for n, (popen, _) in self.procs.items()}
