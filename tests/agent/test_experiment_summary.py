"""The run folder's summary.json and report.md: what no agent_status told is null with a reason, not 0."""
import json
from types import SimpleNamespace

import pytest

from intuphys_agent.experiment import parse_args, write_outputs

MEASURED = ("interactions", "action_coverage", "triples_tried", "full_coverage_at", "final_mean_loss")


def status(n, coverage=0.5, loss=0.02, full_at=0):
    """An AgentStatus-like object of a 3-object / 27-action run."""
    return SimpleNamespace(interactions=n, action_coverage=coverage, triples_tried=coverage, mean_loss=loss,
                           mean_reward=0.5, full_coverage_at=full_at, num_objects=3, num_actions=27)


def write(tmp_path, statuses, argv=()):
    run_dir = tmp_path / "run"
    run_dir.mkdir(exist_ok=True)
    args = parse_args(["--runs-dir", str(tmp_path), *argv])
    monitor = SimpleNamespace(status=[(100.0 + k, s) for k, s in enumerate(statuses)], losses=[])
    summary = write_outputs(run_dir, args, monitor, 1.0, "stopped")
    on_disk = json.loads((run_dir / "summary.json").read_text())
    assert on_disk == summary
    return summary, (run_dir / "summary.json").read_text(), (run_dir / "report.md").read_text()


def test_no_agent_status_gives_null_with_a_reason_not_zero(tmp_path):
    summary, text, report = write(tmp_path, [])
    for key in MEASURED:
        assert summary[key] is None, key
        assert f'"{key}": null' in text
        assert "no agent_status arrived" in summary[f"{key}_reason"], key
    assert summary["interactions_per_second"] is None and "0 agent_status" in summary["interactions_per_second_reason"]
    assert summary["ratio_to_K"] is None
    assert summary["lower_bound_K"] == 3 * 2 * 27  # the scene asked for, not 0
    assert "final mean prediction loss (last window): n/a (no agent_status arrived" in report
    assert "after n/a (no agent_status arrived" in report and "0.00000" not in report


def test_measured_values_have_no_reason(tmp_path):
    summary, _, report = write(tmp_path, [status(10, 0.25, 0.04), status(20, 1.0, 0.03, full_at=20)])
    assert summary["interactions"] == 20 and summary["final_mean_loss"] == pytest.approx(0.03)
    assert summary["action_coverage"] == 1.0 and summary["full_coverage_at"] == 20
    assert summary["lower_bound_K"] == 162 and summary["ratio_to_K"] == pytest.approx(20 / 162)
    assert summary["interactions_per_second"] == pytest.approx(10.0)
    assert not [k for k in summary if k.endswith("_reason")]
    assert "full action coverage after **20** interactions" in report and "0.03000" in report


@pytest.mark.filterwarnings("ignore:Data has no positive values")  # loss.png's log scale of a 0 loss
def test_a_measured_zero_stays_zero(tmp_path):
    """0 that an agent_status reported (coverage 0, loss 0) is a number, not 'no data'; its 0 for full
    coverage means "not reached", and the summary says that instead of a count."""
    summary, _, report = write(tmp_path, [status(1, 0.0, 0.0)])
    assert summary["interactions"] == 1 and summary["action_coverage"] == 0.0
    assert summary["final_mean_loss"] == 0.0
    # not reached: no count (a 0 read as one would be a run that covered at once), and a reason
    assert summary["full_coverage_at"] is None and summary["ratio_to_K"] is None
    assert summary["full_coverage_at_reason"] == "full action coverage not reached in the 1 interactions of this run"
    assert set(k for k in summary if k.endswith("_reason")) == {"interactions_per_second_reason",
                                                                  "full_coverage_at_reason"}
    assert "action coverage 0.0% (not full) after 1 interactions" in report


# -- the run's end: the recorder must confirm what the graph published (experiment.unrecorded) --------

def test_unrecorded_compares_with_what_the_monitor_received_and_what_it_implies():
    from intuphys_agent.experiment import unrecorded

    received = {"/prediction_loss": 400, "/agent_status": 400}
    full = {"/transition": 400, "/prediction_loss": 400, "/agent_status": 400, "/force_command": 400,
            "/intrinsic_reward": 400, "/scene_state": 12, "/clock": 0}
    assert unrecorded(received, full) == {}
    assert unrecorded(received, {**full, "/transition": 401}) == {}  # a rogue message recorded too
    # Each loss answers a transition, which answers a command, and each loss gets a reward: those count
    # although the monitor does not read them.
    assert unrecorded(received, {**full, "/transition": 398}) == {"/transition": (398, 400)}
    assert unrecorded(received, {**full, "/force_command": 399}) == {"/force_command": (399, 400)}
    assert unrecorded(received, {**full, "/intrinsic_reward": 183}) == {"/intrinsic_reward": (183, 400)}
    assert unrecorded(received, {**full, "/agent_status": 0}) == {"/agent_status": (0, 400)}
    # A topic the recorder does not report is one it does not record (its `topics` parameter).
    assert unrecorded(received, {t: n for t, n in full.items() if t != "/prediction_loss"}) == {}
    # No report yet: all of it is missing.
    assert unrecorded(received, None)["/force_command"] == (0, 400)


def test_recorded_counts_refuses_what_is_not_a_count():
    from intuphys_agent.experiment import recorded_counts

    good = [("recorded /transition [count]", "400"), ("rate messages [1/s]", "52.1"), ("rejected [count]", "0")]
    assert recorded_counts(good) == {"/transition": 400}
    for bad in ("\u00b2", "-1", "4e2", "", " 400", "\u0663"):  # a superscript and an Arabic-Indic digit pass isdigit
        assert recorded_counts(good + [("recorded /force_command [count]", bad)]) is None, bad


def test_unrecorded_per_environment():
    from intuphys_agent.experiment import unrecorded

    received = {"/env0/prediction_loss": 10, "/env1/prediction_loss": 7, "/agent_status": 17}
    rec = {"/env0/transition": 10, "/env1/transition": 7, "/agent_status": 17, "/env0/force_command": 10,
           "/env1/force_command": 6, "/env0/prediction_loss": 10, "/env1/prediction_loss": 7}
    assert unrecorded(received, rec, envs=2) == {"/env1/force_command": (6, 7)}


def test_wait_for_recording_waits_until_the_recorder_has_it_all(capsys):
    from intuphys_agent.experiment import wait_for_recording

    reports = iter([None, {"/transition": 3}, {"/transition": 5, "/force_command": 4}])

    class Monitor:
        envs = 1
        received = {"/transition": 5}
        recorder_counts = None
        spins = 0

        def spin(self, seconds):
            self.spins += 1
            self.recorder_counts = next(reports, {"/transition": 5, "/force_command": 5})

    m = Monitor()
    assert wait_for_recording(m, lambda: True, timeout=10)["confirmed"] is True
    assert m.spins == 4 and m.recorder_counts == {"/transition": 5, "/force_command": 5}
    # A recorder that never catches up: the run stops after the timeout, and the summary says what is missing.
    m = Monitor()
    m.spin = lambda seconds: None
    out = wait_for_recording(m, lambda: True, timeout=0.3)
    assert out["confirmed"] is False and out["missing"] == {"/force_command": 5, "/transition": 5}
    assert "within 0.3 s" in out["reason"] and "the recording lacks" in capsys.readouterr().out
    # A dead recorder is not waited for.
    out = wait_for_recording(Monitor(), lambda: False, timeout=60)
    assert out["confirmed"] is False and out["reason"] == "the recorder exited" and out["waited_seconds"] < 1


@pytest.mark.parametrize("check, says", [
    (None, "recording: not checked (no recorder"),
    ({"confirmed": True, "waited_seconds": 0.4}, "the recorder confirmed every message (0.4 s"),
    ({"confirmed": False, "waited_seconds": 30.0, "reason": "it did not catch up within 30 s",
      "missing": {"/force_command": 17}},
     "**incomplete**: it did not catch up within 30 s; it lacks 17 /force_command"),
    ({"confirmed": None, "reason": "the recorder was restarted in this session"},
     "not checked (the recorder was restarted"),
])
def test_the_report_says_whether_the_recording_is_complete(tmp_path, check, says):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    args = parse_args(["--runs-dir", str(tmp_path)])
    monitor = SimpleNamespace(status=[(100.0, status(10))], losses=[])
    summary = write_outputs(run_dir, args, monitor, 1.0, "interaction cap", recording=check)
    assert summary["recording"] == check
    assert says in (run_dir / "report.md").read_text()


def test_fit_offline_skips_after_ctrl_c_and_reports_a_failed_fit(tmp_path, monkeypatch):
    """--fit-offline after a run: an interrupted run (or fit) is not fitted, the later presets say why;
    a recording that cannot be fitted is one error entry (the run's files are already written); each
    shows in report.md. The fit itself on a real recording: tests/graph/test_graph.py."""
    import signal

    from intuphys_agent import experiment as ex
    from intuphys_agent import offline

    args = parse_args(["--runs-dir", str(tmp_path), "--fit-offline", "transfer", "--fit-offline", "none",
                       "--fit-offline", "transfer", "--quiet"])
    assert args.fit_offline == ["transfer", "none", "transfer"]
    calls = []

    def refuse(run_dir, preset, seed, progress):
        calls.append(preset)
        raise AssertionError("fitted after Ctrl-C")

    monkeypatch.setattr(offline, "fit_run", refuse)
    handler = signal.getsignal(signal.SIGINT)
    fits = ex.fit_offline(tmp_path, args, "interrupted")
    assert [f["preset"] for f in fits] == ["transfer", "none"] and not calls  # each preset once
    assert all("interrupted (Ctrl-C)" in f["skipped"] and "--preset" in f["skipped"] for f in fits)
    assert signal.getsignal(signal.SIGINT) is handler, "the runner's signal handlers are put back"

    def interrupted(run_dir, preset, seed, progress):
        calls.append(preset)
        raise KeyboardInterrupt

    monkeypatch.setattr(offline, "fit_run", interrupted)
    fits = ex.fit_offline(tmp_path, args, "full coverage")
    assert calls == ["transfer"] and fits[0]["error"] == "interrupted" and "skipped" in fits[1]

    monkeypatch.undo()  # the real fit_run: no recording in this folder
    fits = ex.fit_offline(tmp_path, parse_args(["--runs-dir", str(tmp_path), "--fit-offline", "rollouts"]),
                          "interaction cap")
    assert fits == [{"preset": "rollouts", "error": f"{tmp_path}: no recording*/ folder (was the run started "
                                                     "with --no-record?)"}]
    report = ex.offline_fits({"offline_fits": fits + [
        {"preset": "transfer", "checkpoint": str(tmp_path / "predictor_offline_transfer.pt"), "transitions": 300,
         "kept_epoch": 412, "epochs_run": 562, "val_position_error_m": 0.0012345, "val_velocity_error_ms": 0.04321,
         "seconds": 9.0}]})
    assert "`--preset rollouts`: **none** (" in report and "no recording*/ folder" in report
    assert ("`--preset transfer`: `predictor_offline_transfer.pt` (300 transitions, kept epoch 412 of 562; "
            "validation 1-frame error 0.00123 m, 0.0432 m/s") in report
    # train_offline.fit_summary's figures (issue 42): the held-out validation beside the generated box pushes,
    # and a recording with too few distinct transitions to hold any out
    held = {"preset": "none", "checkpoint": "p.pt", "transitions": 3000, "distinct": 81, "val_distinct": 16,
            "kept_epoch": 900, "epochs_run": 1050, "val_position_error_m": 0.0004, "val_velocity_error_ms": 0.03,
            "val_pushed_position_error_m": 0.0006, "box_pushed_position_error_m": 0.0005, "box_pushes": 300}
    fixed = {**held, "distinct": 12, "val_distinct": 0, "kept_epoch": 300, "epochs_run": 300,
             "val_position_error_m": None, "val_velocity_error_ms": None, "val_pushed_position_error_m": None}
    report = ex.offline_fits({"offline_fits": [held, fixed]})
    assert ("(3000 transitions, kept epoch 900 of 1050; validation 1-frame error 0.00040 m, 0.0300 m/s on the "
            "held-out recording (16 of 81 distinct transitions, never trained on); pushed sphere 0.600 mm held out "
            "against 0.500 mm on 300 generated box pushes (generalization);") in report
    assert ("(3000 transitions, 300 epochs, the fixed budget: 12 distinct transitions, too few to hold any out, no "
            "validation error; pushed sphere 0.500 mm on 300 generated box pushes (generalization);") in report
    assert ex.fit_offline(tmp_path, parse_args(["--runs-dir", str(tmp_path)]), "full coverage") == []


def test_recordings_come_in_session_order(tmp_path):
    from intuphys_agent.offline import recordings

    for name in ("recording_10", "recording", "recording_2", "recording_1"):
        (tmp_path / name).mkdir()
    (tmp_path / "recording_notes.txt").write_text("")
    assert [p.name for p in recordings(tmp_path)] == ["recording", "recording_1", "recording_2", "recording_10"]


@pytest.mark.parametrize("argv, says", [
    ([], None), (["--reset-jitter", "0.03"], "a new layout at each reset (`reset_jitter` 0.03 m)")])
def test_the_report_says_when_the_world_was_not_the_papers(tmp_path, argv, says):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    args = parse_args(["--runs-dir", str(tmp_path), *argv])
    monitor = SimpleNamespace(status=[(100.0, status(10))], losses=[])
    summary = write_outputs(run_dir, args, monitor, 1.0, "interaction cap", recording=None)
    text = (run_dir / "report.md").read_text()
    assert summary["reset_jitter"] == (0.03 if argv else 0.0)
    assert ("not a Table 1 figure" in text) is bool(argv) and (says is None or says in text)
