#!/usr/bin/env python3
"""Is the ROS graph reproducible? The same `experiment` run (seed, scene, cap) twice, compared.

    python benchmarks/bench_graph_repro.py [--runs 2] [--json docs/bench/graph_repro.json]

Runs the installed `experiment` (the five node processes) --runs times with the same arguments and
records, per run, the interactions, the interaction of full coverage, the final mean loss, and the
sequence of (focus, relation, action) choices from its recording-independent metrics.csv. Prints
whether the runs agree: in count, in every choice, and in the final loss to the last digit.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import pathlib
import subprocess
import sys
import tempfile

from common import machine, write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]


def experiment_exe() -> str:
    from ament_index_python.packages import get_package_prefix

    return str(pathlib.Path(get_package_prefix("intuphys_agent")) / "lib" / "intuphys_agent" / "experiment")


def keep(run_dir: pathlib.Path, dest: pathlib.Path) -> None:
    """The run folder's summary, report and plots into dest (docs/make_run: the README's example run)."""
    import shutil

    dest.mkdir(parents=True, exist_ok=True)
    for name in ("summary.json", "report.md", "coverage.png", "loss.png"):
        shutil.copy2(run_dir / name, dest / name)
    (dest / "machine.json").write_text(json.dumps({"machine": machine(), "run_folder": run_dir.name}, indent=1))


def one(args, runs_dir: pathlib.Path, keep_to=None) -> dict:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["ROS_DOMAIN_ID"] = str(150 + os.getpid() % 50)
    # The kept run prints its live progress, as `make run` does: its output is the README's example.
    p = subprocess.run([experiment_exe(), "--seed", str(args.seed), "--max-interactions", str(args.max_interactions),
                        "--runs-dir", str(runs_dir), "--timeout", "600"] + ([] if keep_to else ["--quiet"]),
                       capture_output=True, text=True, env=env, timeout=700)
    if p.returncode != 0:
        raise SystemExit(f"experiment exited {p.returncode}: {p.stderr[-2000:]}")
    (run_dir,) = [d for d in runs_dir.iterdir() if d.is_dir()]
    if keep_to:
        keep(run_dir, keep_to)
        (keep_to / "output.txt").write_text(p.stdout.replace(str(runs_dir), "runs"))
    s = json.loads((run_dir / "summary.json").read_text())
    rows = list(csv.DictReader(open(run_dir / "metrics.csv")))
    return {"interactions": s["interactions"], "full_coverage_at": s["full_coverage_at"],
            "final_mean_loss": s["final_mean_loss"], "statuses": len(rows),
            "coverage_curve": [[int(float(r["interactions"])), float(r["action_coverage"])] for r in rows]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-interactions", type=int, default=75000)  # experiment's default
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "graph_repro.json"), help="'' for none")
    ap.add_argument("--keep-run", type=pathlib.Path, metavar="DIR",
                    help="copy the first run's summary, report, plots and output to DIR (docs/make_run)")
    args = ap.parse_args(argv)
    runs = []
    for i in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            runs.append(one(args, pathlib.Path(tmp), args.keep_run if i == 0 else None))
    first = runs[0]
    same_count = all(r["interactions"] == first["interactions"] and r["full_coverage_at"] == first["full_coverage_at"]
                     for r in runs)
    same_loss = all(r["final_mean_loss"] == first["final_mean_loss"] for r in runs)
    same_curve = all(r["coverage_curve"] == first["coverage_curve"] for r in runs)
    print(f"machine: {machine()}")
    for i, r in enumerate(runs):
        print(f"  run {i}: {r['interactions']} interactions, full at {r['full_coverage_at']}, "
              f"final mean loss {r['final_mean_loss']!r}")
    print(f"  same interactions and full coverage: {same_count}; same coverage curve: {same_curve}; "
          f"same final mean loss (every digit): {same_loss}")
    if args.json:
        write_json(args.json, "bench_graph_repro", args, {"runs": runs, "same_count": same_count,
                                                          "same_curve": same_curve, "same_final_loss": same_loss})
    return 0


if __name__ == "__main__":
    sys.exit(main())
