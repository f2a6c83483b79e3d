"""A recorder that stalls mid-run (all its threads stopped, SIGSTOP, as a starved or swapped-out
process is) still records every interaction once it runs again: the graph's writers hold what it
has not acknowledged (intuphys_sim.qos: depth 1000). With force_command at depth 10 the bag lost 89
of 400 commands to a 3 s stall."""
import json
import os
import signal
import subprocess
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from intuphys_agent.mcap_log import read_messages  # noqa: E402
from rosutil import executable, publish_times, recorded  # noqa: E402

CAP = 600
STALL_AT = 100  # agent_status messages in the bag before the recorder is stopped
STALL_S = 4.0


def test_a_stalled_recorder_loses_nothing_of_the_interactions(tmp_path):
    from intuphys_msgs.msg import AgentStatus
    from rclpy.serialization import deserialize_message

    cmd = [str(executable("intuphys_agent", "experiment")), "--runs-dir", str(tmp_path / "runs"), "--quiet",
           "--max-interactions", str(CAP), "--no-stop-at-full-coverage"]
    run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        run_dir = None
        while time.monotonic() < deadline and run.poll() is None:
            dirs = list((tmp_path / "runs").glob("*"))
            if dirs and (dirs[0] / "recording").is_dir():
                run_dir = dirs[0]
                if recorded(run_dir).get("/agent_status", 0) >= STALL_AT:
                    break
            time.sleep(0.2)
        assert run_dir is not None and run.poll() is None, "the run did not get going"
        ps = subprocess.run(["pgrep", "-af", "intuphys_agent/recorder"], capture_output=True, text=True).stdout
        (pid,) = [int(line.split()[0]) for line in ps.splitlines() if str(run_dir) in line]
        os.kill(pid, signal.SIGSTOP)
        stopped = time.time_ns()
        time.sleep(STALL_S)
        resumed = time.time_ns()
        os.kill(pid, signal.SIGCONT)
        out, _ = run.communicate(timeout=180)
    finally:
        if run.poll() is None:
            run.kill()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["outcome"] == "interaction cap" and summary["interactions"] == CAP, (summary, out[-2000:])
    status = [deserialize_message(m.data, AgentStatus).interactions
              for m in read_messages(run_dir / "recording", topics=["/agent_status"])]
    # The stall mattered: the graph went on meanwhile (lockstep does not wait on the recorder), by
    # more interactions than the old depth of force_command (10); the actor's own publish times of
    # agent_status say when.
    during = [t for t in publish_times(run_dir, "/agent_status") if stopped <= t <= resumed]
    assert len(during) > 50, len(during)
    assert status == list(range(1, CAP + 1))
    counts = recorded(run_dir)
    for topic in ("/force_command", "/transition", "/prediction_loss", "/intrinsic_reward"):
        assert counts.get(topic, 0) == CAP, (topic, counts)
    # scene_state is latched at depth 1 (a late joiner must get only the state the simulator waits
    # on): a stalled recorder keeps the newest of the states published meanwhile, not all of them.
    assert 0 < counts["/scene_state"] <= CAP + 1
