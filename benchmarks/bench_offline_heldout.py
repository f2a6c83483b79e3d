#!/usr/bin/env python3
"""train_offline's held-out validation against the generated box pushes (issue 42).

    . scripts/env.sh && python benchmarks/bench_offline_heldout.py --run runs/<run>     # a recording
    python benchmarks/bench_offline_heldout.py --interactions 3000                      # records one first

On one recording of the graph (default: 3 objects, 27 actions, seed 0, run to the cap), for each
--seeds value: train_offline with its defaults (the split by distinct transition, early stopping
on it) and its figures, the held-out recording's pushed-sphere error beside the generalization
set's (the transfer benchmark's box pushes on the recording's scene) and their ratio (the issue's
target: within 2x); and which held-out pushes make the validation error, one row per distinct
transition. Then, with --curve-epochs, the same training for a fixed number of epochs (the default
schedule, no stop) with both errors every 10 epochs: what early stopping on the held-out split
gives away. With --budget-epochs, the fixed budget of a recording with too few distinct
transitions (train_offline.FIXED_EPOCHS): every copy of the first 20 distinct pushes, and the
first 20 transitions, trained without validation, the box error along the way.
Everything goes to --json (docs/bench/offline_heldout.json), with the machine.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

from common import machine, write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

BUDGET_MARKS = (0, 10, 30, 100, 200, 300, 500, 1000, 2000, 3000)  # epochs at which the fixed budget is scored


def record(interactions: int, tmp: pathlib.Path) -> pathlib.Path:
    """One run of the real graph (installed `experiment`), 3 objects, 27 actions, seed 0, to the cap."""
    from ament_index_python.packages import get_package_prefix

    lib = pathlib.Path(get_package_prefix("intuphys_agent")) / "lib" / "intuphys_agent"
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["ROS_DOMAIN_ID"] = str(200 + os.getpid() % 30)
    p = subprocess.run([str(lib / "experiment"), "--max-interactions", str(interactions), "--no-stop-at-full-coverage",
                        "--seed", "0", "--runs-dir", str(tmp / "runs"), "--quiet", "--timeout", "1800"],
                       capture_output=True, text=True, env=env, timeout=1900)
    if p.returncode != 0:
        raise SystemExit(f"experiment exited {p.returncode}: {p.stderr[-2000:]}")
    (run,) = [d for d in (tmp / "runs").iterdir() if d.is_dir()]
    return run


def pushed_rows(predictor, batch, keys) -> list[dict]:
    """Per distinct transition of `batch`: its push, copies, the pushed sphere's mean error and motion, and how
    far the spheres not pushed moved (> 0: the push made a collision within the frame)."""
    i = np.arange(len(batch.focus))
    forces = np.zeros_like(batch.before_pos)
    forces[i, batch.focus] = batch.force
    pp, _ = predictor.predict(batch.before_pos, batch.before_vel, forces, frames=1)
    err = np.linalg.norm(pp[i, batch.focus] - batch.after_pos[i, batch.focus], axis=-1)
    motion = np.linalg.norm(batch.after_pos[i, batch.focus] - batch.before_pos[i, batch.focus], axis=-1)
    rows = []
    for k in np.unique(keys):
        m = keys == k
        j = int(np.flatnonzero(m)[0])
        others = np.delete(np.linalg.norm(batch.after_pos[j] - batch.before_pos[j], axis=-1), batch.focus[j])
        rows.append({"focus": int(batch.focus[j]), "force_n": batch.force[j].tolist(), "copies": int(m.sum()),
                     "pos_err_mm": 1000 * float(err[m].mean()), "motion_mm": 1000 * float(motion[m].mean()),
                     "others_moved_mm": 1000 * float(others.max())})
    return sorted(rows, key=lambda r: -r["pos_err_mm"])


def defaults(run: pathlib.Path, seed: int, tmp: pathlib.Path) -> dict:
    from intuphys_agent import offline as tr
    from intuphys_agent.core.roles import PredictorRole

    t = time.perf_counter()
    r = tr.run(tr.parse_args(["--bag", str(run), "--seed", str(seed), "--out", str(tmp / f"s{seed}.pt"),
                              "--no-progress"]))
    wall = time.perf_counter() - t
    out = {"seed": seed, "wall_s": wall, **tr.fit_summary(r), "after": r["after"], "box": r["box"],
           "best_epoch": r["best_epoch"], "transitions_train": r["train"], "transitions_val": r["val"]}
    if r["held_out"]:
        batch, _, _ = tr.load_transitions([run])
        s = tr.split_held_out(batch, 0.2, seed)
        keys = tr.transition_keys(batch)[s.val_idx]
        out["val_pushes"] = pushed_rows(PredictorRole.load(tmp / f"s{seed}.pt").predictor, s.val, keys)
    return out


def new_role(scene, seed: int):
    from intuphys_agent.core import AgentConfig
    from intuphys_agent.core.roles import PredictorRole

    cfg = AgentConfig.from_dict({"seed": seed, "scene": "three_objects", "buffers.prediction_capacity": 200_000})
    return PredictorRole(cfg, scene["initial_position"], scene["radii"], scene["masses"])


def curve(run: pathlib.Path, seed: int, epochs: int) -> dict:
    """train_offline's training on its held-out split for `epochs` epochs (its schedule, no stop)."""
    from intuphys_agent import offline as tr
    from intuphys_agent.evaluation import batch_errors

    batch, scene, infos = tr.load_transitions([run])
    role = new_role(scene, seed)
    s = tr.held_out_recording(role, batch, 0.2, seed)
    box = tr.box_pushes(infos[0], scene)
    rows, calls = [], [0]

    def seam():
        e = calls[0]
        calls[0] += 1
        v = tr.validation_loss(role.predictor, s.val)
        if e % 10 == 0:
            a, b = batch_errors(role.predictor, s.val), tr.box_errors(role.predictor, box)
            rows.append({"epoch": e, "val_loss": v, "val_pushed_mm": 1000 * a["pos_err_pushed_m"],
                         "box_pushed_mm": 1000 * b["pos_pushed_m"], "val_pushed_ms": a["vel_err_pushed_ms"],
                         "box_pushed_ms": b["vel_pushed_ms"]})
        return v

    tr.set_torch_threads()
    r = tr.train(role.predictor, s.train, epochs, 256, seed, False, patience=0, lr_patience=50, lr_factor=0.5,
                 min_delta=1e-3, val_loss_fn=seam)
    best_box = min(rows, key=lambda x: x["box_pushed_mm"])
    return {"seed": seed, "epochs": epochs, "rows": rows, "val_loss_min_epoch": int(np.argmin(r.val_loss)),
            "box_min_epoch": best_box["epoch"], "box_min_mm": best_box["box_pushed_mm"]}


def budget(run: pathlib.Path, epochs: int, seed: int = 0) -> dict:
    """The fixed budget on recordings with too few distinct transitions to hold any out."""
    from intuphys_agent import offline as tr

    batch, scene, infos = tr.load_transitions([run])
    keys = tr.transition_keys(batch)
    box = tr.box_pushes(infos[0], scene)
    subsets = {"every copy of the first 20 distinct pushes": np.flatnonzero(keys < 20),
               "the first 20 transitions": np.arange(20)}
    out = {}
    for name, idx in subsets.items():
        sub = tr.subset(batch, idx)
        role = new_role(scene, seed)
        s = tr.held_out_recording(role, sub, 0.2, seed)
        assert s.val is None, name
        marks, calls = {}, [0]

        def seam():
            e = calls[0]
            calls[0] += 1
            if e in BUDGET_MARKS:
                b = tr.box_errors(role.predictor, box)
                marks[e] = {"box_pushed_mm": 1000 * b["pos_pushed_m"], "box_pushed_ms": b["vel_pushed_ms"]}
            return 0.0

        tr.set_torch_threads()
        t = time.perf_counter()
        tr.train(role.predictor, s.train, epochs, 256, seed, False, val_loss_fn=seam)
        out[name] = {"transitions": int(len(idx)), "distinct": s.distinct, "wall_s": time.perf_counter() - t,
                     "box_by_epoch": {str(k): v for k, v in sorted(marks.items())}}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=pathlib.Path, help="a run folder with a recording (default: record one)")
    ap.add_argument("--interactions", type=int, default=3000, help="the recording's length without --run [3000]")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--curve-epochs", type=int, default=600, help="0: no curve [600]")
    ap.add_argument("--budget-epochs", type=int, default=3000, help="0: no fixed-budget sweep [3000]")
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "offline_heldout.json"), help="'' for none")
    args = ap.parse_args(argv)
    from intuphys_agent import offline as tr

    out = {"constants": {"KEY_DECIMALS": tr.KEY_DECIMALS, "MIN_DISTINCT": tr.MIN_DISTINCT,
                         "FIXED_EPOCHS": tr.FIXED_EPOCHS, "BOX_PUSHES": tr.BOX_PUSHES, "BOX_SEED": tr.BOX_SEED}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        run = args.run or record(args.interactions, tmp)
        out["recording"] = {"run": str(run) if args.run else f"recorded here: {args.interactions} interactions, seed 0"}
        for name in ("args.json", "summary.json"):  # how the recording was made (experiment's own files)
            if (run / name).is_file():
                import json

                d = json.loads((run / name).read_text())
                keep = ("scene", "actions", "mode", "seed", "max_interactions", "no_stop_at_full_coverage", "preset",
                        "envs", "reset_jitter", "outcome", "interactions", "full_coverage_at", "composed")
                out["recording"][name.split(".")[0]] = {k: d[k] for k in keep if k in d}
        out["defaults"] = [defaults(run, s, tmp) for s in args.seeds]
        if args.curve_epochs:
            out["curve"] = curve(run, args.seeds[0], args.curve_epochs)
        if args.budget_epochs:
            out["fixed_budget"] = budget(run, args.budget_epochs)
    d = out["defaults"]
    out["recording"].update({k: d[0][k] for k in ("transitions", "distinct")})
    ratios = [x["val_to_box"]["pos"] for x in d if x["val_to_box"]]
    out["ratio_pos"] = {"per_seed": ratios, "median": float(np.median(ratios)),
                        "within_2x": int(sum(r <= 2 for r in ratios)), "seeds": len(ratios)}
    print(f"machine: {machine()}")
    for x in d:
        r = x["val_to_box"] or {}
        print(f"  seed {x['seed']}: {x['transitions']} transitions, {x['distinct']} distinct "
              f"({x['train_distinct']} train, {x['val_distinct']} held out); kept epoch {x['kept_epoch']} of "
              f"{x['epochs_run']}; pushed sphere held out "
              f"{1000 * (x['val_pushed_position_error_m'] or float('nan')):.3f} mm, box "
              f"{1000 * x['box_pushed_position_error_m']:.3f} mm, ratio {r.get('pos', float('nan')):.2f}x")
    if "curve" in out:
        c = out["curve"]
        print(f"  curve, seed {c['seed']}: lowest validation loss at epoch {c['val_loss_min_epoch']}, lowest box error "
              f"{c['box_min_mm']:.3f} mm at epoch {c['box_min_epoch']}")
    for name, b in out.get("fixed_budget", {}).items():
        print(f"  fixed budget, {name} ({b['transitions']} transitions, {b['distinct']} distinct): box [mm] "
              + ", ".join(f"{k}: {v['box_pushed_mm']:.3f}" for k, v in b["box_by_epoch"].items()))
    if args.json:
        write_json(args.json, "bench_offline_heldout", args, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
