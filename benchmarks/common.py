"""Shared bits of the benchmark scripts: the artefact and machine description from the package
(intuphys_agent.reproduction.provenance, so that a benchmark's artefact and a report agree), robust
statistics, and the installed executables and test-client helpers of the ROS benchmarks.

The benchmarks import the installed packages: run them with `. scripts/env.sh` (the Makefile does).
"""
import os
import signal
import statistics
import subprocess
import time

from intuphys_agent.reproduction.provenance import (  # noqa: F401  (the benchmarks' names for them)
    commit_fields,
    cpu_model,
    git,
    git_commit,
    jsonable,
    started_at_commit,
    write_json,
)
from intuphys_agent.reproduction.provenance import machine as machine_info  # noqa: F401
from intuphys_agent.reproduction.provenance import machine_line as machine  # noqa: F401

# The commit this benchmark run starts at, read now, before any measurement (provenance.started_at_commit).
started_at_commit()


def summary(values) -> str:
    """Median and spread (min..max) of repeated measurements."""
    v = sorted(values)
    return f"{statistics.median(v):10.1f}  ({v[0]:.1f}..{v[-1]:.1f})"


def executable(pkg: str, name: str) -> str:
    """The installed `ros2 run <pkg> <name>` executable (lib/<pkg>/<name> under the package's prefix)."""
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix(pkg), "lib", pkg, name)


class Proc:
    """A node process with its output captured to a file; stopped with SIGINT, then SIGKILL."""

    def __init__(self, pkg: str, name: str, *ros_args: str, log_dir):
        self.log_path = os.path.join(log_dir, f"{name}-{time.monotonic_ns()}.log")
        self._log = open(self.log_path, "wb")
        cmd = [executable(pkg, name), *(["--ros-args", *ros_args] if ros_args else [])]
        self.popen = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)

    def stop(self, timeout: float = 10.0) -> int:
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(5)
        self._log.close()
        return self.popen.returncode


def spin_until(node, predicate, timeout=10.0, what="condition"):
    """Spin `node` until predicate() is true; a TimeoutError naming `what` after `timeout` seconds."""
    import rclpy

    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
        rclpy.spin_once(node, timeout_sec=0.05)
