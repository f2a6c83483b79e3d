"""Issue 5: offline training from a recording of the real graph, bad-input errors, and the
reproduction pipeline end to end on its tiny profile (every table cell from the run)."""
import json
import pathlib
import re
import shutil
import subprocess

import numpy as np
import pytest

pytest.importorskip("rclpy")
from intuphys_agent import reproduction as rp  # noqa: E402

from rosutil import executable, run_script  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture
def recorded_run(graph_run300):
    """300 interactions of the real graph (installed `experiment`), recorded to MCAP (tests/conftest.py)."""
    return graph_run300[0]


def train_offline(*args, timeout=180):
    cmd = [str(executable("intuphys_agent", "train_offline")), "--no-progress", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def test_offline_training_beats_untrained(recorded_run, tmp_path):
    from intuphys_agent.core.roles import PredictorRole

    out, js = tmp_path / "pred.pt", tmp_path / "off.json"
    # --epochs is a maximum: early stopping (patience 5 here, 150 by default) keeps the best epoch
    p = train_offline("--bag", recorded_run, "--epochs", "25", "--patience", "5", "--batch-size", "64", "--out", out,
                      "--json", js)
    assert p.returncode == 0, p.stdout + p.stderr
    r = json.loads(js.read_text())
    assert r["transitions"] == 300 and r["train"] + r["val"] == 300 and r["val"] > 0
    assert r["val_distinct"] == round(0.2 * r["distinct"]) and r["shared_distinct"] == 0  # held out (issue 42)
    assert r["after"]["pos_err_m"] < r["before"]["pos_err_m"]
    assert r["after"]["vel_err_ms"] < r["before"]["vel_err_ms"]
    assert f"{r['before']['pos_err_m']:.5f} m" in p.stdout and f"{r['after']['pos_err_m']:.5f} m" in p.stdout
    # the output names the kept epoch: the one of the lowest validation loss, never worse than the start
    assert r["epochs"] == 25 and 1 <= r["epochs_run"] <= 25 and r["stopped"] in ("patience", "max epochs")
    assert len(r["val_loss"]) == r["epochs_run"] + 1 and len(r["train_loss"]) == r["epochs_run"]
    assert r["kept_epoch"] == r["best_epoch"] == int(np.argmin(r["val_loss"]))
    assert f"{r['epochs_run']} epochs run" in p.stdout and f"kept epoch {r['kept_epoch']}:" in p.stdout
    assert f"{r['val_loss'][r['kept_epoch']]:.4f}" in p.stdout
    # the predictor node's initial_checkpoint format, for this scene, holding the training transitions
    role = PredictorRole.load(out)
    assert role.interactions == r["train"] and len(role.buffer) == r["train"]
    assert role.config.scene == "three_objects"
    # --init continues from it: its "before" is the trained error
    js2 = tmp_path / "off2.json"
    p = train_offline("--bag", recorded_run / "recording", "--epochs", "1", "--init", out, "--out", tmp_path / "b.pt",
                      "--json", js2)
    assert p.returncode == 0, p.stderr
    r2 = json.loads(js2.read_text())
    assert r2["before"]["pos_err_m"] == pytest.approx(r["after"]["pos_err_m"], rel=1e-6)
    assert r2["val_loss"][0] == pytest.approx(r["val_loss"][r["kept_epoch"]], rel=1e-6)
    # --patience 0: the fixed-epoch training of before, every epoch run and the last kept
    js3 = tmp_path / "off3.json"
    p = train_offline("--bag", recorded_run, "--epochs", "3", "--patience", "0", "--out", tmp_path / "f.pt",
                      "--json", js3)
    assert p.returncode == 0, p.stderr
    r3 = json.loads(js3.read_text())
    assert (r3["epochs_run"], r3["kept_epoch"], r3["stopped"], r3["lr_patience"]) == (3, 3, "max epochs", 0)
    assert "kept epoch 3: the last" in p.stdout


def train_in_process(capsys, *args):
    """train_offline's main in this process (the installed executable is tested above)."""
    from intuphys_agent import offline as tr

    capsys.readouterr()
    rc = tr.main(["--no-progress", *map(str, args)])
    return rc, capsys.readouterr().err


def _mcap(run_dir):
    (f,) = (run_dir / "recording").glob("*.mcap")
    return f


def test_truncated_recording_is_used_with_a_warning(recorded_run, tmp_path):
    data = _mcap(recorded_run).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    js = tmp_path / "cut.json"
    p = train_offline("--bag", cut, "--epochs", "1", "--out", tmp_path / "c.pt", "--json", js)
    assert p.returncode == 0, p.stderr
    assert "warning" in p.stderr and "truncated" in p.stderr and str(cut) in p.stderr
    n = json.loads(js.read_text())["transitions"]
    assert 0 < n < 300


@pytest.mark.parametrize("kind", ["garbage", "empty", "missing", "foreign", "header_only", "no_transitions"])
def test_bad_inputs_name_the_file(recorded_run, tmp_path, kind, capsys):
    bad = tmp_path / f"{kind}.mcap"
    expect = {"garbage": "not an MCAP file", "empty": "empty file", "missing": "no such file",
              "foreign": "profile", "header_only": "damaged MCAP header", "no_transitions": "no /transition"}[kind]
    if kind == "garbage":
        bad.write_bytes(b"this is not a recording\n" * 50)
    elif kind == "empty":
        bad.write_bytes(b"")
    elif kind == "foreign":
        from mcap.writer import Writer

        with open(bad, "wb") as f:
            w = Writer(f)
            w.start(profile="", library="someone else")
            sid = w.register_schema("pose", "jsonschema", b"{}")
            cid = w.register_channel("/transition", "json", sid)
            w.add_message(cid, 1, b"{}", 1)
            w.finish()
    elif kind == "header_only":
        bad.write_bytes(_mcap(recorded_run).read_bytes()[:40])
    elif kind == "no_transitions":
        from intuphys_agent.recording import McapWriter

        with McapWriter(bad) as w:
            w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
            w.write("/clock", "rosgraph_msgs/msg/Clock", b"\x00\x01\x00\x00" + b"\x00" * 8, 1)
    rc, err = train_in_process(capsys, "--bag", bad, "--out", tmp_path / "x.pt")
    assert rc == 2, err
    assert str(bad) in err and expect in err, err
    assert not (tmp_path / "x.pt").exists()


def test_damaged_chunk_keeps_the_prefix(recorded_run, tmp_path, capsys):
    data = bytearray(_mcap(recorded_run).read_bytes())
    # The middle of the middle chunk's compressed records: the middle of the file can fall into a
    # message index or between records, which a reader may skip without noticing (it did, at times).
    chunks, pos = [], 8  # after the magic: records of opcode u8, length u64 LE, content
    while pos + 9 <= len(data):
        op, length = data[pos], int.from_bytes(data[pos + 1:pos + 9], "little")
        if op == 0x06:
            chunks.append((pos + 9, length))
        pos += 9 + length
    assert len(chunks) >= 3, "the recording has too few chunks to damage one in the middle"
    start, length = chunks[len(chunks) // 2]
    mid = start + length // 2
    data[mid:mid + 64] = b"\xff" * 64
    bad = tmp_path / "damaged.mcap"
    bad.write_bytes(bytes(data))
    js = tmp_path / "d.json"
    rc, err = train_in_process(capsys, "--bag", bad, "--epochs", "1", "--out", tmp_path / "d.pt", "--json", js)
    # a damaged middle ends the readable prefix: used with a warning naming the file
    assert rc == 0, err
    assert "warning" in err and str(bad) in err
    assert 0 < json.loads(js.read_text())["transitions"] < 300


# ------------------------------------------------------------------------------ evaluation sets
def test_evaluation_sets_come_from_the_simulator():
    from intuphys_agent import evaluation as ev
    from intuphys_agent.core import Featurizer, Predictor

    sets = ev.generalization_sets("three_objects", count=20, seed=5)
    assert [s.k for s in sets] == [1, 2, 3]
    for s in sets:
        assert np.all(s.focus.sum(1) == s.k)
        pushed = np.any(s.forces != 0, axis=-1)
        assert not np.any(pushed & ~s.focus)  # forces only on focus objects (the zero action is in the set)
        moved = np.linalg.norm(s.after_pos - s.before_pos, axis=-1)
        assert np.all(moved[pushed] > 1e-4)  # the pushed spheres moved
    again = ev.generalization_sets("three_objects", count=20, seed=5)
    assert all(np.array_equal(a.after_pos, b.after_pos) for a, b in zip(sets, again))  # seeded, deterministic
    cases = ev.nonstationary_cases("three_objects", count=5, seed=2, horizon=45)
    assert len(cases) == 5 and cases.true_pos.shape[1] == 45 and np.all(cases.collided == 1)
    assert np.all(np.abs(cases.forces[..., 2]) == 0)  # the 9 xy actions
    assert cases.start_pos.shape == (5, 3, 3)
    pred = Predictor(Featurizer(sets[0].before_pos[0], np.array([0.075, 0.05, 0.075]), np.array([1.0, 0.75, 0.5])))
    e = ev.one_frame_errors(pred, sets[0])
    assert e["pos_err_m"] > 0 and e["vel_err_ms"] > 0
    r = ev.rollout_errors(pred, cases)
    assert r["horizons"] == [1, 2, 4, 10, 15, 30, 45] and len(r["pos_err_m"]) == 7

    # The error functions measure what they say: an oracle that returns pybullet's next state scores
    # exactly 0, and "no change" scores exactly the mean motion (pushed objects: their own motion).
    s = sets[0]

    class Oracle:
        def predict(self, pos, vel, forces, frames=1):
            assert np.array_equal(pos, s.before_pos) and np.array_equal(forces, s.forces)
            return s.after_pos, s.after_vel

    class Still:
        def predict(self, pos, vel, forces, frames=1):
            return pos, vel

    zero = ev.one_frame_errors(Oracle(), s)
    assert zero["pos_err_m"] == 0 and zero["vel_err_ms"] == 0 and zero["pos_err_pushed_m"] == 0
    still = ev.one_frame_errors(Still(), s)
    moved = np.linalg.norm(s.after_pos - s.before_pos, axis=-1)
    pushed = np.any(s.forces != 0, axis=-1)
    assert still["pos_err_m"] == pytest.approx(moved.mean()) and still["pos_err_pushed_m"] == pytest.approx(
        moved[pushed].mean())
    assert still["pos_err_pushed_m"] > 2 * still["pos_err_m"]  # most objects are not pushed

    class Replay:  # pybullet's own rollout: zero error at every horizon, its own interpenetration
        t = 0

        def predict(self, pos, vel, forces, frames=1):
            self.t += 1
            return cases.true_pos[:, self.t - 1], cases.true_vel[:, self.t - 1]

    rr = ev.rollout_errors(Replay(), cases)
    assert rr["pos_err_m"] == [0.0] * 7 and rr["interpenetration_pred"] == rr["interpenetration_true"]

    class Collapse:  # every sphere at the origin: every frame interpenetrates
        def predict(self, pos, vel, forces, frames=1):
            return np.zeros_like(pos), vel

    rc = ev.rollout_errors(Collapse(), cases)
    assert rc["interpenetration_pred_all_frames"] == 1.0 and rc["cases_with_pred_interpenetration"] == 1.0
    # two touching 5 cm spheres 5 cm apart overlap by 5 cm: interpenetrating
    assert ev.interpenetrating(np.array([[[0, 0, 0.05], [0.05, 0, 0.05]]]), np.array([0.05, 0.05]), 0.005)[0]


# ------------------------------------------------------------------------------ the pipeline
@pytest.fixture(scope="module")
def tiny_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return out, run_script("scripts/reproduce.py", "--tiny", "--out", out, timeout=180).stdout


@pytest.mark.slow
def test_tiny_reproduction_writes_everything(tiny_report):
    out, stdout = tiny_report
    assert "expected run time" in stdout.splitlines()[0]
    for name in ("REPORT.md", "results.json", "table1.csv", "coverage_three_objects.png", "coverage_six_objects.png",
                 "coverage_eight_objects.png", "prediction_error.png", "nonstationary.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    res = json.loads((out / "results.json").read_text())
    assert res["machine"]["nproc"] >= 1 and res["machine"]["cpu"] and res["wall_s"] > 0
    assert all("config" in r for r in res["runs"] if r["kind"] in rp.LOOP_KINDS)
    assert not [r for r in res["runs"] if "error" in r]
    assert len(res["table1"]) == 6


@pytest.mark.slow
def test_every_table_cell_comes_from_the_run(tiny_report):
    import csv
    import statistics

    out, _ = tiny_report
    res = json.loads((out / "results.json").read_text())
    report = (out / "REPORT.md").read_text()
    n_obj = {"three_objects": 3, "six_objects": 6, "eight_objects": 8}
    # The aggregates, recomputed here from the per-seed runs without the pipeline's code.
    for key in rp.CONFIGS:
        t = res["table1"][f"{key[0]}/{key[1]}"]
        K = n_obj[key[0]] * (n_obj[key[0]] - 1) * int(key[1])
        assert t["K"] == K
        for kind in rp.TABLE_KINDS:
            runs = [r for r in res["runs"] if r["kind"] == kind and (r["scene"], r["actions"]) == key]
            full = [r["full_at"] for r in runs if r["full_at"] is not None]
            s = t[kind]
            assert (s["n"], s["reached"]) == (len(runs), len(full)), (kind, key)
            assert s["mean"] == (statistics.mean(full) if full else None)
            assert s["sd"] == (statistics.stdev(full) if len(full) > 1 else 0.0 if full else None)
            failed = sorted((r for r in runs if r["full_at"] is None), key=lambda r: r["seed"])
            assert [f["seed"] for f in s["failed"]] == [r["seed"] for r in failed]
            if failed:
                assert s["failed_coverage_mean"] == pytest.approx(statistics.mean(r["coverage"] for r in failed))
            if runs and not full:  # every failed seed on the paper's metric, in its cell
                assert rp.cell(s) == f"0/{len(runs)}: " + "; ".join(
                    f"seed {r['seed']}: {r['coverage']:.3f} / {r['triple_fraction']:.3f} at {r['interactions']}"
                    + (" (wall budget)" if r["stopped"] == "wall budget" else "") for r in failed)
    # the rendered tables are exactly what REPORT.md and table1.csv show
    rows = rp.table1_rows(res)
    assert rp.markdown_table(rp.TABLE1_COLUMNS, rows) in report
    assert rp.markdown_table(rp.ABLATION_COLUMNS, rp.ablation_rows(res)) in report
    assert rp.markdown_table(rp.DEVIATION_COLUMNS, rp.deviation_rows(res)) in report
    assert rp.markdown_table(rp.GEN_COLUMNS, rp.generalization_rows(res)) in report
    assert rp.markdown_table(rp.ROLLOUT_COLUMNS, rp.rollout_rows(res["nonstationary"])) in report
    assert list(csv.reader(open(out / "table1.csv")))[1:] == rows
    # sweep and UCB1 cover in exactly K (by construction); random's mean is in the report
    for key in rp.CONFIGS:
        t = res["table1"][f"{key[0]}/{key[1]}"]
        assert t["sweep"]["mean"] == t["K"] == t["ucb1"]["mean"]
        assert rp.fmt(statistics.mean(r["full_at"] for r in res["runs"] if r["kind"] == "random"
                                      and (r["scene"], r["actions"]) == key)) in report
    # the generalization numbers are those of the runs' predictors
    g = res["prediction_error"]["three_objects"]
    per_run = [r["generalization"] for r in res["runs"] if r["kind"] == "agent" and r["scene"] == "three_objects"
               and r["actions"] == "27"]
    assert g["pos_err_m"][0] == pytest.approx(np.mean([p[0]["pos_err_m"] for p in per_run]))
    # the paper column: the paper's numbers (typed again here), nothing else
    for key, mean in {("three_objects", "27"): "770.38 ± 187.914", ("six_objects", "75"): "25958.67 ± 3609.25",
                      ("eight_objects", "27"): "22836.0 ± 2225.0"}.items():
        assert rp.paper_cell(key).startswith(mean) and rp.paper_cell(key) in report.replace("\\|", "|")
    assert re.search(r"wall time [0-9.]+ min", report)
    # --render rebuilds the same report from results.json alone
    again = out.parent / "rendered"
    shutil.copytree(out, again)
    (again / "REPORT.md").unlink()
    assert rp.main(["--render", str(again)]) == 0
    assert (again / "REPORT.md").read_text() == report


@pytest.mark.slow
def test_a_sweep_cut_short_goes_on_with_resume(tiny_report, tmp_path):
    """Issue 41: --resume keeps the finished runs of runs.partial.jsonl (a line a kill cut short is dropped),
    runs the missing ones and those that ended in an error again, and the report has every job and both parts."""
    out, _ = tiny_report
    done = json.loads((out / "results.json").read_text())
    first = [r for r in done["runs"] if r["kind"] in ("agent", "random")]
    assert first
    d = tmp_path / "cut"
    d.mkdir()
    shutil.copy(out / "sweep.json", d / "sweep.json")
    broken = {**first[-1], "error": "RuntimeError: the worker was killed", "config": None}
    lines = [json.dumps({**r, "part": 0}) for r in first[:-1]] + [json.dumps({**broken, "part": 0}), '{"kind": "ag']
    (d / "runs.partial.jsonl").write_text("\n".join(lines) + "\n")
    # a partial folder renders, marked partial, with what is missing
    assert rp.main(["--render", str(d)]) == 0
    assert "This report is partial" in (d / "REPORT.md").read_text()
    assert rp.main(["--resume", str(d)]) == 0
    res = json.loads((d / "results.json").read_text())
    key = rp.job_key
    want = {key(j) for j in rp.jobs_of(rp.PROFILES["tiny"])}
    got = [key(r) for r in res["runs"]] + [key({**res[k], "kind": k, "actions": "9", "mode": "non_stationary"})
                                           for k in ("nonstationary", "nonstationary_paper")]
    assert sorted(got) == sorted(want)  # every job once
    kept = {key(r): r for r in res["runs"] if r["part"] == 0}
    assert set(kept) == {key(r) for r in first[:-1]}  # the kept ones were not run again
    assert all(kept[key(r)]["seconds"] == r["seconds"] for r in first[:-1])
    rerun = [r for r in res["runs"] if key(r) == key(broken)]
    assert len(rerun) == 1 and "error" not in rerun[0] and rerun[0]["part"] == 1
    assert [e["error"] for e in res["retried_errors"]] == [broken["error"]]
    assert len(res["parts"]) == 2 and res["parts"][1]["runs"] == len(want) - len(first) + 1
    assert "Run in parts" in (d / "REPORT.md").read_text() and not (d / "runs.partial.jsonl").exists()
    assert rp.main(["--resume", str(d)]) == 2  # a finished sweep is not run again


# ------------------------------------------------------------------------------ what each column runs
def _flat(cfg) -> dict:
    out = {}

    def walk(d, prefix=""):
        for k, v in d.items():
            walk(v, f"{prefix}{k}.") if isinstance(v, dict) else out.__setitem__(prefix + k, v)
    walk(cfg.to_dict())
    return out


@pytest.mark.parametrize("kind", sorted(rp.ABLATIONS))
def test_each_ablation_differs_from_ours_in_exactly_the_fields_it_names(kind):
    from intuphys_agent.core import AgentConfig

    label, overrides = rp.ABLATIONS[kind]
    ours, abl = _flat(AgentConfig()), _flat(AgentConfig.from_dict(overrides))
    assert {k for k in ours if ours[k] != abl[k]} == set(overrides), label
    # the label names each changed field's idea (no silent extra change hides behind a label)
    words = {"dqn.normalize": "softmax", "dqn.scale_by_count": "factor n", "motivator.upper_bound": "U fixed",
             "motivator.fixed_value": "the paper preset's", "dqn.updates_per_step": "1 DQN update",
             "dqn.include_latest": "newest", "predictor.include_latest": "newest", "dqn.logit_penalty": "logit penalty",
             "dqn.activation": "ReLU", "dqn.init_logit_std": "default", "dqn.encoder": "encoder",
             "predictor.train_loss": "paper's loss", "predictor.prior": "free-flight prior",
             "predictor.contact": "contact features", "predictor.prior_spin": "carried spin",
             "predictor.grad_clip": "gradient clipping"}
    for key in overrides:
        assert words[key] in label, (key, label)
    # the jobs of the full profile run exactly these overrides
    jobs = [j for j in rp.jobs_of(rp.PROFILES["full"]) if j.get("kind") == kind]
    assert jobs and all(j["overrides"] == overrides for j in jobs)
    assert sorted({j["seed"] for j in jobs}) == [0, 1, 2, 3, 4]


def test_the_paper_columns_run_the_preset():
    from intuphys_agent.core.presets import preset_overrides

    jobs = rp.jobs_of(rp.PROFILES["full"])
    paper = [j for j in jobs if j.get("kind") == rp.PAPER_KIND]
    own = [j for j in jobs if j.get("kind") == rp.PAPER_OWN_KIND]
    want = preset_overrides("paper")
    want.pop("buffers.prediction_capacity")
    assert paper and all(j["overrides"] == want for j in paper)
    assert {(j["scene"], j["actions"]) for j in paper} == set(rp.CONFIGS)  # all six configurations
    assert own and all(j["overrides"] == {**want, "dqn.encoder": "own"} for j in own)
    # five seeds of our agent in every configuration, to the paper's cap
    agent = [j for j in jobs if j.get("kind") == "agent"]
    for key in rp.CONFIGS:
        mine = [j for j in agent if (j["scene"], j["actions"]) == key]
        assert sorted(j["seed"] for j in mine) == [0, 1, 2, 3, 4] and all(j["cap"] == 75000 for j in mine)


@pytest.mark.parametrize("prior", ["none", "free_flight"])
def test_the_prior_is_a_deviation_only_of_runs_that_had_it(prior):
    """reports/2026-12-15b ran before predictor.prior existed: its deviation table must not list it;
    a run of today's default must."""
    res = json.loads((pathlib.Path(__file__).resolve().parents[2] / "reports" / "2026-12-15b" / "results.json")
                     .read_text())
    for r in res["runs"]:
        if r["kind"] == "agent":
            r["config"]["predictor"]["prior"] = prior
    listed = any("free-flight" in row[1] for row in rp.deviation_rows(res))
    assert listed == (prior != "none")
