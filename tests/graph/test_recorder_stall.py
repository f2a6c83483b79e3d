"""A recorder that stalls mid-run (all its threads stopped, SIGSTOP, as a starved or swapped-out
process is) still records every interaction once it runs again: the graph's writers hold what it
has not acknowledged (intuphys_sim.plumbing.qos: depth 1000). With force_command at depth 10 the bag lost 89
of 400 commands to a 3 s stall."""
import json
import os
import signal
import subprocess
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from intuphys_agent.recording import read_messages  # noqa: E402
from intuphys_sim.plumbing.ids import IdFile  # noqa: E402

from rosutil import executable, publish_times, recorded  # noqa: E402

pytestmark = pytest.mark.slow  # the whole graph, its recorder stalled

CAP = 300  # 140 interactions after the stall's 160: the recorder catches up and records on; more adds no check
STALL_AT = 100  # interactions made (the simulator's id file) when the recorder is stopped
GO_ON = 60  # interactions the graph makes while the recorder is stopped (over force_command's old depth, 10)


def run_with_a_stall(tmp_path, cap, stall_at, go_on, then_s):
    """An experiment run to `cap` whose recorder is SIGSTOPped once the graph has made `stall_at`
    interactions, until it has gone on by `go_on` more or reached the cap (both read from the simulator's
    id file, which is written before each transition is published, so a fast or slow machine stalls it
    at the same depth) and `then_s` seconds more: (run folder, summary.json, runner output, stop and
    resume times). The trigger was the bag's count of agent_status once: the bag is written in chunks,
    and on a fast day the run had reached its cap before the bag showed the count."""
    cmd = [str(executable("intuphys_agent", "experiment")), "--runs-dir", str(tmp_path / "runs"), "--quiet",
           "--max-interactions", str(cap), "--no-stop-at-full-coverage"]
    run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        run_dir, pid, ids = None, None, None
        while time.monotonic() < deadline and run.poll() is None and ids is None:
            dirs = list((tmp_path / "runs").glob("*"))
            if dirs and (dirs[0] / "state" / "simulator.id").is_file():
                run_dir = dirs[0]
                ps = subprocess.run(["pgrep", "-af", "intuphys_agent/recorder"], capture_output=True, text=True).stdout
                found = [int(line.split()[0]) for line in ps.splitlines() if str(run_dir) in line]
                if found:
                    (pid,) = found
                    ids = IdFile(str(run_dir / "state" / "simulator.id"))
                    break
            time.sleep(0.1)
        assert ids is not None and run.poll() is None, "the run did not get going"
        while ids.read().interaction < stall_at and time.monotonic() < deadline and run.poll() is None:
            time.sleep(0.005)
        os.kill(pid, signal.SIGSTOP)
        stopped = time.time_ns()
        at_stop = ids.read().interaction
        assert stall_at <= at_stop < cap, (f"the recorder was stopped at interaction {at_stop}, "
                                           f"not in [{stall_at}, {cap})")
        target, until = min(at_stop + go_on, cap), time.monotonic() + 90
        while ids.read().interaction < target and time.monotonic() < until and run.poll() is None:
            time.sleep(0.05)
        assert ids.read().interaction >= target, f"the graph did not go on by {go_on} interactions in 90 s"
        ids.close()
        time.sleep(then_s)
        resumed = time.time_ns()
        os.kill(pid, signal.SIGCONT)
        out, _ = run.communicate(timeout=180)
    finally:
        if run.poll() is None:
            run.kill()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["outcome"] == "interaction cap" and summary["interactions"] == cap, (summary, out[-2000:])
    return run_dir, summary, out, stopped, resumed


def all_recorded_once(run_dir, cap):
    from rclpy.serialization import deserialize_message

    from intuphys_msgs.msg import AgentStatus

    status = [deserialize_message(m.data, AgentStatus).interactions
              for m in read_messages(run_dir / "recording", topics=["/agent_status"])]
    assert status == list(range(1, cap + 1))
    counts = recorded(run_dir)
    for topic in ("/force_command", "/transition", "/prediction_loss", "/intrinsic_reward"):
        assert counts.get(topic, 0) == cap, (topic, counts)
    # scene_state is latched at depth 1 (a late joiner must get only the state the simulator waits
    # on): a stalled recorder keeps the newest of the states published meanwhile, not all of them.
    assert 0 < counts["/scene_state"] <= cap + 1


def test_a_stalled_recorder_loses_nothing_of_the_interactions(tmp_path):
    run_dir, summary, out, stopped, resumed = run_with_a_stall(tmp_path, CAP, STALL_AT, GO_ON, 0.5)
    # The stall mattered: the graph went on meanwhile (lockstep does not wait on the recorder), by
    # more interactions than the old depth of force_command (10); the actor's own publish times of
    # agent_status say when.
    during = [t for t in publish_times(run_dir, "/agent_status") if stopped <= t <= resumed]
    assert len(during) > 50, len(during)
    all_recorded_once(run_dir, CAP)
    assert summary["recording"]["confirmed"] is True, summary["recording"]


def test_a_recorder_stalled_through_the_end_still_gets_it_all(tmp_path):
    """The run reaches its cap while the recorder is stopped: the runner waits for the recorder's
    counts (/diagnostics) before it stops the nodes, whose writers hold what it has not taken. Without
    the wait an 8 s stall through the end of a 400-interaction run kept 183 of 400 commands."""
    cap = 300
    run_dir, summary, out, stopped, resumed = run_with_a_stall(tmp_path, cap, cap - 40, 40, 4.0)
    last = max(publish_times(run_dir, "/agent_status"))
    assert last < resumed, "the run did not end during the stall"
    all_recorded_once(run_dir, cap)
    check = summary["recording"]
    assert check["confirmed"] is True and check["waited_seconds"] > 1.0, check
    assert "waiting for the recorder" in out and "caught up" in out, out[-2000:]
