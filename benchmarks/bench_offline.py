#!/usr/bin/env python3
"""Offline training against the online predictor of the same run (train_offline's defaults).

    python benchmarks/bench_offline.py [--interactions 2000] [--json docs/bench/offline.json]

Records one run of the real graph (installed `experiment`, 3 objects, 27 actions, seed 0, to the
interaction count, not stopping at full coverage), then on the same validation split (0.2 of the
recording, seed 0) compares the 1-frame error of the pushed sphere: the predictor node's own
checkpoint (trained online), train_offline with its defaults (early stopping), and 30 fixed epochs.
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


def pushed_errors(predictor, b) -> dict:
    from intuphys_agent.evaluation import batch_errors

    e = batch_errors(predictor, b)
    i = np.arange(len(b.focus))
    forces = np.zeros_like(b.before_pos)
    forces[i, b.focus] = b.force
    pp, pv = predictor.predict(b.before_pos, b.before_vel, forces, frames=1)
    e["pushed_pos_m"] = float(np.linalg.norm(pp[i, b.focus] - b.after_pos[i, b.focus], axis=-1).mean())
    e["pushed_vel_ms"] = float(np.linalg.norm(pv[i, b.focus] - b.after_vel[i, b.focus], axis=-1).mean())
    return e


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--interactions", type=int, default=2000)
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "offline.json"), help="'' for none")
    args = ap.parse_args(argv)
    from ament_index_python.packages import get_package_prefix

    from intuphys_agent import offline as tr
    from intuphys_agent.core.roles import PredictorRole

    lib = pathlib.Path(get_package_prefix("intuphys_agent")) / "lib" / "intuphys_agent"
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["ROS_DOMAIN_ID"] = str(200 + os.getpid() % 30)
    out = {"interactions": args.interactions}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        t = time.perf_counter()
        p = subprocess.run([str(lib / "experiment"), "--max-interactions", str(args.interactions),
                            "--no-stop-at-full-coverage", "--seed", "0", "--runs-dir", str(tmp / "runs"), "--quiet",
                            "--timeout", "1200"], capture_output=True, text=True, env=env, timeout=1300)
        if p.returncode != 0:
            raise SystemExit(f"experiment exited {p.returncode}: {p.stderr[-2000:]}")
        out["record_s"] = time.perf_counter() - t
        (run,) = [d for d in (tmp / "runs").iterdir() if d.is_dir()]
        batch, _, _ = tr.load_transitions([run])
        _, val = tr.split(batch, 0.2, 0)
        out["online"] = pushed_errors(PredictorRole.load(run / "checkpoints" / "predictor.pt").predictor, val)
        for name, extra in (("offline_default", []), ("offline_30_fixed", ["--epochs", "30", "--patience", "0"])):
            js = tmp / f"{name}.json"
            t = time.perf_counter()
            rc = tr.main(["--bag", str(run), "--out", str(tmp / f"{name}.pt"), "--json", str(js), "--no-progress",
                          *extra])
            if rc != 0:
                raise SystemExit(f"train_offline {name} exited {rc}")
            import json

            info = json.loads(js.read_text())
            out[name] = {**pushed_errors(PredictorRole.load(tmp / f"{name}.pt").predictor, val),
                         "wall_s": time.perf_counter() - t,
                         **{k: info[k] for k in ("kept_epoch", "epochs_run", "stopped") if k in info}}
    print(f"machine: {machine()}")
    for k in ("online", "offline_default", "offline_30_fixed"):
        e = out[k]
        print(f"  {k:18s} pushed sphere {e['pushed_pos_m'] * 1000:.3f} mm / {e['pushed_vel_ms']:.4f} m/s"
              + (f"; kept epoch {e['kept_epoch']} of {e['epochs_run']}, {e['wall_s']:.0f} s"
                 if "kept_epoch" in e else ""))
    if args.json:
        write_json(args.json, "bench_offline", args, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
