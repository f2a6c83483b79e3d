"""The real ROS 2 Jazzy command line tools (ros2cli, launch, launch_ros), when a build of them is given.

They are not on the package registries, and users run exactly those, so the project is checked with
them: build them outside the repository from the public ros2 `jazzy` sources (the recipe:
../shared/real-ros2cli/README.md, or docs: "Checking with the real ROS 2 tools"), then

    INTUPHYS_REAL_ROS2=<that build folder> make test

Without the variable every test that needs them is skipped, with this reason.
"""
from __future__ import annotations

import functools
import os
import pathlib
import signal
import subprocess
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
VARIABLE = "INTUPHYS_REAL_ROS2"
REASON = (f"the real ros2cli / launch / launch_ros are not installable here: set {VARIABLE} to a build of them "
          "(docs: checking with the real ROS 2 tools) to run these tests")


def folder() -> pathlib.Path | None:
    value = os.environ.get(VARIABLE)
    return pathlib.Path(value) if value else None


needs_real_ros2 = pytest.mark.skipif(folder() is None, reason=REASON)


@functools.lru_cache(maxsize=None)
def _sourced() -> dict:
    """The environment of a shell that sourced the project's scripts/env.sh and the build's env.sh."""
    build = folder()
    if not (build / "env.sh").is_file():
        pytest.fail(f"{VARIABLE}={build}: no env.sh there (is it a real-ros2cli build folder?)")
    script = f'set +u; . "{ROOT}/scripts/env.sh"; R2W="{build}"; . "{build}/env.sh"; env -0'
    out = subprocess.run(["bash", "-c", script], capture_output=True, check=True).stdout
    return dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)


def env(**extra) -> dict:
    """That environment on this test process's own domain, DDS on this host, plus `extra`."""
    e = dict(_sourced())
    e.update(ROS_DOMAIN_ID=os.environ["ROS_DOMAIN_ID"], ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
             PYTHONUNBUFFERED="1")
    e.update({k: str(v) for k, v in extra.items()})
    return e


def run(cmd: list[str], timeout: float = 60, cwd=None, **extra) -> subprocess.CompletedProcess:
    """A real `ros2 ...` command to its end: (returncode, stdout + stderr as text)."""
    return subprocess.run(cmd, env=env(**extra), cwd=cwd, capture_output=True, text=True, timeout=timeout)


class Started:
    """A long-running real command (`ros2 launch`, `ros2 run`) in its own process group, as a terminal
    starts it, so that SIGINT reaches launch and every node, as Ctrl-C would; output to a file."""

    def __init__(self, cmd: list[str], log: pathlib.Path, cwd=None, env_extra=None):
        self.cmd, self.log_path = cmd, log
        self._log = open(log, "wb")
        self.popen = subprocess.Popen(cmd, env=env(**(env_extra or {})), cwd=cwd, stdout=self._log,
                                      stderr=subprocess.STDOUT, start_new_session=True)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait_for(self, text: str, timeout: float) -> float:
        """Seconds until `text` is in the output (fails the test on a timeout or an early exit)."""
        t0 = time.monotonic()
        while text not in self.output():
            if self.popen.poll() is not None:
                pytest.fail(f"{' '.join(self.cmd)} exited with {self.popen.returncode} before {text!r}:\n"
                            + self.output()[-4000:])
            if time.monotonic() - t0 > timeout:
                pytest.fail(f"no {text!r} within {timeout} s from {' '.join(self.cmd)}:\n" + self.output()[-4000:])
            time.sleep(0.1)
        return time.monotonic() - t0

    def wait(self, timeout: float) -> int:
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            pytest.fail(f"{' '.join(self.cmd)} did not end within {timeout} s:\n" + self.output()[-4000:])

    def stop(self, timeout: float = 30) -> int:
        """Ctrl-C (SIGINT to the group), SIGKILL after `timeout` s; the exit code."""
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(5)
        self._log.close()
        return self.popen.returncode
