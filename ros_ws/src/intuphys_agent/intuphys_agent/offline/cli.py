"""`train_offline`'s command line, and fit_run (a run folder's recording, as experiment --fit-offline
fits it)."""
from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

from intuphys_agent.core.config import AgentConfig
from intuphys_agent.core.presets import PRESETS
from intuphys_agent.core.seeding import set_torch_threads
from intuphys_agent.recording import McapError

from .data import KEY_DECIMALS, MIN_DISTINCT, OfflineDataError, held_out_recording, load_transitions, recordings
from .fit import (
    BOX_PUSHES,
    box_errors,
    box_pushes,
    comparison_lines,
    describe,
    fit,
    predictor_overrides,
    preset_predictor_options,
    val_to_box,
)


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
    ap.add_argument("--box-pushes", type=int, default=BOX_PUSHES,
                    help="generated box pushes of the transfer benchmark to score the kept predictor on beside the "
                         f"validation set (generalization; 0: none) [{BOX_PUSHES}]")
    ap.add_argument("--json", type=pathlib.Path, help="also write the numbers here")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if (args.epochs < 0 or args.batch_size < 1 or not 0.0 < args.val_fraction < 1.0 or args.buffer_capacity < 1
            or args.box_pushes < 0):
        ap.error("need --epochs >= 0, --batch-size >= 1, --buffer-capacity >= 1, --box-pushes >= 0 and "
                 "0 < --val-fraction < 1")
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
    from intuphys_agent.core.roles import PredictorRole
    from intuphys_agent.evaluation import batch_errors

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
    held = held_out_recording(role, batch, args.val_fraction, args.seed)
    train_set, val_set = held.train, held.val
    set_torch_threads()
    before = batch_errors(role.predictor, val_set) if val_set is not None else None
    box = box_pushes(infos[0], scene, args.box_pushes)
    box_before = box_errors(role.predictor, box)
    result = fit(role, train_set, val_set, args.seed, args.epochs, args.batch_size, args.patience,
                 args.lr_patience, args.lr_factor, args.min_delta, not args.no_progress)
    after = batch_errors(role.predictor, val_set) if val_set is not None else None
    box_after = box_errors(role.predictor, box)
    # The checkpoint holds what was learned from: the training transitions go into the role's buffer.
    for k in range(len(train_set.focus)):
        role.store(*(None if a is None else a[k] for a in train_set))
    role.save(args.out)
    out = {"bags": infos, "transitions": len(batch.focus), "train": len(train_set.focus),
           "val": 0 if val_set is None else len(val_set.focus), "distinct": held.distinct,
           "train_distinct": held.train_distinct, "val_distinct": held.val_distinct,
           "shared_distinct": held.shared_distinct, "held_out": val_set is not None, "no_validation": held.note,
           "val_fraction": args.val_fraction, "key_decimals": KEY_DECIMALS, "min_distinct": MIN_DISTINCT,
           "epochs": args.epochs, "patience": args.patience, "lr_patience": args.lr_patience,
           "lr_factor": args.lr_factor, "min_delta": args.min_delta, "batch_size": args.batch_size, "seed": args.seed,
           "init": str(args.init or ""), "preset": getattr(args, "preset", "none"),
           "overrides": getattr(args, "overrides", {}), "best_epoch": result.best_epoch,
           "kept_epoch": result.kept_epoch,
           "epochs_run": result.epochs_run, "stopped": result.stopped, "before": before, "after": after,
           "box": {**box.info, "before": box_before, "after": box_after},
           "val_to_box": val_to_box(after, box_after),
           "train_loss": result.train_loss, "val_loss": result.val_loss, "lr": result.lr, "out": str(args.out),
           "seconds": time.perf_counter() - t0}
    per_topic = {}
    for info in infos:
        for topic, n in info.get("topics", {}).items():
            per_topic[topic] = per_topic.get(topic, 0) + n
    print(f"{out['transitions']} transitions ({out['distinct']} distinct) from {len(infos)} bag(s)"
          + (f" ({', '.join(f'{t} {n}' for t, n in sorted(per_topic.items()))})" if len(per_topic) > 1 else "")
          + (f": {out['train']} train ({out['train_distinct']} distinct), {out['val']} validation "
             f"({out['val_distinct']} distinct, held out: {out['shared_distinct']} on both sides)"
             if val_set is not None else ""))
    if val_set is None:  # the one line that says there is no validation error
        print(f"train_offline: {held.note} of {result.epochs_run} epochs")
    if out["overrides"]:
        print("new predictor's options: " + ", ".join(f"{k}={v}" for k, v in out["overrides"].items())
              + (f" (--preset {out['preset']})" if out["preset"] != "none" else ""))
    label = "initial (--init)" if args.init else "untrained"
    if val_set is not None:
        print(f"validation 1-frame error, {label}: position {before['pos_err_m']:.5f} m, "
              f"velocity {before['vel_err_ms']:.4f} m/s")
        print(f"{describe(result, args.patience, args.epochs)}; validation loss {result.val_loss[0]:.4f} -> "
              f"{result.val_loss[result.kept_epoch]:.4f}")
        print(f"validation 1-frame error, epoch {result.kept_epoch}: position {after['pos_err_m']:.5f} m, "
              f"velocity {after['vel_err_ms']:.4f} m/s")
    else:
        print(describe(result, args.patience, args.epochs))
    for line in comparison_lines(out):
        print(line)
    print(f"checkpoint: {args.out} (predictor node: -p initial_checkpoint:={args.out})")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    return out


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


def fit_summary(r: dict) -> dict:
    """run()'s figures as experiment --fit-offline puts them in summary.json (and report.md): the
    held-out recording's 1-frame errors (None without a validation set) beside the generalization set's."""
    after, box = r.get("after") or {}, (r.get("box") or {}).get("after") or {}
    return {"transitions": r["transitions"], "distinct": r["distinct"], "train_distinct": r["train_distinct"],
            "val_distinct": r["val_distinct"], "held_out": r["held_out"], "no_validation": r["no_validation"],
            "kept_epoch": r["kept_epoch"], "epochs_run": r["epochs_run"], "stopped": r["stopped"],
            "val_position_error_m": after.get("pos_err_m"), "val_velocity_error_ms": after.get("vel_err_ms"),
            "val_pushed_position_error_m": after.get("pos_err_pushed_m"),
            "val_pushed_velocity_error_ms": after.get("vel_err_pushed_ms"),
            "box_pushes": box.get("pushes", 0), "box_pushed_position_error_m": box.get("pos_pushed_m"),
            "box_pushed_velocity_error_ms": box.get("vel_pushed_ms"), "val_to_box": r.get("val_to_box")}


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
