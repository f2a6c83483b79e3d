"""The kill matrix: SIGKILL each of the five nodes of a real run in turn (the installed
`experiment` with --respawn restarts it) and check that the run still reaches full
coverage, that nothing learned is lost beyond the last checkpoint, and that the
recording holds every transition or names the gap. (It replaced two tests that killed the actor
and the predictor of a graph of separate processes: the checks of both are here.)

One run of three_objects / 27 actions until full coverage, which the runner detects
and stops at by itself: it cannot come before K = 162 interactions (the no-ROS loop's
default runs, 92 of them in docs/bench/default_*.json, took 185 to 588), while the five kills
are over by about 90 (30, then 10 past each restart). Each node is killed once, after the
graph has gone 10 interactions past the previous restart.
"""
import json
import os
import re
import signal
import subprocess
import time
import warnings

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from rosbags.highlevel import AnyReader  # noqa: E402

from intuphys_agent.recording import IdSet, interaction_id, read_messages, topic_counts  # noqa: E402

from rosutil import executable, spin_until  # noqa: E402

pytestmark = pytest.mark.slow  # the whole graph, each node killed in turn

ORDER = ["actor", "predictor", "motivator", "simulator", "recorder"]
EVERY = 10  # checkpoint_every of the learning nodes
PAST = 10  # interactions past a restart before the next kill
CAP = 3000  # not reached: the run stops at full coverage


def pids(run_dir, name):
    pkg = "intuphys_sim" if name == "simulator" else "intuphys_agent"
    out = subprocess.run(["pgrep", "-f", f"lib/{pkg}/{name} .*{run_dir}"], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def test_every_node_killed_in_turn_the_run_still_covers_and_the_recording_names_its_gap(ros, tmp_path):
    from rclpy.node import Node

    from intuphys_msgs.msg import AgentStatus

    extra = tmp_path / "extra.yaml"
    extra.write_text(yaml.safe_dump({
        "actor": {"ros__parameters": {"checkpoint_every": EVERY, "reward_timeout": 1.0}},
        "predictor": {"ros__parameters": {"checkpoint_every": EVERY}},
        "motivator": {"ros__parameters": {"checkpoint_every": EVERY}},
        "recorder": {"ros__parameters": {"flush_period": 0.2}},
    }))
    runs = tmp_path / "runs"
    runs.mkdir()
    cmd = [str(executable("intuphys_agent", "experiment")), "--runs-dir", str(runs), "--quiet", "--respawn", "1",
           "--scene", "three_objects", "--actions", "27", "--max-interactions", str(CAP),
           "--params", str(extra), "--timeout", "150"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    node = Node("kill_matrix")
    status = []  # (monotonic time, interactions)
    node.create_subscription(AgentStatus, "agent_status", lambda m: status.append((time.monotonic(), m.interactions)),
                             100)

    def latest():
        return status[-1][1] if status else 0

    actor_after = []  # interactions the restarted actor reported
    killed_at = {}
    try:
        spin_until(node, lambda: latest() >= 30, 90, "30 interactions")
        (run_dir,) = list(runs.iterdir())
        for name in ORDER:
            (old,) = pids(run_dir, name)
            killed_at[name] = latest()
            os.kill(old, signal.SIGKILL)
            spin_until(node, lambda: pids(run_dir, name) not in ([], [old]), 20, f"the runner restarting the {name}")
            mark = len(status)
            spin_until(node, lambda: any(n >= killed_at[name] + PAST for _, n in status[mark:]), 60,
                       f"{PAST} interactions past {killed_at[name]} after the {name} restart")
            if name == "actor":
                actor_after = [n for _, n in status[mark:]]
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=60)
        node.destroy_node()
    assert proc.returncode == 0, out

    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["outcome"] == "full coverage", summary
    assert summary["action_coverage"] == 1.0 and summary["full_coverage_at"] >= 3 * 2 * 27, summary
    assert summary["full_coverage_at"] > killed_at["recorder"], "coverage was completed after the last kill"
    assert sorted(r["node"] for r in summary["restarts"]) == sorted(ORDER), summary["restarts"]
    assert all(r["exit_code"] == -signal.SIGKILL for r in summary["restarts"])
    report = (run_dir / "report.md").read_text()
    assert all(f"{name} at " in report for name in ORDER)

    logs = {name: (run_dir / "logs" / f"{name}.log").read_text() for name in ORDER}
    for name in ("actor", "predictor", "motivator"):
        assert "resumed from" in logs[name], f"the restarted {name} started from its checkpoint"
    # The interaction in flight when the predictor or the motivator died lost its reward: the actor
    # (its log holds both of its processes) said so and went on, instead of waiting for good.
    assert re.search(r"no (reward|next state) for interaction \d+ after .*going on without it", logs["actor"]), (
        logs["actor"][-3000:])
    # Nothing the actor learned is lost beyond its last checkpoint, and it goes on from there.
    resumed = int(re.search(r"resumed from \S+: (\d+) interactions", logs["actor"]).group(1))
    assert resumed > killed_at["actor"] - 2 * EVERY, (resumed, killed_at["actor"])
    assert actor_after and min(actor_after) >= resumed, (resumed, actor_after[:5])
    # The restarted simulator continued the run's interaction ids instead of starting again at 0.
    starts = re.findall(r" N(?:, from episode (\d+))?(?:, sim time from ([\d.]+) s)?; waiting for interaction (\d+)",
                        logs["simulator"])
    waits = [int(w) for _, _, w in starts]  # its start lines
    assert len(waits) == 2 and waits[0] == 0 and waits[1] > killed_at["simulator"], waits
    # ... and its episodes (with reset_jitter each is a layout): stationary, an episode per interaction, so
    # it begins the episode of its first id, not episode 0 again; and its sim time goes on (a frame a push)
    assert starts[0][:2] == ("", "") and starts[1][0] == str(waits[1]), starts
    # a frame (1/30 s) per push of its predecessor: /clock did not begin again at 0
    assert 0 < float(starts[1][1]) <= waits[1] / 30 + 1e-3, starts
    assert "continuing the bag" in logs["recorder"]

    bag = run_dir / "recording"
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["recording_0.mcap", "recording_1.mcap"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the killed file was closed by the restarted recorder
        ids = [interaction_id(m.data) for m in read_messages(bag, ["transition"])]
        counts = topic_counts(bag)
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]} == counts
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections if c.topic == "/transition"}
        assert counts == {"/transition": len(ids)}
    assert len(set(ids)) == len(ids), "no interaction id used twice, not even across the simulator restart"
    assert ids[0] == 0 and ids == sorted(ids)
    missing = sorted(set(range(ids[-1] + 1)) - set(ids))
    custom = meta["custom_data"]
    assert IdSet.parse(custom["intuphys.transition_gap"]) == IdSet((k, k) for k in missing), "the gap is named exactly"
    # ... and it lies where no recorder ran (between the last id of the killed file and the first of the
    # next), or right before the restarted simulator's first id: a SIGKILLed writer's last samples can
    # reach some readers and not others (no retransmission after its death), and the recorder then
    # names them. Its id file (simulator parameter id_file) keeps the restart from reusing them.
    first = IdSet.parse(custom["intuphys.transition_ids.recording_0.mcap"]).ranges()
    second = IdSet.parse(custom["intuphys.transition_ids.recording_1.mcap"]).ranges()
    at_sim_restart, k = set(), waits[1] - 1
    while k in missing:
        at_sim_restart.add(k)
        k -= 1
    # Never from the restarted simulator's first id on: its publisher is a new DDS writer, and a reader
    # that has not matched it yet would miss its first samples (reliable, volatile: no history for a late
    # match; seen once in CI on AMD EPYC, ids 85..98 after a restart at 85). The simulator takes commands
    # only once its transition_readers (predictor, motivator, monitor, recorder) have matched it.
    assert "publishing anyway" not in logs["simulator"], logs["simulator"][-2000:]
    assert all(first[-1][1] < k < second[0][0] or k in at_sim_restart for k in missing), (
        missing, first[-1], second[0], waits)
