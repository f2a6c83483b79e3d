"""End to end: the real graph in separate processes (localhost only, this test's domain id).

The experiment runner is started as the installed `experiment` executable, so
this is exactly what `make run` does, on a small cap.
"""
import json
import os
import pathlib
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402

from intuphys_agent.recording import read_messages, topic_counts  # noqa: E402

from rosutil import executable, experiment  # noqa: E402

TOPICS = ["/scene_state", "/force_command", "/transition", "/prediction_loss", "/intrinsic_reward",
          "/agent_status", "/markers", "/clock"]


def csv_rows(path):
    import csv

    return list(csv.DictReader(open(path)))


def test_run_folder_is_complete(graph_run300):
    run_dir, stdout = graph_run300
    for name in ("params.yaml", "metrics.csv", "losses.csv", "coverage.png", "loss.png", "report.md",
                 "summary.json", "checkpoints/actor.pt", "checkpoints/predictor.pt", "checkpoints/motivator.json",
                 "recording/metadata.yaml"):
        assert (run_dir / name).exists(), name
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["interactions"] == 300 and summary["outcome"] == "interaction cap"
    params = yaml.safe_load((run_dir / "params.yaml").read_text())
    assert params["/**/actor"]["ros__parameters"]["seed"] == 1
    assert "report:" in stdout


def test_fit_offline_leaves_a_predictor_with_the_presets_options_and_the_run_as_it_was(graph_run300):
    """`--fit-offline transfer`: after the run, a new predictor with reach 0.23 and the pair frame is
    fitted on the run's recording (train_offline's defaults) and saved beside the run; the run's own
    predictor, which drove the rewards, keeps the default options; summary.json and report.md say
    which epoch was kept and what it scores on the validation split."""
    from intuphys_agent.core.roles import PredictorRole

    run_dir, stdout = graph_run300
    assert "fitting a predictor offline on the recording, --preset transfer" in stdout
    summary = json.loads((run_dir / "summary.json").read_text())
    (fit,) = summary["offline_fits"]
    assert fit["preset"] == "transfer" and pathlib.Path(fit["checkpoint"]) == run_dir / "predictor_offline_transfer.pt"
    detail = json.loads((run_dir / "offline_transfer.json").read_text())
    # held out by distinct transition (issue 42): a fifth of the distinct pushes, with every copy
    assert detail["transitions"] == fit["transitions"] == 300 and detail["train"] + detail["val"] == 300
    assert detail["val_distinct"] == fit["val_distinct"] == round(0.2 * detail["distinct"]) >= 5
    assert detail["shared_distinct"] == 0 and fit["box_pushes"] == 300 and fit["box_pushed_position_error_m"] > 0
    assert detail["bags"][0]["path"] == str(run_dir / "recording")
    assert fit["kept_epoch"] == detail["kept_epoch"] >= 1 and fit["epochs_run"] == detail["epochs_run"]
    assert fit["val_position_error_m"] == detail["after"]["pos_err_m"] < detail["before"]["pos_err_m"]
    fitted = PredictorRole.load(run_dir / "predictor_offline_transfer.pt")
    assert (fitted.config.predictor.frame, fitted.config.predictor.reach) == ("pair", 0.23)
    assert fitted.interactions == detail["train"] and fitted.config.seed == 1
    online = PredictorRole.load(run_dir / "checkpoints" / "predictor.pt")
    assert (online.config.predictor.frame, online.config.predictor.reach) == ("world", 0.0)
    assert summary["preset"] == "none"
    report = (run_dir / "report.md").read_text()
    assert (f"fitted offline, `--preset transfer`: `predictor_offline_transfer.pt` (300 transitions, kept epoch "
            f"{fit['kept_epoch']} of {fit['epochs_run']}") in report


def test_coverage_rises_and_loss_falls(graph_run300):
    run_dir, _ = graph_run300
    rows = csv_rows(run_dir / "metrics.csv")
    triples = [float(r["triples_tried"]) for r in rows]
    assert triples[-1] > triples[0] and triples[-1] > 0.5
    assert np.all(np.diff(triples) >= 0), "coverage never goes down"
    losses = [float(r["loss"]) for r in csv_rows(run_dir / "losses.csv")]
    assert len(losses) == 300
    # The loss of the *chosen* push need not fall: curiosity seeks the pushes it predicts worst, and on
    # some machines (AMD EPYC, seed 1) the late mean and median stay near the early ones. What learning
    # shows is that pushes seen before are predicted well: by the end a quarter of the chosen pushes
    # cost less than half the typical early (novel) push. A predictor that does not learn fails this.
    assert np.percentile(losses[-100:], 25) < 0.5 * np.median(losses[:50])


def test_mcap_holds_every_topic_with_matching_counts(graph_run300):
    run_dir, _ = graph_run300
    counts = topic_counts(run_dir / "recording")
    assert set(TOPICS) <= set(counts)
    # 300 interactions learned; a reward lost under load (the actor logs it and goes on) costs one
    # more command: the log says how many, and the counts must match exactly.
    lost = (run_dir / "logs" / "actor.log").read_text().count("going on without it")
    n = 300 + lost
    for topic in ("/force_command", "/transition", "/prediction_loss", "/intrinsic_reward"):
        assert counts[topic] == n, (topic, counts)
    assert counts["/scene_state"] == n + 1  # the initial state, then one per interaction
    ids = [m.interaction_id for m in _decode(run_dir, "/transition")]
    assert ids == list(range(n)), "no transition lost or repeated"


def _decode(run_dir, topic):
    (mcap_file,) = (run_dir / "recording").glob("*.mcap")
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [m for _, _, _, m in reader.iter_decoded_messages(topics=[topic])]


def test_mcap_decodes_with_mcap_ros2_and_rosbags(graph_run300):
    run_dir, _ = graph_run300
    rewards = _decode(run_dir, "/intrinsic_reward")
    assert all(0.0 <= r.reward <= 1.0 for r in rewards)
    with AnyReader([run_dir / "recording"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/transition"]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    assert len(msgs) >= 300 and len(msgs[0].before) == 3
    assert msgs[5].command.interaction_id == 5


def test_one_time_base_and_no_status_outside_its_range(graph_run300):
    """Every stamp of the recording is simulation time (AgentStatus used the wall clock), and the
    final agent_status is not published a second time with last_reward NaN."""
    run_dir, _ = graph_run300
    stamps = {}
    for topic in ("/scene_state", "/force_command", "/transition", "/prediction_loss", "/intrinsic_reward",
                  "/agent_status"):
        msgs = _decode(run_dir, topic)
        stamps[topic] = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs]
    last_state = max(stamps["/scene_state"])
    for topic, ts in stamps.items():
        assert 0 <= min(ts) and max(ts) <= last_state, topic
    status = _decode(run_dir, "/agent_status")
    assert [s.interactions for s in status] == list(range(1, len(status) + 1))
    assert all(0.0 <= s.last_reward <= 1.0 and 0.0 <= s.mean_reward <= 1.0 for s in status)


def _first_command_and_its_state(recording):
    """(first force_command, the scene_state it answered) of a recording, as message objects."""
    from rclpy.serialization import deserialize_message

    from intuphys_msgs.msg import ForceCommand, SceneState

    cmd = deserialize_message(next(read_messages(recording, topics=["/force_command"])).data, ForceCommand)
    states = [deserialize_message(m.data, SceneState) for m in read_messages(recording, topics=["/scene_state"])]
    return cmd, next(s for s in states if s.interaction_id == cmd.interaction_id)


def test_resume_continues_without_repeating_coverage(graph_run300, tmp_path):
    import torch

    from intuphys_agent.core import AgentConfig
    from intuphys_agent.core.roles import ActorRole
    from intuphys_sim.plumbing import validation
    from intuphys_sim.plumbing.conversions import arrays

    # The first session is graph_run300's, copied: resume regenerates every path from the folder it is given,
    # so the copy is a run folder of its own (one graph start fewer than a session of its own).
    # Both sessions run to the cap: the agent may cover 3 x 27 in under 300 interactions.
    run_dir = tmp_path / graph_run300[0].name
    shutil.copytree(graph_run300[0], run_dir)
    first = csv_rows(run_dir / "metrics.csv")
    ckpt = run_dir / "checkpoints"
    before = {n: torch.load(ckpt / f"{n}.pt", weights_only=False) for n in ("actor", "predictor")}
    run_dir2, _ = experiment(tmp_path, "--resume", str(run_dir), "--max-interactions", "380",
                             "--no-stop-at-full-coverage")
    assert run_dir2 == run_dir
    rows = csv_rows(run_dir / "metrics.csv")
    after = rows[len(first):]
    assert int(after[0]["interactions"]) > 300, "the actor resumed its interaction count"
    assert float(after[0]["triples_tried"]) >= float(first[-1]["triples_tried"])
    assert int(rows[-1]["interactions"]) == 380
    assert "resumed from" in (run_dir / "logs" / "actor.log").read_text()

    # The counters alone would continue with a fresh Q network or empty buffers. The resumed actor's
    # first command is what the checkpoint's DQN picks in that state (a fresh network picks another) ...
    cmd, state = _first_command_and_its_state(run_dir / "recording_1")
    problem, _, objects = validation.read_scene_state(state, arrays)
    assert problem is None
    # The reference sets the checkpoint's weights with torch itself, not with the loading code under test.
    scene = before["actor"]["scene"]
    fresh, restored = (ActorRole(AgentConfig.from_dict(before["actor"]["config"]), scene["initial_position"],
                                 scene["radii"], scene["masses"]) for _ in range(2))
    restored.learner.net.load_state_dict(before["actor"]["learner"]["net"])
    want = tuple(restored.act(objects["position"], objects["velocity"]))
    assert tuple(fresh.act(objects["position"], objects["velocity"])) != want, "the test cannot tell them apart"
    assert (cmd.focus, cmd.relation, cmd.action) == want, "the resumed actor did not act with its checkpoint's DQN"
    # ... and both nodes' checkpoints after the resume still hold every experience and transition of
    # the first session, with the DQN's step counts going on from the first session's.
    now = {n: torch.load(ckpt / f"{n}.pt", weights_only=False) for n in ("actor", "predictor")}
    a0, a1 = before["actor"]["buffer"], now["actor"]["buffer"]
    assert (a0["total"], a1["total"]) == (300, 380)
    for o, n in enumerate(a0["sizes"]):
        for k in ("pos_", "vel_", "next_pos", "next_vel", "relation", "action", "reward", "reset"):
            np.testing.assert_array_equal(a1[k][o, :n], a0[k][o, :n], err_msg=f"actor buffer {k}, object {o}")
    p0, p1 = before["predictor"]["buffer"], now["predictor"]["buffer"]
    assert (p0["total"], p1["total"]) == (300, 380)
    for k in ("before_pos", "after_pos", "after_vel", "focus", "relation", "force"):
        np.testing.assert_array_equal(p1[k][:300], p0[k][:300], err_msg=f"prediction buffer {k}")
    per_step = before["actor"]["config"]["dqn"]["updates_per_step"]
    updates = now["actor"]["learner"]["updates"]
    assert updates == before["actor"]["learner"]["updates"] + per_step * 80 == per_step * 380
    assert {float(s["step"]) for s in now["actor"]["learner"]["optimizer"]["state"].values()} == {updates}


@pytest.mark.parametrize("args, why", [
    (["--scene", "nine_objects"], "known scenes: eight_objects, six_objects, three_objects"),
    (["--resume", "/nonexistent/run"], "is it a run folder?"),
    (["--max-interactions", "0"], "--max-interactions must be >= 1"),
    (["--respawn", "-1"], "--respawn must be >= 0"),
    (["--fit-offline", "transfer", "--no-record"], "--fit-offline fits on the run's recording"),
    (["--fit-offline", "trnsfer"], "invalid choice: 'trnsfer'"),
])
def test_experiment_refuses_bad_options_before_starting_anything(tmp_path, args, why):
    cmd = [str(executable("intuphys_agent", "experiment")), "--runs-dir", str(tmp_path), *args]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert out.returncode != 0 and why in out.stderr
    assert not any(tmp_path.iterdir()), "no run folder for a run that never started"


def start_long_experiment(tmp_path):
    """A six-object run with a high cap, returned once its actor is acting: (Popen, run folder)."""
    cmd = [str(executable("intuphys_agent", "experiment")), "--runs-dir", str(tmp_path), "--quiet",
           "--scene", "six_objects", "--max-interactions", "5000"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        runs = [p for p in tmp_path.iterdir() if p.is_dir()]
        log = runs[0] / "logs" / "actor.log" if runs else None
        if log and log.exists() and "actor for" in log.read_text():
            return proc, runs[0]
        time.sleep(0.5)
    proc.kill()
    raise TimeoutError("the experiment's actor never started")


def processes_of(run_dir):
    return subprocess.run(["pgrep", "-f", str(run_dir)], capture_output=True, text=True).stdout.split()


@pytest.mark.slow
def test_ctrl_c_stops_every_node_and_still_writes_the_run_folder(tmp_path):
    proc, run_dir = start_long_experiment(tmp_path)
    time.sleep(3.0)  # a few interactions in
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["outcome"] == "interrupted" and summary["interactions"] > 0
    assert (run_dir / "report.md").is_file() and (run_dir / "coverage.png").is_file()
    assert (run_dir / "checkpoints" / "actor.pt").is_file(), "the actor checkpointed on the way out"
    assert not processes_of(run_dir), "node processes left behind"


@pytest.mark.slow
def test_a_crashed_node_stops_the_run_and_leaves_no_process_behind(tmp_path):
    proc, run_dir = start_long_experiment(tmp_path)
    (pid,) = [int(p) for p in subprocess.run(["pgrep", "-f", f"lib/intuphys_agent/predictor .*{run_dir}"],
                                             capture_output=True, text=True).stdout.split()]
    os.kill(pid, signal.SIGKILL)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 1, out
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["outcome"].startswith("node died: predictor"), summary["outcome"]
    assert not processes_of(run_dir), "node processes left behind"


@pytest.mark.slow
def test_the_runner_killed_takes_every_node_with_it(tmp_path):
    """SIGKILL the runner itself: each node gets SIGTERM (PR_SET_PDEATHSIG) and must stop even when
    idle (the simulator, predictor and motivator have no timer: only a signal can wake them)."""
    proc, run_dir = start_long_experiment(tmp_path)
    assert len(processes_of(run_dir)) == 5
    proc.kill()
    proc.communicate(timeout=30)
    deadline = time.monotonic() + 20
    while processes_of(run_dir) and time.monotonic() < deadline:
        time.sleep(0.5)
    left = processes_of(run_dir)
    for pid in left:  # ours, started by this test: do not leave them to the next one
        os.kill(int(pid), signal.SIGKILL)
    assert not left, "node processes outlived the killed runner"
