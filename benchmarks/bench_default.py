#!/usr/bin/env python3
"""A candidate default against Table 1: our agent's Table 1 runs with a config change, beside the
committed reproduction's runs of the same seeds.

    python benchmarks/bench_default.py --set predictor.prior=free_flight \\
        [--seeds 0,1,2,3,4] [--configs all] [--check-seeds 0,1] [--json docs/bench/default_prior.json]

Issue 10's rule for any new default: interactions to full coverage stay within 10 % of today's,
per configuration. The runs are the reproduction's agent job (intuphys_agent.reproduction.jobs: no-ROS
loop, one torch thread, cap 75000), so the committed report's agent runs (`--report`) are the baseline
for the same seeds.
Coverage counts depend on the machine (README, "Across machines") but not on the load, so the
baseline is valid only on the report's CPU model: the script refuses another one, and reruns
`--check-seeds` of the 3-object baseline here to show the counts are the report's.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import pathlib
import statistics
import sys
import time

from intuphys_agent import reproduction as reproduce
from intuphys_agent.core.config import parse_overrides

from common import cpu_model, write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]


def job(kind, key, seed, overrides, budget):
    return {"selector": "agent", "kind": kind, "overrides": overrides, "scene": key[0], "actions": key[1],
            "seed": seed, "cap": 75000, "budget_s": budget}


def compare(candidate: list[dict], baseline: dict) -> list[dict]:
    """Per configuration: mean interactions to full coverage of the candidate and of the baseline over
    the same seeds, their ratio, and the seeds that did not reach it."""
    rows = []
    for key in reproduce.CONFIGS:
        c = sorted((r for r in candidate if (r["scene"], r["actions"]) == key), key=lambda r: r["seed"])
        if not c:
            continue
        b = [baseline.get((key, r["seed"])) for r in c]
        cf = [r["full_at"] for r in c]
        bf = [r["full_at"] if r else None for r in b]
        both = [(x, y) for x, y in zip(cf, bf) if x is not None and y is not None]
        cm = statistics.mean(x for x, _ in both) if both else None
        bm = statistics.mean(y for _, y in both) if both else None
        rows.append({"scene": key[0], "actions": key[1], "seeds": [r["seed"] for r in c], "candidate": cf,
                     "baseline": bf, "candidate_mean": cm, "baseline_mean": bm,
                     "ratio": cm / bm if both else None,
                     "not_reached": [r["seed"] for r in c if r["full_at"] is None]})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override (repeatable)")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--configs", default="all", help="'all' or scene/actions,... (e.g. three_objects/27)")
    ap.add_argument("--check-seeds", default="0,1", help="3-object baseline seeds rerun here ('' for none)")
    ap.add_argument("--report", type=pathlib.Path, default=ROOT / "reports" / "2026-12-15b",
                    help="the reproduction whose agent runs are the baseline ('' for none: on another CPU model, "
                         "compare with --against instead)")
    ap.add_argument("--against", type=pathlib.Path, metavar="JSON",
                    help="also compare with an earlier artefact of this script (its candidate runs: today's "
                         "default, e.g. docs/bench/default_prior.json), run on the same CPU model")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--budget-s", type=float, default=7200, help="wall guard of one run [s]")
    ap.add_argument("--json", type=pathlib.Path, help="artefact path")
    args = ap.parse_args(argv)
    try:
        overrides = parse_overrides(args.set)
    except ValueError as err:
        ap.error(str(err))
    report = args.report if str(args.report) not in ("", ".") else None
    baseline = {}
    if report is not None:
        res = json.loads((report / "results.json").read_text())
        if res["machine"]["cpu"] != cpu_model():
            print(f"bench_default: the baseline {report} ran on {res['machine']['cpu']!r}, this is {cpu_model()!r}; "
                  "coverage counts differ across CPU models, so the comparison would mean nothing (--report '' and "
                  "--against an artefact of this CPU model)", file=sys.stderr)
            return 2
        baseline = {((r["scene"], r["actions"]), r["seed"]): r for r in res["runs"] if r["kind"] == "agent"}
    today = None
    if args.against:
        prev = json.loads(args.against.read_text())
        cpu = prev["machine"].split(",")[0]  # write_json's machine line starts with the CPU model
        if cpu != cpu_model():
            print(f"bench_default: {args.against} ran on {cpu!r}, this is {cpu_model()!r}", file=sys.stderr)
            return 2
        today = {((r["scene"], r["actions"]), r["seed"]): r for r in prev["runs"] if r["kind"] == "candidate"}
    seeds = [int(s) for s in args.seeds.split(",") if s != ""]
    configs = reproduce.CONFIGS if args.configs == "all" else [tuple(c.split("/")) for c in args.configs.split(",")]
    jobs = [job("candidate", key, s, overrides, args.budget_s) for key in configs for s in seeds]
    jobs += [job("baseline_rerun", ("three_objects", a), int(s), {}, args.budget_s)
             for a in ("27", "75") for s in args.check_seeds.split(",") if s != "" and report is not None]
    jobs.sort(key=lambda j: -reproduce.job_seconds(j))
    print(f"bench_default: {len(jobs)} runs on {args.workers} processes, overrides {overrides}", flush=True)
    t0 = time.perf_counter()
    runs = []
    with mp.get_context("spawn").Pool(args.workers) as pool:
        for r in pool.imap_unordered(reproduce.run_job, jobs):
            if "error" in r:
                print(r["traceback"], file=sys.stderr)
                raise SystemExit(f"bench_default: {r['kind']} {r['scene']}/{r['actions']} seed {r['seed']}: "
                                 f"{r['error']}")
            r.pop("curve", None)
            runs.append(r)
            print(f"  [{time.perf_counter() - t0:6.0f} s] {r['kind']} {r['scene']}/{r['actions']} seed {r['seed']}: "
                  f"full at {r['full_at']} ({r['stopped']}, {r['seconds']:.0f} s)", flush=True)
    cand = [r for r in runs if r["kind"] == "candidate"]
    rerun = [{"scene": r["scene"], "actions": r["actions"], "seed": r["seed"], "full_at": r["full_at"],
              "report": baseline[((r["scene"], r["actions"]), r["seed"])]["full_at"]}
             for r in runs if r["kind"] == "baseline_rerun"]
    rows = compare(cand, baseline) if report is not None else None
    rows_today = compare(cand, today) if today is not None else None
    for label, table in (("the report", rows), (str(args.against), rows_today)):
        if table is None:
            continue
        print(f"against {label}:")
        for row in table:
            ratio = f"{row['ratio']:.3f}" if row["ratio"] is not None else "n/a"
            print(f"  {row['scene']}/{row['actions']}: candidate {row['candidate']} mean {row['candidate_mean']}, "
                  f"baseline {row['baseline']} mean {row['baseline_mean']}, ratio {ratio}"
                  + (f", not reached: seeds {row['not_reached']}" if row["not_reached"] else ""))
    for r in rerun:
        print(f"baseline rerun {r['scene']}/{r['actions']} seed {r['seed']}: {r['full_at']} here, "
              f"{r['report']} in the report")
    if args.json:
        write_json(args.json, "bench_default", args, {"overrides": overrides,
                                                      "baseline_report": (str(report.relative_to(ROOT)) if report
                                                                          else None),
                                                      "wall_s": time.perf_counter() - t0, "rows": rows,
                                                      "against": str(args.against) if args.against else None,
                                                      "rows_against": rows_today,
                                                      "baseline_rerun": rerun, "runs": runs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
