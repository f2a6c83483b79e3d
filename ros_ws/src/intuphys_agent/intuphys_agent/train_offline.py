"""Offline training of the predictor from recorded `transition` messages (MCAP / rosbag2 runs).

    ros2 run intuphys_agent train_offline --bag runs/three_objects__27__0__20261214-210000
    make train-offline ARGS="--bag runs/<run> --bag other.mcap --out predictor.pt"

Reads every /transition of the given bags (a run folder, its recording/ folder or a
.mcap file; with experiment --envs E, every environment's /env<k>/transition), splits them at random into train and validation sets (`--val-fraction`,
seeded), trains the predictor (the core's graph physics network, the paper's loss)
in minibatches until it converges, and saves a PredictorRole checkpoint: the format
the predictor node loads with its `initial_checkpoint` parameter. It prints the
1-frame validation position [m] and velocity [m/s] errors of the initial (untrained,
or `--init`) predictor and of the trained one, and which epoch it kept.

Convergence (`train`): after every epoch the validation loss (the training objective,
the paper's loss in scaled units, on the validation split) is taken. Training stops
after `--patience` epochs (150) without progress (a validation loss `--min-delta`,
0.1 %, below the one of the last progress) or at `--epochs` (at most 3000), and the
checkpoint holds the epoch with the lowest validation loss (epoch 0, the initial
predictor, included), not the last. On a plateau of `--lr-patience` epochs (50) the
learning rate is halved (`--lr-factor`); the checkpoint keeps the learning rate the
training began with. `--patience 0` is the fixed-epoch training: every `--epochs`
runs, the last is kept, the learning rate stays constant. Seeded and deterministic.
`benchmarks/bench_offline.py` measures the defaults against the online predictor of the
same run (docs/bench/offline.json). In the stationary problem the validation split holds
the same pushes as the training set (the action set), so it cannot see how pushes off the
action set fare.

Bad inputs: a missing, empty, corrupt or foreign (not ros2/cdr MCAP) file, or a bag
without transitions, stops with an error that names the file; a truncated file
(recorder killed) is used up to its readable prefix, with a warning.

Decoding uses rclpy's deserializer on the CDR bytes read by the ROS-free
`mcap_log` reader (no ROS graph, no node); the arrays and the training are
ROS-free (`load_transitions` returns numpy, `train` takes a PredictionBatch).
"""
from __future__ import annotations

import argparse
import copy
import json
import pathlib
import sys
import time
import warnings
from typing import Callable, NamedTuple

import numpy as np

from .core.config import AgentConfig
from .core.predictor import PredictionBatch
from .core.presets import PRESETS, preset_overrides
from .core.seeding import denormals_flushed, set_torch_threads
from .mcap_log import McapError, TruncatedMcapWarning, is_transition_topic, read_messages


class OfflineDataError(ValueError):
    """Inputs that cannot be trained on; the message names the file."""


def _bag_path(path: pathlib.Path) -> pathlib.Path:
    """A run folder (with recording/), a bag folder or a .mcap file."""
    if path.is_dir() and (path / "recording").is_dir():
        return path / "recording"
    return path


def _scene_name(path: pathlib.Path) -> str | None:
    for params in (path / "params.yaml", path.parent / "params.yaml"):
        if params.is_file():
            try:
                import yaml

                from .ros_params import read_sections

                # /**/simulator (any namespace) or a bare simulator: key, as older run folders have it.
                return read_sections(yaml.safe_load(params.read_text()))["simulator"]["scene"]
            except Exception:  # noqa: BLE001 - the name is only a label
                return None
    return None


def _decode(data: bytes):
    from intuphys_msgs.msg import Transition
    from rclpy.serialization import deserialize_message

    return deserialize_message(data, Transition)


def read_transitions(path, warn=None) -> dict:
    """Arrays of every /transition in one bag: before/after pos, vel [T, N, 3], focus, relation,
    action [T], force [T, 3], scene arrays, and how many messages were truncated away (warnings)."""
    from intuphys_sim.conversions import arrays

    given = pathlib.Path(path)
    bag = _bag_path(given)
    if not bag.exists():
        raise OfflineDataError(f"{given}: no such file or directory")
    rows, topics = [], {}
    scene = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TruncatedMcapWarning)
        # Every environment's: /transition, or /env<k>/transition with experiment --envs E > 1.
        for m in read_messages(bag, is_transition_topic):
            if m.type_name and m.type_name != "intuphys_msgs/msg/Transition":
                raise OfflineDataError(f"{bag}: topic {m.topic} has type {m.type_name}, "
                                       "expected intuphys_msgs/msg/Transition")
            try:
                msg = _decode(m.data)
            except Exception as err:  # noqa: BLE001
                raise OfflineDataError(f"{bag}: a /transition message at log time {m.log_time_ns} ns "
                                       f"does not decode as intuphys_msgs/msg/Transition ({err})") from None
            b, a = arrays(msg.before), arrays(msg.after)
            if scene is None:
                scene = {"initial_position": b["initial_position"], "radii": b["radius"], "masses": b["mass"]}
            elif len(b["radius"]) != len(scene["radii"]):
                raise OfflineDataError(f"{bag}: transitions of scenes with different object counts")
            c = msg.command
            topics[m.topic] = topics.get(m.topic, 0) + 1
            rows.append((b["position"], b["velocity"], a["position"], a["velocity"], c.focus, c.relation, c.action,
                         (c.force.x, c.force.y, c.force.z)))
    notes = [str(w.message) for w in caught if issubclass(w.category, TruncatedMcapWarning)]
    for note in notes:
        (warn or (lambda s: print(f"warning: {s}", file=sys.stderr)))(note)
    if not rows:
        raise OfflineDataError(f"{bag}: no /transition (or /env<k>/transition) messages (not a recording of the "
                               "intuphys graph?)")
    bp, bv, ap, av, fo, re, ac, fc = zip(*rows)
    return {"path": str(bag), "scene_name": _scene_name(given if given.is_dir() else given.parent),
            "before_pos": np.stack(bp), "before_vel": np.stack(bv), "after_pos": np.stack(ap),
            "after_vel": np.stack(av), "focus": np.array(fo, np.int64), "relation": np.array(re, np.int64),
            "action": np.array(ac, np.int64), "force": np.array(fc, np.float64), "scene": scene,
            "truncated": bool(notes), "topics": topics}


def load_transitions(paths, warn=None) -> tuple[PredictionBatch, dict, list[dict]]:
    """All transitions of several bags of one scene: (batch, scene arrays, per-bag info)."""
    parts, infos, scene = [], [], None
    for p in paths:
        d = read_transitions(p, warn)
        if scene is None:
            scene = d["scene"]
        elif not (len(d["scene"]["radii"]) == len(scene["radii"])
                  and np.allclose(d["scene"]["initial_position"], scene["initial_position"], atol=1e-6)
                  and np.allclose(d["scene"]["radii"], scene["radii"])
                  and np.allclose(d["scene"]["masses"], scene["masses"])):
            raise OfflineDataError(f"{d['path']}: recorded in a different scene than {infos[0]['path']}")
        parts.append(d)
        infos.append({"path": d["path"], "transitions": len(d["focus"]), "truncated": d["truncated"],
                      "scene_name": d["scene_name"], "topics": d["topics"]})
    cat = {k: np.concatenate([d[k] for d in parts]) for k in
           ("before_pos", "before_vel", "after_pos", "after_vel", "focus", "relation", "force")}
    batch = PredictionBatch(cat["before_pos"], cat["before_vel"], cat["after_pos"], cat["after_vel"], cat["focus"],
                            cat["relation"], cat["force"])
    return batch, scene, infos


def subset(batch: PredictionBatch, idx: np.ndarray) -> PredictionBatch:
    return PredictionBatch(*(None if a is None else np.asarray(a)[idx] for a in batch))


def split(batch: PredictionBatch, val_fraction: float, seed: int) -> tuple[PredictionBatch, PredictionBatch]:
    """Random train/validation split (seeded); at least one transition on each side."""
    t = len(batch.focus)
    if t < 2:
        raise OfflineDataError(f"need at least 2 transitions to split, got {t}")
    perm = np.random.default_rng(seed).permutation(t)
    n_val = min(t - 1, max(1, int(round(val_fraction * t))))
    return subset(batch, np.sort(perm[n_val:])), subset(batch, np.sort(perm[:n_val]))


class TrainResult(NamedTuple):
    """What `train` did. Epochs are counted from 1; epoch 0 is the predictor as it came in."""

    train_loss: list[float]  # [epochs_run] mean scaled training loss of each epoch
    val_loss: list[float]  # [epochs_run + 1] validation loss before training (index 0) and after each epoch
    best_epoch: int  # the epoch of the lowest validation loss (0: none beat the initial weights)
    kept_epoch: int  # the epoch whose weights the predictor holds now (best_epoch, or the last without early stopping)
    epochs_run: int
    stopped: str  # STOP_PATIENCE | STOP_MAX_EPOCHS
    lr: list[float]  # [epochs_run] learning rate of each epoch


STOP_PATIENCE = "patience"
STOP_MAX_EPOCHS = "max epochs"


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
        val_loss_fn = (lambda: validation_loss(predictor, val_set))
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
    """`predictor.KEY=VALUE` strings -> {"predictor.KEY": value}, each value read as YAML (`pair` a
    string, `0.23` a float, `true` a bool) and the whole checked by AgentConfig: a typo in a key or a
    value out of range is an error that names it, never ignored."""
    import yaml

    out = {}
    for item in items:
        key, eq, value = str(item).partition("=")
        if not eq or not key.startswith("predictor.") or key == "predictor.":
            raise ValueError(f"--set {item!r}: expected predictor.KEY=VALUE (a PredictorConfig field, "
                             "e.g. predictor.frame=pair)")
        try:
            out[key] = yaml.safe_load(value)
            AgentConfig.from_dict({key: out[key]})
        except yaml.YAMLError as err:
            raise ValueError(f"--set {item!r}: the value is not YAML ({err})") from None
        except (ValueError, TypeError) as err:
            raise ValueError(f"--set {item!r}: {err}") from None
    try:  # options that are fine alone but not together
        AgentConfig.from_dict(out)
    except (ValueError, TypeError) as err:
        raise ValueError(f"--set {' '.join(items)}: {err}") from None
    return out


def preset_predictor_options(name: str) -> dict:
    """The predictor.* fields of preset `name` (core/presets.py; 'none': {}): what a predictor fitted
    offline takes from it. The others (the DQN's, the motivator's, the buffers') belong to the run."""
    return {k: v for k, v in preset_overrides(name).items() if k.startswith("predictor.")}


def split_recording(role, batch: PredictionBatch, val_fraction: float = 0.2, seed: int = 0):
    """A recorded sequence of transitions (in the order they happened) as (train set, validation set)
    for `role`: prior_spin 'carried' takes each transition's start spin from that order, before the split."""
    return split(role.with_spins(batch), val_fraction, seed)


def fit(role, train_set: PredictionBatch, val_set: PredictionBatch, seed: int = 0, epochs: int = 3000,
        batch_size: int = 256, patience: int = 150, lr_patience: int = 50, lr_factor: float = 0.5,
        min_delta: float = 1e-3, progress: bool = False) -> TrainResult:
    """Train a PredictorRole's predictor (early-stopped on `val_set`) and restore the learning rate it
    began with. The defaults are the command line's."""
    set_torch_threads(role.config.train_threads)
    lr0 = [g["lr"] for g in role.predictor.optimizer.param_groups]
    with denormals_flushed(role.config.flush_denormal):
        result = train(role.predictor, train_set, epochs, batch_size, seed, progress, val_set=val_set,
                       patience=patience, lr_patience=lr_patience, lr_factor=lr_factor, min_delta=min_delta)
    # The schedule belongs to this run: the node that continues from the checkpoint trains at the rate it began with.
    for group, lr in zip(role.predictor.optimizer.param_groups, lr0):
        group["lr"] = lr
    return result


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="train_offline", description=__doc__.splitlines()[0])
    ap.add_argument("--bag", action="append", required=True, type=pathlib.Path, metavar="RUN_DIR_OR_MCAP",
                    help="a run folder, rosbag2 folder or .mcap file (repeatable)")
    ap.add_argument("--epochs", type=int, default=3000,
                    help="most passes over the training set; early stopping usually ends sooner [3000]")
    ap.add_argument("--patience", type=int, default=150,
                    help="stop after this many epochs without progress of the validation loss and keep the "
                         "epoch of the lowest one; 0: run every --epochs, keep the last, constant learning rate "
                         "(the fixed-epoch training) [150]")
    ap.add_argument("--lr-patience", type=int, default=None,
                    help="multiply the learning rate by --lr-factor after this many epochs without progress "
                         "(0: constant) [50; 0 with --patience 0]")
    ap.add_argument("--lr-factor", type=float, default=0.5, help="learning-rate reduction on a plateau [0.5]")
    ap.add_argument("--min-delta", type=float, default=1e-3,
                    help="progress: a validation loss this fraction below the one of the last progress [0.001]")
    ap.add_argument("--val-fraction", type=float, default=0.2, help="share kept for validation [0.2]")
    ap.add_argument("--batch-size", type=int, default=256, help="transitions per Adam step [256]")
    ap.add_argument("--lr", type=float, default=None, help="Adam learning rate [the config's, 1e-3]")
    ap.add_argument("--seed", type=int, default=0, help="seed of the split, shuffling and network init [0]")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("predictor_offline.pt"),
                    help="checkpoint to write (PredictorRole format) [predictor_offline.pt]")
    ap.add_argument("--init", type=pathlib.Path, help="start from this PredictorRole checkpoint")
    ap.add_argument("--set", action="append", default=[], metavar="predictor.KEY=VALUE", dest="overrides",
                    help="a predictor option of the new predictor (core/config.py PredictorConfig; the value is "
                         "read as YAML, as ROS parameters are), e.g. predictor.frame=pair; repeatable; not with "
                         "--init, whose checkpoint holds its own")
    ap.add_argument("--preset", default="none", choices=["none", *PRESETS],
                    help="the predictor options of a core/presets.py preset for the new predictor (its predictor.* "
                         "fields; --set goes on top): transfer (other object counts), rollouts (long rollouts), "
                         "paper (the paper's predictor); not with --init [none]")
    ap.add_argument("--buffer-capacity", type=int, default=200_000,
                    help="prediction replay buffer capacity of the new checkpoint (the node continues with it; "
                         "the core saves the whole buffer array, so 2.5e6 makes a 0.4-1 GB file) [200000]")
    ap.add_argument("--json", type=pathlib.Path, help="also write the numbers here")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.epochs < 0 or args.batch_size < 1 or not 0.0 < args.val_fraction < 1.0 or args.buffer_capacity < 1:
        ap.error("need --epochs >= 0, --batch-size >= 1, --buffer-capacity >= 1 and 0 < --val-fraction < 1")
    if args.lr_patience is None:
        args.lr_patience = 50 if args.patience else 0
    sets = {}
    try:
        sets = predictor_overrides(args.overrides)
        args.overrides = {**preset_predictor_options(args.preset), **sets}
        AgentConfig.from_dict(args.overrides)
    except (ValueError, TypeError) as err:
        ap.error(str(err) if not sets or args.preset == "none" else f"--preset {args.preset} with --set: {err}")
    if args.overrides and args.init:
        ap.error(f"--{'set' if args.preset == 'none' else 'preset'} makes a new predictor; --init continues a "
                 "checkpoint with its own options: give one of them")
    if args.patience < 0 or args.lr_patience < 0 or not 0.0 < args.lr_factor <= 1.0 or not 0.0 <= args.min_delta < 1:
        ap.error("need --patience >= 0, --lr-patience >= 0, 0 < --lr-factor <= 1 and 0 <= --min-delta < 1")
    return args


def run(args) -> dict:
    from .core.roles import PredictorRole
    from .evaluation import batch_errors

    t0 = time.perf_counter()
    batch, scene, infos = load_transitions(args.bag)
    if args.init:
        if not args.init.is_file():
            raise OfflineDataError(f"{args.init}: no such checkpoint")
        try:
            role = PredictorRole.load(args.init)
        except Exception as err:  # noqa: BLE001
            raise OfflineDataError(f"{args.init}: not a PredictorRole checkpoint ({err})") from None
        if not role.matches(scene["initial_position"], scene["radii"], scene["masses"]):
            raise OfflineDataError(f"{args.init}: checkpoint of another scene than {infos[0]['path']}")
    else:
        data = {"seed": args.seed, "scene": infos[0]["scene_name"] or "recorded",
                "buffers.prediction_capacity": max(args.buffer_capacity, len(batch.focus))}
        if args.lr:
            data["predictor.lr"] = args.lr
        data.update(getattr(args, "overrides", {}))
        role = PredictorRole(AgentConfig.from_dict(data), scene["initial_position"], scene["radii"], scene["masses"])
    train_set, val_set = split_recording(role, batch, args.val_fraction, args.seed)
    set_torch_threads(role.config.train_threads)
    before = batch_errors(role.predictor, val_set)
    result = fit(role, train_set, val_set, args.seed, args.epochs, args.batch_size, args.patience,
                 args.lr_patience, args.lr_factor, args.min_delta, not args.no_progress)
    after = batch_errors(role.predictor, val_set)
    # The checkpoint holds what was learned from: the training transitions go into the role's buffer.
    for k in range(len(train_set.focus)):
        role.store(*(None if a is None else a[k] for a in train_set))
    role.save(args.out)
    out = {"bags": infos, "transitions": len(batch.focus), "train": len(train_set.focus), "val": len(val_set.focus),
           "epochs": args.epochs, "patience": args.patience, "lr_patience": args.lr_patience,
           "lr_factor": args.lr_factor, "min_delta": args.min_delta, "batch_size": args.batch_size, "seed": args.seed,
           "init": str(args.init or ""), "preset": getattr(args, "preset", "none"),
           "overrides": getattr(args, "overrides", {}), "best_epoch": result.best_epoch, "kept_epoch": result.kept_epoch,
           "epochs_run": result.epochs_run, "stopped": result.stopped, "before": before, "after": after,
           "train_loss": result.train_loss, "val_loss": result.val_loss, "lr": result.lr, "out": str(args.out),
           "seconds": time.perf_counter() - t0}
    per_topic = {}
    for info in infos:
        for topic, n in info.get("topics", {}).items():
            per_topic[topic] = per_topic.get(topic, 0) + n
    print(f"{out['transitions']} transitions from {len(infos)} bag(s)"
          + (f" ({', '.join(f'{t} {n}' for t, n in sorted(per_topic.items()))})" if len(per_topic) > 1 else "")
          + f": {out['train']} train, {out['val']} validation")
    if out["overrides"]:
        print("new predictor's options: " + ", ".join(f"{k}={v}" for k, v in out["overrides"].items())
              + (f" (--preset {out['preset']})" if out["preset"] != "none" else ""))
    label = "initial (--init)" if args.init else "untrained"
    print(f"validation 1-frame error, {label}: position {before['pos_err_m']:.5f} m, "
          f"velocity {before['vel_err_ms']:.4f} m/s")
    print(f"{describe(result, args.patience, args.epochs)}; validation loss {result.val_loss[0]:.4f} -> "
          f"{result.val_loss[result.kept_epoch]:.4f}")
    print(f"validation 1-frame error, epoch {result.kept_epoch}: position {after['pos_err_m']:.5f} m, "
          f"velocity {after['vel_err_ms']:.4f} m/s")
    print(f"checkpoint: {args.out} (predictor node: -p initial_checkpoint:={args.out})")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    return out


def recordings(run_dir) -> list[pathlib.Path]:
    """A run folder's recordings in the order they were made: recording/, then recording_1/, ... (one per
    --resume session)."""
    def order(p: pathlib.Path) -> int:
        tail = p.name[len("recording_"):]
        return int(tail) if tail.isascii() and tail.isdigit() else 0

    return sorted((p for p in pathlib.Path(run_dir).glob("recording*") if p.is_dir()), key=order)


def fit_run(run_dir, preset: str = "none", seed: int = 0, progress: bool = True) -> dict:
    """train_offline with its defaults and `preset`'s predictor options on every recording of an
    experiment's run folder (its --fit-offline): the checkpoint goes to <run_dir>/predictor_offline_<preset>.pt,
    the numbers to offline_<preset>.json. Raises OfflineDataError or McapError as run() does."""
    run_dir = pathlib.Path(run_dir)
    bags = recordings(run_dir)
    if not bags:
        raise OfflineDataError(f"{run_dir}: no recording*/ folder (was the run started with --no-record?)")
    argv = [a for b in bags for a in ("--bag", str(b))] + [
        "--preset", preset, "--seed", str(seed), "--out", str(run_dir / f"predictor_offline_{preset}.pt"),
        "--json", str(run_dir / f"offline_{preset}.json")] + ([] if progress else ["--no-progress"])
    return run(parse_args(argv))


def describe(result: TrainResult, patience: int, epochs: int) -> str:
    """One line: how many epochs ran, why they stopped, which epoch was kept."""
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


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        run(args)
    except (McapError, OfflineDataError) as err:
        print(f"train_offline: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
