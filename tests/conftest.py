"""Test setup shared by every layer.

The pure-Python modules are imported from the source tree (pytest.ini's pythonpath, so an
edit is tested without a rebuild); node tests start the installed executables of the colcon
workspace. `make test` runs scripts/setup.sh first, which builds that workspace.
"""
import os

import pytest

# DDS discovery stays on this host, and this test process gets its own domain id
# so that parallel runs never cross-talk (ids 1..100 are free of the default 0);
# set before any test imports rclpy.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)


def pytest_collection_modifyitems(items):
    """A test that needs the shared graph run (graph_run300, also through another fixture) is slow, whatever
    it asserts itself: `make test-fast` (-m "not slow") must never start that graph through a fixture."""
    for item in items:
        if "graph_run300" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="module")
def ros():
    """rclpy initialised for the tests of one module (a test client node lives in this process)."""
    import rclpy

    rclpy.init()
    yield
    rclpy.shutdown()


@pytest.fixture(scope="session")
def graph_run300(tmp_path_factory):
    """One recorded run of the real graph (installed `experiment`), 300 interactions, seed 1, shared by
    the end-to-end tests and the offline-training tests (each graph start costs tens of seconds here),
    and fitted offline afterwards with the `transfer` preset:
    (run folder, the runner's stdout). The recorder writes small chunks, so that a truncated copy
    still holds whole chunks. Tests read it; one that must change it works on a copy."""
    from rosutil import experiment

    tmp = tmp_path_factory.mktemp("e2e")
    params = tmp / "params.yaml"
    params.write_text("recorder:\n  ros__parameters:\n    chunk_size: 16384\n    flush_period: 0.5\n")
    # --fit-offline transfer: the one-command "explore with the default, fit for transfer" (test_graph.py)
    return experiment(tmp / "runs", "--max-interactions", "300", "--seed", "1", "--no-stop-at-full-coverage",
                      "--params", params, "--fit-offline", "transfer")
