#!/usr/bin/env python3
"""Issue 14's first target, measured as it is written: one 8-object / 75-action run of 75,000
interactions (the paper's cap; not stopped at full coverage) on this machine, timed end to end.

    python benchmarks/bench_75k.py                       # E = 8, predictor_per_round, train_overlap (~15 min)
    python benchmarks/bench_75k.py --envs 4 --no-overlap --json ''
    python benchmarks/bench_75k.py --tiny --json /tmp/75k.json   # seconds: the script runs
    python benchmarks/bench_75k.py --set predictor.contact=none --cap 6000 --json /tmp/none.json

One process, core.agent.run_loop_many (bench_envs.one), the rate read every 1/40 of the run, so a
reader sees whether it holds as the buffers fill. The target is 15 minutes (83 interactions/s).
At each of those points the run so far goes to `<json>.partial.json` (the --json path with
.partial before its suffix), replaced by the --json file when the run ends: a run stopped for time
still leaves its rate, and never overwrites the artefact of a finished one.
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import time

from intuphys_agent.core.config import parse_overrides

import bench_envs
from common import machine, write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

TARGET_MINUTES = 15.0
TARGET_INTERACTIONS = 75_000


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--mode", default="predictor_per_round", choices=bench_envs.MODES)
    ap.add_argument("--no-overlap", action="store_true", help="train_overlap false (one core for training)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cap", type=int, help="interactions [75,000; --tiny: 200]")
    ap.add_argument("--tiny", action="store_true",
                    help="seconds: tiny networks, 3 objects, 9 actions, 200 interactions (unless --cap)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="an AgentConfig field (dotted, YAML value), e.g. predictor.contact=none; repeatable")
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "envs_75k.json"), help="'' for none")
    args = ap.parse_args(argv)
    scene, actions = "eight_objects", "75"
    try:
        overrides = parse_overrides(args.set)
    except ValueError as err:
        ap.error(str(err))
    if args.tiny:
        scene, actions = "three_objects", "9"
        overrides = {**bench_envs.TINY, **overrides}
    if args.cap is None:
        args.cap = 200 if args.tiny else TARGET_INTERACTIONS
    job = {"scene": scene, "actions": actions, "envs": args.envs, "mode": args.mode, "seed": args.seed,
           "cap": args.cap, "mark": args.cap, "to_full": False, "stop_at_full": False,
           "overlap": not args.no_overlap, "overrides": overrides}
    print(f"machine: {machine()}; {scene} |A|={actions}, E={args.envs} {args.mode}, "
          f"train_overlap {not args.no_overlap}, {args.cap} interactions"
          + "".join(f", {k}={v}" for k, v in overrides.items() if k not in bench_envs.TINY), flush=True)
    t0 = time.perf_counter()
    partial = partial_path(args.json) if args.json else None

    def so_far(points, agent):
        n, t = points[-1]
        write_json(partial, "bench_75k", args, {
            "setting": "partial", "interactions": n, "seconds": t, "interactions_per_s": n / t,
            "projected_minutes": TARGET_INTERACTIONS / (n / t) / 60, "target_minutes": TARGET_MINUTES,
            "full_at": agent.coverage.full_at, "job": job, "points": points}, quiet=True)

    run = bench_envs.one(job, so_far if partial else None)
    minutes = run["seconds"] / 60
    pts = []
    for n, t in run["points"] + [(run["interactions"], run["seconds"])]:
        if not pts or n > pts[-1][0]:  # a round's E callbacks share one count: its first time stands
            pts.append((n, t))
    segments = [{"from": a[0], "to": b[0], "interactions_per_s": (b[0] - a[0]) / (b[1] - a[1])}
                for a, b in zip(pts, pts[1:]) if b[1] > a[1]]
    # The target is for the paper's cap: a shorter run says only what its rate projects.
    met = run["interactions"] >= TARGET_INTERACTIONS and minutes <= TARGET_MINUTES
    verdict = ("met" if met else "NOT met") if args.cap >= TARGET_INTERACTIONS else (
        f"not measured: a {args.cap}-interaction run; its rate projects 75,000 in "
        f"{TARGET_INTERACTIONS / run['interactions_per_s'] / 60:.1f} min")
    print(f"{run['interactions']} interactions in {minutes:.1f} min ({run['interactions_per_s']:.1f}/s; "
          f"target {TARGET_MINUTES:.0f} min: {verdict}); full coverage at {run['full_at']}")
    if segments:
        rates = [s["interactions_per_s"] for s in segments]
        print(f"rate per 1/40 of the run: first {rates[0]:.1f}/s, last {rates[-1]:.1f}/s, "
              f"min {min(rates):.1f}/s, max {max(rates):.1f}/s")
    if args.json:
        write_json(args.json, "bench_75k", args, {"setting": "tiny" if args.tiny else "full", "run": run,
                                                  "minutes": minutes, "target_minutes": TARGET_MINUTES, "met": met,
                                                  "segments": segments, "seconds": time.perf_counter() - t0})
        partial.unlink(missing_ok=True)
    return 0


def partial_path(path: str) -> pathlib.Path:
    p = pathlib.Path(path)
    return p.with_name(f"{p.stem}.partial{p.suffix}")


if __name__ == "__main__":
    sys.exit(main())
