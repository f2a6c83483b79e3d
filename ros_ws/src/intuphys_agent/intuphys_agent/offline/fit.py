"""Fitting a predictor on recorded transitions: the training loop with early stopping on the held-out
split (or a fixed budget), and its errors on the generated box pushes beside the validation error."""
from __future__ import annotations

import copy
import sys
from typing import Callable, NamedTuple

import numpy as np

from intuphys_agent.core.config import parse_overrides
from intuphys_agent.core.predictor import PredictionBatch
from intuphys_agent.core.presets import preset_overrides
from intuphys_agent.core.seeding import denormals_flushed, set_torch_threads

from .data import subset

FIXED_EPOCHS = 300  # that budget [epochs] (at most --epochs); docs/bench/offline_heldout.json measures it


class TrainResult(NamedTuple):
    """What `train` did. Epochs are counted from 1; epoch 0 is the predictor as it came in."""

    train_loss: list[float]  # [epochs_run] mean scaled training loss of each epoch
    val_loss: list[float]  # [epochs_run + 1] validation loss before training (index 0) and after each epoch
    best_epoch: int  # the epoch of the lowest validation loss (0: none beat the initial weights)
    kept_epoch: int  # the epoch whose weights the predictor holds now (best_epoch, or the last without early stopping)
    epochs_run: int
    stopped: str  # STOP_PATIENCE | STOP_MAX_EPOCHS | STOP_FIXED_BUDGET (fit without a validation set)
    lr: list[float]  # [epochs_run] learning rate of each epoch


STOP_PATIENCE = "patience"


STOP_MAX_EPOCHS = "max epochs"


STOP_FIXED_BUDGET = "fixed budget"  # no validation set (too few distinct transitions): FIXED_EPOCHS run


def validation_loss(predictor, val_set: PredictionBatch) -> float:
    """The training objective on the validation split: the batch mean of the paper's loss over the
    focus and relation objects in scaled units (position and velocity terms of order 1), one forward
    pass without gradient."""
    return float(predictor.loss(val_set).scaled.mean())


def train(predictor, train_set: PredictionBatch, epochs: int, batch_size: int, seed: int,
          progress: bool = True, desc: str = "train", val_set: PredictionBatch | None = None,
          patience: int = 0, lr_patience: int = 0, lr_factor: float = 0.5, min_delta: float = 0.0,
          val_loss_fn: Callable[[], float] | None = None) -> TrainResult:
    """Up to `epochs` shuffled passes of minibatch Adam steps (Predictor.train_step).

    With `patience` > 0 (early stopping) the validation loss (`val_loss_fn`, by default
    `validation_loss` on `val_set`) is taken before training and after every epoch; training
    stops after `patience` epochs without progress, and the predictor is put back to the
    weights (and optimiser state) of the epoch with the lowest validation loss, epoch 0
    included, so the result is never worse on the validation split than what came in.
    Progress is a validation loss below (1 - `min_delta`) times the one of the last progress
    (0: any new lowest value), so the many tiny gains at a small learning rate do not keep it
    going; the lowest value is kept whether it was progress or not. With `patience` 0 every
    epoch runs and the last is kept (the fixed-epoch training). `lr_patience` > 0 also
    multiplies the learning rate by `lr_factor` after that many epochs without progress
    (reduce on plateau). Deterministic for a given seed and thread count.
    """
    from tqdm import tqdm

    if patience < 0 or lr_patience < 0 or not 0.0 < lr_factor <= 1.0 or not 0.0 <= min_delta < 1.0:
        raise ValueError("need patience >= 0, lr_patience >= 0, 0 < lr_factor <= 1 and 0 <= min_delta < 1")
    if val_loss_fn is None and val_set is not None:
        def val_loss_fn():
            return validation_loss(predictor, val_set)
    if (patience or lr_patience) and val_loss_fn is None:
        raise ValueError("early stopping and the learning-rate schedule need a validation set")
    rng = np.random.default_rng(seed)
    t = len(train_set.focus)
    steps = max(1, -(-t // batch_size))
    history, lrs = [], []
    val = [val_loss_fn()] if val_loss_fn else []
    best = ref = val[0] if val and np.isfinite(val[0]) else float("inf")  # lowest so far; at the last progress
    best_epoch, since_progress, since_lr = 0, 0, 0
    best_state = copy.deepcopy(predictor.state_dict()) if patience else None
    stopped = STOP_MAX_EPOCHS
    bar = tqdm(total=epochs * steps, desc=desc, unit="step", disable=not progress, file=sys.stderr)
    for epoch in range(1, epochs + 1):
        perm = rng.permutation(t)
        losses = []
        lrs.append(float(predictor.optimizer.param_groups[0]["lr"]))
        for s in range(steps):
            idx = perm[s * batch_size:(s + 1) * batch_size]
            losses.append(predictor.train_step(subset(train_set, idx)))
            bar.update(1)
        history.append(float(np.mean(losses)))
        if val_loss_fn is None:
            bar.set_postfix(loss=f"{history[-1]:.4f}")
            continue
        val.append(float(val_loss_fn()))
        if val[-1] < best:  # a NaN never counts as better
            best, best_epoch = val[-1], epoch
            if patience:
                best_state = copy.deepcopy(predictor.state_dict())
        if np.isfinite(val[-1]) and (val[-1] < ref * (1.0 - min_delta) or not np.isfinite(ref)):
            ref, since_progress, since_lr = val[-1], 0, 0
        else:
            since_progress += 1
            since_lr += 1
        bar.set_postfix(loss=f"{history[-1]:.4f}", val=f"{val[-1]:.4f}", best=best_epoch)
        if lr_patience and since_lr >= lr_patience:
            for group in predictor.optimizer.param_groups:
                group["lr"] *= lr_factor
            since_lr = 0
        if patience and since_progress >= patience:
            stopped = STOP_PATIENCE
            bar.total = epoch * steps
            bar.refresh()
            break
    bar.close()
    epochs_run = len(history)
    kept = epochs_run
    if patience:
        predictor.load_state_dict(best_state)
        kept = best_epoch
    return TrainResult(history, val, best_epoch, kept, epochs_run, stopped, lrs)


def predictor_overrides(items) -> dict:
    """`predictor.KEY=VALUE` strings -> {"predictor.KEY": value}: core.config.parse_overrides, the one
    parser of every `--set`, with keys under predictor. only (a new predictor's options)."""
    return parse_overrides(items, only="predictor.")


def preset_predictor_options(name: str) -> dict:
    """The predictor.* fields of preset `name` (core/presets.py; 'none': {}): what a predictor fitted
    offline takes from it. The others (the DQN's, the motivator's, the buffers') belong to the run."""
    return {k: v for k, v in preset_overrides(name).items() if k.startswith("predictor.")}


def fit(role, train_set: PredictionBatch, val_set: PredictionBatch | None, seed: int = 0, epochs: int = 3000,
        batch_size: int = 256, patience: int = 150, lr_patience: int = 50, lr_factor: float = 0.5,
        min_delta: float = 1e-3, progress: bool = False) -> TrainResult:
    """Train a PredictorRole's predictor (early-stopped on `val_set`) and restore the learning rate it
    began with. The defaults are the command line's. Without a validation set (val_set None: too few
    distinct transitions) the fixed budget: min(epochs, FIXED_EPOCHS) epochs, the last kept, constant rate."""
    if val_set is None:
        epochs, patience, lr_patience = min(epochs, FIXED_EPOCHS), 0, 0
    set_torch_threads()
    lr0 = [g["lr"] for g in role.predictor.optimizer.param_groups]
    with denormals_flushed():
        result = train(role.predictor, train_set, epochs, batch_size, seed, progress, val_set=val_set,
                       patience=patience, lr_patience=lr_patience, lr_factor=lr_factor, min_delta=min_delta)
    if val_set is None:
        result = result._replace(stopped=STOP_FIXED_BUDGET)
    # The schedule belongs to this run: the node that continues from the checkpoint trains at the rate it began with.
    for group, lr in zip(role.predictor.optimizer.param_groups, lr0):
        group["lr"] = lr
    return result


BOX_PUSHES = 300  # bench_transfer's push_count (full profile) ...


BOX_SEED = 1234  # ... and its SET_SEED: force_sets then draws the very pushes of its <scene>/box set


class BoxPushes(NamedTuple):
    """The generated held-out set: the transfer benchmark's box pushes on the recording's scene."""

    sets: list  # [evaluation.TransferSet] (one), or [] when none could be made
    info: dict  # scene, pushes, seed, max_force, note (why none, or how the scene differs from the recording's)


def box_pushes(info: dict, scene: dict, count: int = BOX_PUSHES) -> BoxPushes:
    """evaluation.force_sets' 'box' set (uniform x, y in [-F, F], z in [0, F], a random sphere, from rest)
    for the scene named in the recording's params.yaml, F its simulator's max_force (400 N by default).
    No scene name (a bare .mcap), an unknown scene or count 0: no set, and the note says why."""
    from intuphys_agent import evaluation as ev

    name, f = info.get("scene_name"), float(info.get("max_force") or 400.0)
    meta = {"scene": name, "pushes": 0, "seed": BOX_SEED, "max_force": f, "note": ""}
    if count <= 0:
        return BoxPushes([], {**meta, "note": "--box-pushes 0"})
    if not name:
        return BoxPushes([], {**meta, "note": "no params.yaml beside the recording names its scene"})
    try:
        sets = ev.force_sets(name, count, BOX_SEED, ("box",), max_force=f)["box"]
    except Exception as err:  # noqa: BLE001 - the set is a report beside the training, never a reason to stop
        return BoxPushes([], {**meta, "note": f"scene {name!r}: {err}"})
    t = sets[0]
    same = (len(t.radii) == len(scene["radii"])
            and np.allclose(t.initial_position, scene["initial_position"], atol=1e-6)
            and np.allclose(t.radii, scene["radii"]) and np.allclose(t.masses, scene["masses"]))
    note = "" if same else f"scene file {name!r} differs from the recording's layout, radii or masses"
    return BoxPushes(sets, {**meta, "pushes": len(t), "note": note})


def box_errors(predictor, box: BoxPushes) -> dict | None:
    """Pushed-sphere and all-sphere 1-frame errors on the box pushes (evaluation.transfer_errors, origin
    'scene', as bench_transfer scores them); None without a set."""
    from intuphys_agent import evaluation as ev

    if not box.sets:
        return None
    e = ev.transfer_errors(predictor, box.sets, "scene")
    return {k: e[k] for k in ("pushes", "pos_pushed_m", "vel_pushed_ms", "pos_all_m", "vel_all_ms",
                              "pos_pushed_rel", "vel_pushed_rel")}


def val_to_box(val: dict | None, box: dict | None) -> dict | None:
    """Held-out recording error / generalization error, pushed sphere (issue 42's target: within 2x)."""
    if not val or not box or val.get("pos_err_pushed_m") is None:
        return None
    return {"pos": val["pos_err_pushed_m"] / max(box["pos_pushed_m"], 1e-15),
            "vel": val["vel_err_pushed_ms"] / max(box["vel_pushed_ms"], 1e-15)}


def comparison_lines(out: dict) -> list[str]:
    """The pushed sphere's error on the held-out recording beside the generalization set's."""
    lines = []
    a, box = out.get("after"), out.get("box") or {}
    if a and a.get("pos_err_pushed_m") is not None:
        lines.append(f"held-out recording (validation: {out['val_distinct']} distinct transitions never trained on), "
                     f"pushed sphere: {1000 * a['pos_err_pushed_m']:.3f} mm, {a['vel_err_pushed_ms']:.4f} m/s")
    b = box.get("after")
    if b:
        lines.append(f"generalization (box pushes of the transfer benchmark: {b['pushes']} generated pushes on "
                     f"{box['scene']}), pushed sphere: {1000 * b['pos_pushed_m']:.3f} mm, {b['vel_pushed_ms']:.4f} m/s"
                     + (f" ({box['note']})" if box.get("note") else ""))
    else:
        lines.append(f"generalization (box pushes of the transfer benchmark): none ({box.get('note', '')})")
    r = out.get("val_to_box")
    if r:
        lines.append(f"held-out recording / generalization: position {r['pos']:.2f}x, velocity {r['vel']:.2f}x")
    return lines


def describe(result: TrainResult, patience: int, epochs: int) -> str:
    """One line: how many epochs ran, why they stopped, which epoch was kept."""
    if result.stopped == STOP_FIXED_BUDGET:
        return (f"{result.epochs_run} epochs run, the fixed budget (no validation set; {FIXED_EPOCHS} epochs, at most "
                f"--epochs); kept epoch {result.kept_epoch}: the last")
    if result.stopped == STOP_PATIENCE:
        why = f"stopped by patience ({patience} epochs without progress of the validation loss)"
    else:
        why = f"stopped at max epochs (--epochs {epochs})"
    if not patience:
        kept = f"the last (--patience 0; the lowest validation loss was at epoch {result.best_epoch})"
    elif result.kept_epoch == 0:
        kept = "the initial predictor (no epoch had a lower validation loss)"
    else:
        kept = "the lowest validation loss"
    return f"{result.epochs_run} epochs run, {why}; kept epoch {result.kept_epoch}: {kept}"
