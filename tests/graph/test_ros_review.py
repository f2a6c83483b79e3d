"""Findings of the ROS 2 review, each as a test against real processes: use_sim_time, SIGTERM,
a launch that ends when the actor is done, one time base per recording."""
import signal
import time

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from intuphys_msgs.msg import AgentStatus  # noqa: E402

from rosutil import Proc, spin_until  # noqa: E402

ORDER = [("intuphys_agent", "recorder"), ("intuphys_sim", "simulator"), ("intuphys_agent", "predictor"),
         ("intuphys_agent", "motivator"), ("intuphys_agent", "actor")]


def graph(tmp_path, **sections):
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({name: {"ros__parameters": dict(p)} for name, p in sections.items()}))
    return {name: Proc(pkg, name, "--params-file", str(params), log_dir=tmp_path) for pkg, name in ORDER}


def stop_all(procs):
    for name in ("actor", "motivator", "predictor", "simulator", "recorder"):
        procs[name].stop()


@pytest.mark.slow
def test_use_sim_time_runs_and_the_actor_exits_when_done(ros, tmp_path):
    """use_sim_time:=true used to deadlock: the actor's timer ran on /clock, which moves only when it acts.
    With exit_when_done the actor leaves with status 0 at the cap, so `ros2 launch` can end the run."""
    from rclpy.node import Node

    sim_time = {"use_sim_time": True}
    procs = graph(tmp_path, simulator=sim_time, predictor=sim_time, motivator=sim_time,
                  recorder={**sim_time, "output": str(tmp_path / "bag")},
                  actor={**sim_time, "max_interactions": 40, "exit_when_done": True})
    node = Node("sim_time_watcher")
    status = []
    node.create_subscription(AgentStatus, "agent_status", status.append, 100)
    try:
        spin_until(node, lambda: status and status[-1].interactions >= 40, 90, "40 interactions on sim time")
        procs["actor"].popen.wait(20)
        assert procs["actor"].popen.returncode == 0, procs["actor"].output()[-2000:]
        assert "done: the interaction cap" in procs["actor"].output()
        # Its last status is the 40th, once: no repeat with a NaN reward.
        assert [s.interactions for s in status].count(40) == 1 and 0.0 <= status[-1].last_reward <= 1.0
        # The stamps are the simulation's (seconds since the scene started), not the wall clock's.
        assert all(0 < s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 < 3600 for s in status)
    finally:
        node.destroy_node()
        stop_all(procs)


@pytest.mark.parametrize("pkg, name", [("intuphys_sim", "simulator"), ("intuphys_agent", "motivator"),
                                       ("intuphys_agent", "predictor"), ("intuphys_agent", "actor")])
def test_an_idle_node_stops_on_sigterm_as_on_sigint(ros, tmp_path, pkg, name):
    """A Python SIGTERM handler could not run while the executor waited in rcl: an idle simulator was
    still alive 5 s after SIGTERM. Sent to the process alone, as systemd, docker stop or a dying
    runner's PR_SET_PDEATHSIG do."""
    ckpt = tmp_path / "ckpt"
    p = Proc(pkg, name, "-p", f"checkpoint_dir:={ckpt}" if name != "simulator" else "frame_id:=world",
             log_dir=tmp_path)
    try:
        if name == "simulator":
            spin_until_log(p, "waiting", 30)
        else:
            # A node that answers a service is past run_nodes' signal setup. A fixed 3 s wait was not: on
            # a loaded machine (CI) an agent node was still importing torch, and SIGTERM's default killed it.
            spin_until_spinning(p, name, 60)
        t0 = time.monotonic()
        p.popen.send_signal(signal.SIGTERM)
        p.popen.wait(5)
        assert p.popen.returncode == 0 and time.monotonic() - t0 < 5
        if name == "motivator":
            assert (ckpt / "motivator.json").is_file(), "its last checkpoint was written on the way out"
        assert "Failed to publish log message to rosout" not in p.output()
    finally:
        p.stop()  # SIGINT, then SIGKILL: no node outlives a failed test


def spin_until_log(proc, text, timeout):
    """Wait for a line in the node's log."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in proc.output():
            return
        assert proc.alive(), proc.output()
        time.sleep(0.1)
    raise TimeoutError(f"no {text!r} in the log")


def spin_until_spinning(proc, name, timeout):
    """Wait until the node answers a parameter service call, i.e. its executor spins (past run_nodes'
    signal setup, node construction and checkpoint loading)."""
    from rcl_interfaces.srv import ListParameters
    from rclpy.node import Node

    watcher = Node("sigterm_watcher")
    client = watcher.create_client(ListParameters, f"/{name}/list_parameters")
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            assert proc.alive(), proc.output()
            if client.wait_for_service(timeout_sec=0.5):
                future = client.call_async(ListParameters.Request())
                rclpy.spin_until_future_complete(watcher, future, timeout_sec=2.0)
                if future.done() and future.result() is not None:
                    return
        raise TimeoutError(f"{name} never answered /{name}/list_parameters")
    finally:
        watcher.destroy_client(client)
        watcher.destroy_node()
