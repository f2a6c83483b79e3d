"""Issue 10, part 3: train_offline converges by default. Early stopping on the validation split
keeps the best epoch (weights and optimiser state), patience ends the training, the learning rate
falls on a plateau, and the JSON and stdout name the kept epoch. Synthetic arrays, no ROS: the
recorded graph run is tested in tests/reproduce/test_reproduce.py."""
import json

import numpy as np
import pytest
import torch

from intuphys_agent import offline as tr
from intuphys_agent.core import Featurizer, PredictionBatch, Predictor, PredictorConfig, seed_everything

INIT = np.array([[0.0, 0.0, 0.1], [0.5, 0.0, 0.1], [0.0, 0.5, 0.1]])  # [N, 3] m, far apart
RADII = np.full(3, 0.1)
MASSES = np.array([1.0, 2.0, 3.0])


def transitions(n: int, seed: int, sign: float = 1.0, uniform: bool = False) -> PredictionBatch:
    """`n` horizontal pushes from the resting layout: the pushed sphere moves by impulse / mass for
    one frame (`sign` -1: the wrong way, targets no physics gives). The forces are a 3 x 3 grid in x, y
    (27 distinct pushes at most, as an action set repeats them), or with `uniform` drawn in the square
    (every push distinct)."""
    rng = np.random.default_rng(seed)
    focus = rng.integers(0, 3, n)
    relation = (focus + rng.integers(1, 3, n)) % 3
    force = np.zeros((n, 3))
    force[:, :2] = rng.uniform(-1000.0, 1000.0, (n, 2)) if uniform else rng.choice([-1000.0, 0.0, 1000.0], (n, 2))
    before = np.repeat(INIT[None], n, 0)
    after_p, after_v = before.copy(), np.zeros_like(before)
    v = sign * force * (1 / 240) / MASSES[focus][:, None]  # [n, 3] m/s
    after_v[np.arange(n), focus] = v
    after_p[np.arange(n), focus] += v / 30
    return PredictionBatch(before, np.zeros_like(before), after_p, after_v, focus, relation, force)


def fake_recording(monkeypatch, n: int, seed: int, data: PredictionBatch | None = None) -> PredictionBatch:
    """load_transitions replaced: `n` synthetic transitions of a three_objects recording, distinct pushes
    (or `data`), no bag, no ROS."""
    data = transitions(n, seed, uniform=True) if data is None else data
    n = len(data.focus)
    scene = {"initial_position": INIT, "radii": RADII, "masses": MASSES}
    info = [{"path": "synthetic", "transitions": n, "truncated": False, "scene_name": "three_objects"}]
    # Where run() looks it up: the command line's module of the package.
    monkeypatch.setattr(tr.cli, "load_transitions", lambda paths, warn=None: (data, scene, info))
    return data


def predictor(seed: int = 0) -> Predictor:
    seed_everything(seed)
    return Predictor(Featurizer(INIT, RADII, MASSES), PredictorConfig(hidden=32, relation_dim=16))


def weights(p: Predictor) -> list[torch.Tensor]:
    return [t.detach().clone() for t in p.net.state_dict().values()]


def same(a, b) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b))


class Scripted:
    """A validation-loss seam: returns the given values in turn (then the last again) and copies the
    weights and the optimiser's step count at each call (call k is after epoch k; call 0 is before
    training)."""

    def __init__(self, p: Predictor, values):
        self.p, self.values, self.seen, self.updates = p, list(values), [], []

    def __call__(self) -> float:
        self.seen.append(weights(self.p))
        self.updates.append(self.p.updates)
        return self.values[min(len(self.seen), len(self.values)) - 1]  # then the last one again


def test_early_stopping_keeps_the_best_epoch_weights():
    p = predictor()
    # falls to its lowest after epoch 3, then rises: patience 4 stops after epoch 7, epoch 3 is kept
    seam = Scripted(p, [5.0, 4.0, 3.0, 2.0, 2.5, 3.0, 3.5, 4.0, 1.0, 1.0])
    r = tr.train(p, transitions(64, 1), epochs=50, batch_size=16, seed=0, progress=False, patience=4,
                 val_loss_fn=seam)
    assert r.stopped == tr.STOP_PATIENCE and r.epochs_run == 7 and len(r.train_loss) == 7
    assert r.best_epoch == 3 and r.kept_epoch == 3
    assert r.val_loss == [5.0, 4.0, 3.0, 2.0, 2.5, 3.0, 3.5, 4.0]
    assert not same(seam.seen[3], seam.seen[7]), "training did not change the weights after epoch 3"
    assert same(weights(p), seam.seen[3]), "the predictor does not hold the weights of the best epoch"
    assert p.updates == seam.updates[3]  # the optimiser state of that epoch too (4 steps per epoch)


def test_no_epoch_better_than_the_start_keeps_the_initial_weights():
    """Real validation loss, no seam: a predictor trained on the pushes (as from --init) is trained
    further on the same pushes with every sphere moving the wrong way, so each epoch makes the
    validation loss worse and the predictor that came in is kept."""
    p = predictor()
    val = transitions(32, 2)
    tr.train(p, val, epochs=30, batch_size=8, seed=0, progress=False)
    start = weights(p)
    r = tr.train(p, transitions(32, 2, sign=-1.0), epochs=40, batch_size=8, seed=0, progress=False, val_set=val,
                 patience=5)
    assert r.stopped == tr.STOP_PATIENCE and r.epochs_run == 5
    assert r.best_epoch == r.kept_epoch == 0
    assert min(r.val_loss[1:]) > r.val_loss[0]
    assert same(weights(p), start)
    assert tr.validation_loss(p, val) == pytest.approx(r.val_loss[0], rel=1e-6)


def test_the_kept_weights_have_the_lowest_validation_loss():
    p = predictor()
    val = transitions(40, 4)
    r = tr.train(p, transitions(80, 3), epochs=60, batch_size=16, seed=0, progress=False, val_set=val, patience=8)
    assert 0 < r.kept_epoch <= r.epochs_run <= 60
    assert r.val_loss[r.kept_epoch] == min(r.val_loss)
    assert tr.validation_loss(p, val) == pytest.approx(min(r.val_loss), rel=1e-6)


def test_patience_zero_is_the_fixed_epoch_training():
    p = predictor()
    seam = Scripted(p, [5.0, 1.0] + [3.0] * 10)
    r = tr.train(p, transitions(64, 1), epochs=10, batch_size=16, seed=0, progress=False, patience=0,
                 val_loss_fn=seam)
    assert r.stopped == tr.STOP_MAX_EPOCHS and r.epochs_run == 10
    assert r.best_epoch == 1 and r.kept_epoch == 10
    assert same(weights(p), seam.seen[10])
    assert r.lr == [1e-3] * 10


def test_progress_needs_min_delta_and_the_lowest_is_kept():
    """Each epoch a little lower, by less than min_delta: no progress, so patience stops it, and
    the (last, lowest) epoch is kept all the same."""
    p = predictor()
    seam = Scripted(p, [1.0, 0.9, 0.8999, 0.8998, 0.8997, 0.8996])
    r = tr.train(p, transitions(32, 1), epochs=50, batch_size=16, seed=0, progress=False, patience=4,
                 min_delta=0.01, val_loss_fn=seam)
    assert r.stopped == tr.STOP_PATIENCE and r.epochs_run == 5
    assert r.best_epoch == r.kept_epoch == 5
    assert same(weights(p), seam.seen[5])


def test_the_learning_rate_falls_on_a_plateau():
    p = predictor()
    seam = Scripted(p, [1.0, 0.5] + [0.6] * 9)
    r = tr.train(p, transitions(32, 1), epochs=10, batch_size=16, seed=0, progress=False, patience=0,
                 lr_patience=3, lr_factor=0.5, val_loss_fn=seam)
    # epoch 1 is progress; after epochs 4 and 7 (3 without progress each) the rate halves
    assert r.lr == pytest.approx([1e-3] * 4 + [5e-4] * 3 + [2.5e-4] * 3)


def test_seeded_training_is_deterministic():
    runs = []
    for _ in range(2):
        p = predictor(seed=5)
        r = tr.train(p, transitions(48, 6), epochs=12, batch_size=16, seed=5, progress=False,
                     val_set=transitions(16, 7), patience=3, lr_patience=2)
        runs.append((r, weights(p)))
    (a, wa), (b, wb) = runs
    assert a == b and same(wa, wb)


def test_bad_settings_are_refused():
    p = predictor()
    with pytest.raises(ValueError, match="validation set"):
        tr.train(p, transitions(8, 1), 2, 4, 0, progress=False, patience=3)
    with pytest.raises(ValueError, match="patience"):
        tr.train(p, transitions(8, 1), 2, 4, 0, progress=False, val_set=transitions(4, 2), patience=-1)


def test_run_names_the_kept_epoch_in_stdout_json_and_checkpoint(tmp_path, monkeypatch, capsys):
    """run() end to end on synthetic transitions (load_transitions replaced: no bag, no ROS)."""
    from intuphys_agent.core.roles import PredictorRole

    data = fake_recording(monkeypatch, 60, 8)
    out, js = tmp_path / "pred.pt", tmp_path / "off.json"
    args = tr.parse_args(["--bag", "x", "--epochs", "80", "--patience", "6", "--lr-patience", "2", "--batch-size",
                          "16", "--out", str(out), "--json", str(js), "--no-progress"])
    r = tr.run(args)
    stdout = capsys.readouterr().out
    saved = json.loads(js.read_text())
    assert saved == json.loads(json.dumps(r))
    assert saved["kept_epoch"] == saved["best_epoch"] and saved["stopped"] in (tr.STOP_PATIENCE, tr.STOP_MAX_EPOCHS)
    assert len(saved["val_loss"]) == saved["epochs_run"] + 1 and len(saved["lr"]) == saved["epochs_run"]
    assert f"{saved['epochs_run']} epochs run" in stdout
    assert f"kept epoch {saved['kept_epoch']}: the lowest validation loss" in stdout
    assert f"{saved['after']['pos_err_m']:.5f} m" in stdout
    # the checkpoint is the kept epoch, at the learning rate the training began with
    role = PredictorRole.load(out)
    val = tr.split_held_out(data, args.val_fraction, args.seed).val
    assert tr.validation_loss(role.predictor, val) == pytest.approx(saved["val_loss"][saved["kept_epoch"]], rel=1e-6)
    assert role.predictor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    assert min(saved["lr"]) < 1e-3, "the plateau schedule never lowered the rate (test too easy)"


def test_defaults_converge():
    args = tr.parse_args(["--bag", "x"])
    assert (args.epochs, args.patience, args.lr_patience, args.lr_factor, args.min_delta) == (3000, 150, 50, 0.5, 1e-3)
    fixed = tr.parse_args(["--bag", "x", "--epochs", "30", "--patience", "0"])
    assert (fixed.epochs, fixed.patience, fixed.lr_patience) == (30, 0, 0)
    with pytest.raises(SystemExit):
        tr.parse_args(["--bag", "x", "--patience", "-1"])


def test_progress_bar_is_fine_with_an_early_stop(capsys):
    p = predictor()
    tr.train(p, transitions(16, 1), epochs=100, batch_size=8, seed=0, progress=True,
             val_loss_fn=Scripted(p, [1.0] * 101), patience=2)
    assert "4/4" in capsys.readouterr().err  # 2 epochs of 2 steps, not 100 of them



def test_set_gives_the_new_predictor_its_options(tmp_path, monkeypatch, capsys):
    """--set predictor.KEY=VALUE: values read as YAML, checked by the config, written to the checkpoint."""
    from intuphys_agent.core.roles import PredictorRole

    fake_recording(monkeypatch, 40, 3)
    out = tmp_path / "pred.pt"
    args = tr.parse_args(["--bag", "x", "--epochs", "3", "--batch-size", "16", "--out", str(out), "--no-progress",
                          "--set", "predictor.frame=pair", "--set", "predictor.reach=0.23",
                          "--set", "predictor.hidden=32"])
    assert args.overrides == {"predictor.frame": "pair", "predictor.reach": 0.23, "predictor.hidden": 32}
    r = tr.run(args)
    assert r["overrides"] == args.overrides
    cfg = PredictorRole.load(out).config.predictor
    assert (cfg.frame, cfg.reach, cfg.hidden) == ("pair", 0.23, 32)


@pytest.mark.parametrize("item, says", [
    ("frame=pair", "expected predictor.KEY=VALUE"),
    ("predictor.frame", "expected predictor.KEY=VALUE"),
    ("dqn.lr=0.1", "expected predictor.KEY=VALUE"),
    ("predictor.fram=pair", "no AgentConfig field 'predictor.fram'"),
    ("predictor.frame=sideways", "frame"),
    ("predictor.hidden=-3", "hidden"),
])
def test_a_bad_set_is_one_clear_error(item, says, capsys):
    with pytest.raises(SystemExit):
        tr.parse_args(["--bag", "x", "--set", item])
    err = capsys.readouterr().err
    assert says in err and item.split("=")[0] in err


def test_set_and_init_are_not_mixed(capsys):
    with pytest.raises(SystemExit):
        tr.parse_args(["--bag", "x", "--init", "p.pt", "--set", "predictor.frame=pair"])
    assert "--init continues a checkpoint" in capsys.readouterr().err


@pytest.mark.parametrize("preset", ["transfer", "rollouts", "paper"])
def test_preset_gives_the_new_predictor_the_presets_predictor_options(preset, tmp_path, monkeypatch, capsys):
    """--preset NAME: the preset's predictor.* fields (core/presets.py) reach the checkpoint; the
    DQN's, the motivator's and the buffers' do not (they belong to the run), and --set goes on top."""
    from intuphys_agent.core.presets import preset_overrides
    from intuphys_agent.core.roles import PredictorRole

    fake_recording(monkeypatch, 40, 3)
    out = tmp_path / "pred.pt"
    args = tr.parse_args(["--bag", "x", "--epochs", "2", "--batch-size", "16", "--out", str(out), "--no-progress",
                          "--preset", preset, "--set", "predictor.hidden=32"])
    full = preset_overrides(preset)
    want = {k: v for k, v in full.items() if k.startswith("predictor.")}
    assert want and args.overrides == {**want, "predictor.hidden": 32}
    r = tr.run(args)
    assert r["preset"] == preset and f"(--preset {preset})" in capsys.readouterr().out
    cfg = PredictorRole.load(out).config
    for key, value in {**want, "predictor.hidden": 32}.items():
        assert getattr(cfg.predictor, key.split(".", 1)[1]) == (list(value) if isinstance(value, tuple) else value), key
    if "buffers.prediction_capacity" in full:  # paper: 2.5e6, not the checkpoint's
        assert cfg.buffers.prediction_capacity == 200_000


def test_a_preset_and_a_set_that_clash_are_one_clear_error(capsys):
    with pytest.raises(SystemExit):
        tr.parse_args(["--bag", "x", "--preset", "paper", "--set", "predictor.reach=0.23"])
    err = capsys.readouterr().err
    assert "--preset paper with --set" in err and "reach" in err
    with pytest.raises(SystemExit):
        tr.parse_args(["--bag", "x", "--init", "p.pt", "--preset", "transfer"])
    assert "--preset makes a new predictor" in capsys.readouterr().err
    assert tr.parse_args(["--bag", "x"]).overrides == {}


# ---------------------------------------------------------------- issue 42: validation that is held out
def repeated(distinct: int, copies, seed: int) -> tuple[PredictionBatch, np.ndarray]:
    """A recording that repeats `distinct` pushes (each `copies` times, or copies[k] times), shuffled, as
    the stationary problem does, and the push each transition is a copy of ([T] int, known by
    construction). Copies get another relation object, and some a before-state off by float noise
    (1e-12 m) or a force of -0.0 for 0.0: still the same push."""
    base = transitions(distinct, seed, uniform=True)
    base.force[::4, 1] = 0.0  # some zero components, for the -0.0 copies below
    counts = np.broadcast_to(np.asarray(copies), (distinct,))
    push = np.repeat(np.arange(distinct), counts)
    rng = np.random.default_rng(seed + 1)
    push = push[rng.permutation(len(push))]
    data = tr.subset(base, push)
    relation = (data.focus + rng.integers(1, 3, len(push))) % 3
    noisy = rng.random(len(push)) < 0.3
    before = data.before_pos.copy()
    before[noisy] += 1e-12
    force = data.force.copy()
    force[(force == 0.0) & (rng.random(force.shape) < 0.5)] = -0.0  # some zeros signed
    return data._replace(before_pos=before, relation=relation, force=force), push


def test_repeated_transitions_are_held_out_whole(tmp_path, monkeypatch, capsys):
    """No validation transition is a copy of a training transition: every copy of a held-out push (the
    push each transition was made from, known by construction, not recomputed the split's way) is on
    the validation side, and the counts the tool reports are those of the split."""
    data, push = repeated(40, np.arange(40) % 9 + 1, seed=3)  # 40 pushes, 1 to 9 copies each: 190 transitions
    s = tr.split_held_out(data, 0.2, seed=0)
    train_push, val_push = set(push[s.train_idx].tolist()), set(push[s.val_idx].tolist())
    assert s.val is not None and len(val_push) == 8 and len(train_push) == 32
    assert not train_push & val_push, f"pushes on both sides: {sorted(train_push & val_push)}"
    assert sorted(np.concatenate([s.train_idx, s.val_idx]).tolist()) == list(range(len(push)))
    assert (s.distinct, s.train_distinct, s.val_distinct, s.shared_distinct) == (40, 32, 8, 0)
    assert np.array_equal(s.val.after_pos, data.after_pos[s.val_idx]) and len(s.train.focus) == len(s.train_idx)
    # end to end: what the tool reports and trains on is this split
    fake_recording(monkeypatch, 0, 0, data)
    out = tmp_path / "p.pt"
    r = tr.run(tr.parse_args(["--bag", "x", "--epochs", "3", "--patience", "2", "--batch-size", "64",
                              "--box-pushes", "10", "--set", "predictor.hidden=32", "--out", str(out),
                              "--no-progress"]))
    stdout = capsys.readouterr().out
    assert (r["distinct"], r["train_distinct"], r["val_distinct"], r["shared_distinct"]) == (40, 32, 8, 0)
    assert (r["train"], r["val"]) == (len(s.train_idx), len(s.val_idx)) and r["held_out"]
    assert len(push) == 190
    assert (f"190 transitions (40 distinct) from 1 bag(s): {r['train']} train (32 distinct), {r['val']} validation "
            "(8 distinct, held out: 0 on both sides)") in stdout
    assert "held-out recording (validation: 8 distinct transitions never trained on)" in stdout
    assert "generalization (box pushes of the transfer benchmark: 10 generated pushes" in stdout
    assert r["box"]["after"]["pushes"] == 10 and r["val_to_box"]["pos"] > 0


def test_the_threshold_of_distinct_transitions():
    """MIN_DISTINCT (25) distinct transitions hold out a fifth (5); one fewer holds out none."""
    assert tr.MIN_DISTINCT == 25
    few = tr.split_held_out(repeated(24, 3, seed=1)[0], 0.2, 0)
    assert few.val is None and len(few.train_idx) == 72 and few.distinct == 24 and "too few" in few.note
    enough = tr.split_held_out(repeated(25, 3, seed=1)[0], 0.2, 0)
    assert enough.val is not None and enough.val_distinct == 5 and len(enough.val_idx) == 15


def test_too_few_distinct_transitions_say_so_in_one_line_and_train_the_fixed_budget(tmp_path, monkeypatch, capsys):
    """A recording of 12 pushes repeated 6 times: nothing to hold out, so no validation error (not a
    0.00000 m of memory): one line says why, and FIXED_EPOCHS epochs run, the last kept, on every
    transition; the generalization set is still scored."""
    from intuphys_agent.core.roles import PredictorRole

    data, _ = repeated(12, 6, seed=2)
    fake_recording(monkeypatch, 0, 0, data)
    out, js = tmp_path / "p.pt", tmp_path / "p.json"
    r = tr.run(tr.parse_args(["--bag", "x", "--box-pushes", "10", "--set", "predictor.hidden=32", "--out", str(out),
                              "--json", str(js), "--no-progress"]))
    stdout = capsys.readouterr().out
    says = [line for line in stdout.splitlines() if "too few" in line]
    assert says == ["train_offline: 12 distinct transitions (72 in all): too few to hold any out (fewer than 25), so "
                    "no validation error; training on all of them for a fixed budget of 300 epochs"], stdout
    assert "validation 1-frame error" not in stdout and "held-out recording" not in stdout
    assert "generalization (box pushes of the transfer benchmark: 10 generated pushes" in stdout
    assert tr.FIXED_EPOCHS == 300
    assert (r["epochs_run"], r["kept_epoch"], r["stopped"]) == (300, 300, tr.STOP_FIXED_BUDGET)
    assert (r["train"], r["val"], r["distinct"], r["held_out"], r["after"], r["val_loss"]) == (
        72, 0, 12, False, None, [])
    assert r["lr"] == [pytest.approx(1e-3)] * 300 and json.loads(js.read_text())["stopped"] == "fixed budget"
    assert PredictorRole.load(out).interactions == 72
    # --epochs below the budget caps it
    r = tr.run(tr.parse_args(["--bag", "x", "--epochs", "4", "--box-pushes", "0", "--set", "predictor.hidden=32",
                              "--out", str(out), "--no-progress"]))
    assert r["epochs_run"] == 4 and r["box"]["after"] is None and "--box-pushes 0" in capsys.readouterr().out


def test_the_held_out_figure_is_the_pushed_sphere_as_the_box_sets_is():
    """batch_errors' pushed-sphere error (beside transfer_errors' pos_pushed_m in the ratio): the focus
    sphere of the transitions with a non-zero force; a zero push (in the 27 actions) left out."""
    from intuphys_agent.evaluation import batch_errors

    p = predictor()
    data = transitions(30, 5)
    data.force[:4] = 0.0
    e = batch_errors(p, data)
    i = np.arange(30)
    forces = np.zeros_like(data.before_pos)
    forces[i, data.focus] = data.force
    pp, pv = p.predict(data.before_pos, data.before_vel, forces, frames=1)
    moved = np.any(data.force != 0, axis=-1)
    assert e["pushed"] == int(moved.sum()) <= 26
    want = np.linalg.norm(pp[i, data.focus] - data.after_pos[i, data.focus], axis=-1)[moved].mean()
    assert e["pos_err_pushed_m"] == pytest.approx(want, rel=1e-6)
    assert batch_errors(p, tr.subset(data, np.arange(4)))["pos_err_pushed_m"] is None
