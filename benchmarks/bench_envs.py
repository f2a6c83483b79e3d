#!/usr/bin/env python3
"""E parallel environments in the no-ROS loop (issue 14): interactions per second and interactions to
full coverage over K, for E = 1, 2, 4, 8 and both AgentConfig.parallel_updates values, side by side.

    python benchmarks/bench_envs.py            # the full setting (docs/bench/envs.json; ~half an hour)
    python benchmarks/bench_envs.py --quick    # a few minutes: fewer seeds, short 8-object runs
    python benchmarks/bench_envs.py --tiny --json /tmp/envs.json   # seconds: the script runs

One process, one torch thread, the runs one after another and interleaved (for each seed every
variant in turn), so a slow spell of the shared machine falls on all of them. Each run is
core.agent.run_loop_many: E pybullet Worlds, one Agent. 3 objects / 27 actions run to full coverage
for every variant; 8 objects / 75 actions (about 6000 interactions at E = 1) run to full coverage
only for the variants in --coverage8 and are capped at --cap8 interactions otherwise. Throughput is
also read at --cap8 interactions in every 8-object run (the steps grow dearer as more distinct
pushes enter the batch, so only equal spans compare). For E = 1 the parallel_updates values are
one (tests/core/test_parallel_envs.py), so each E = 1 run is done once and stands for every mode.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import time

from common import machine, write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

MODES = ("per_transition", "per_round", "predictor_per_round")  # the order of the rows
# Where a run spends its interactions: when it has tried these fractions of the K triples. Full coverage
# is 1.0; a parallel setting can be faster to the first ones and still lose it all in the tail.
MILESTONES = (0.5, 0.8, 0.9, 0.95, 1.0)
TINY = {"predictor.hidden": 16, "predictor.relation_dim": 8, "predictor.batch_size": 32,
        "dqn.hidden": 16, "dqn.relation_dim": 8, "dqn.batch_size": 32,
        "buffers.prediction_capacity": 1000, "buffers.actor_capacity": 300}


def one(job: dict, on_point=None) -> dict:
    """One run: E worlds, one agent, until full coverage or the cap; times read at `mark` interactions.
    `on_point(points, agent)` is called at each of the ~40 points (interactions, seconds) the run records."""
    import torch

    from intuphys_agent.core import Agent, AgentConfig, run_loop_many
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    torch.set_num_threads(1)
    data = {"scene": job["scene"], "action_set": job["actions"], "seed": job["seed"],
            "parallel_updates": job["mode"], "buffers.prediction_capacity": 200_000, **job.get("overrides", {})}
    cfg = AgentConfig.from_dict(data)
    # train_overlap (the Agent's, opt-in): the worker named, else a process, as before it was recorded
    overlap = (job.get("overlap_worker") or "process") if job.get("overlap") else None
    worlds = [World(load_scene(job["scene"]), WorldConfig(mode="stationary", max_force=cfg.max_force))
              for _ in range(job["envs"])]
    agent = Agent(cfg, worlds[0].initial_position, worlds[0].radii, worlds[0].masses, train_overlap=overlap)
    mark, at_mark = job["mark"], [None]
    milestones = {}  # fraction of the K triples tried -> interaction count when it was first reached
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()

    # (interactions, seconds): rates over any span of the run. A round ends on a multiple of E, so the
    # spacing is one too (1875 with E = 8 had met a round's end only every 15,000 interactions).
    e = job["envs"]
    every, points = max(e, job["cap"] // 40 // e * e), [(0, 0.0)]

    def watch(info):
        if at_mark[0] is None and agent.interactions >= mark:
            at_mark[0] = time.perf_counter() - t0
        if info.new_triple:
            tried = agent.coverage.triple_fraction()
            for f in MILESTONES:
                if tried >= f:
                    milestones.setdefault(f, agent.interactions)
        if agent.interactions % every == 0 and agent.interactions != points[-1][0]:  # once a round
            points.append((agent.interactions, time.perf_counter() - t0))
            if on_point is not None:
                on_point(points, agent)

    res = run_loop_many(worlds, agent, job["cap"], job.get("stop_at_full", True), watch)
    seconds = time.perf_counter() - t0
    agent.close()  # train_overlap's worker process, if any
    for w in worlds:
        w.close()
    k = agent.coverage.K
    out = {**{key: job[key] for key in ("scene", "actions", "envs", "mode", "seed", "cap", "to_full")},
           "overlap": job.get("overlap", False), "overlap_worker": overlap,
           "K": k, "full_at": res.full_at, "ratio_to_K": None if res.full_at is None else res.full_at / k,
           "interactions": res.interactions, "coverage": res.coverage, "seconds": seconds,
           "interactions_per_s": res.interactions / seconds, "mark": mark,
           "interactions_per_s_at_mark": None if at_mark[0] is None else mark / at_mark[0],
           "interactions_per_s_second_half": second_half_rate(points + [(res.interactions, seconds)]),
           "points": points,
           "milestones": {str(f): n for f, n in sorted(milestones.items())},
           "predictor_updates": agent.predictor.updates, "dqn_updates": agent.learner.updates,
           "loadavg_1min": [load0, os.getloadavg()[0]]}
    full = "-" if res.full_at is None else f"{res.full_at} ({res.full_at / k:.2f} K)"
    worker = f" {job['overlap_worker']}" if job.get("overlap_worker") else ""
    print(f"  {job['scene']} |A|={job['actions']} E={job['envs']} {job['mode']:14s}"
          f"{' overlap' if job.get('overlap') else ''}{worker} seed {job['seed']}: "
          f"{res.interactions} interactions in {seconds:.1f} s ({out['interactions_per_s']:.1f}/s), full at {full}",
          flush=True)
    return out


def second_half_rate(points) -> float | None:
    """Interactions/s from the first point at or past half the run to its end: the steps grow dearer
    as distinct pushes fill the batches, so a run's later rate is the one a longer run would keep."""
    n_end, t_end = points[-1]
    half = next(((n, t) for n, t in points if n >= n_end / 2), None)
    return None if half is None or t_end <= half[1] else (n_end - half[0]) / (t_end - half[1])


def jobs_of(args) -> list[dict]:
    """Every variant of a seed before the next seed; each variant once per --overlap setting, in turn
    (workers: without train_overlap, with its thread worker, with its process worker)."""
    w = args.overlap_worker
    overlaps = {"off": ((False, None),), "on": ((True, w),), "both": ((False, None), (True, w)),
                "workers": ((False, None), (True, "thread"), (True, "process"))}[args.overlap]
    return [{**j, "overlap": o, "overlap_worker": worker} for j in _variants(args) for o, worker in overlaps]


def overlap_of(r) -> object:
    """A run's or row's train_overlap as one key: False, True (artefacts from before overlap_worker, whose
    worker was a thread), 'thread' or 'process'."""
    return bool(r.get("overlap")) and (r.get("overlap_worker") or True)


def _variants(args) -> list[dict]:
    envs = [int(e) for e in args.envs.split(",")]
    out = []
    three = {"scene": "three_objects", "actions": args.actions3}
    modes = [m for m in MODES if m in args.modes.split(",")]
    for seed in ([] if args.skip3 else (int(s) for s in args.seeds3.split(","))):  # each seed's variants, then the next
        for e in envs:
            for mode in (modes[:1] if e == 1 else modes):  # E = 1: the modes are one run
                out.append({**three, "envs": e, "mode": mode, "seed": seed, "cap": args.cap3, "mark": args.cap3,
                            "to_full": True})
    if args.skip8:
        return out
    batched = [x for x in modes if x != "per_transition"]
    cov8 = {(int(e), m) for e in args.coverage8.split(",") if e
            for m in (("per_transition",) if int(e) == 1 else batched)}
    eight = {"scene": "eight_objects", "actions": "75"}
    for seed in (int(s) for s in args.seeds8.split(",")):
        for e in envs:
            for mode in (modes[:1] if e == 1 else modes):
                covered = (e, mode) in cov8
                out.append({**eight, "envs": e, "mode": mode, "seed": seed, "mark": args.cap8,
                            "cap": args.cap_full8 if covered else args.cap8, "to_full": covered})
    return out


def stats(values):
    v = sorted(x for x in values if x is not None)
    return None if not v else {"median": statistics.median(v), "min": v[0], "max": v[-1], "n": len(v)}


def aggregate(runs: list[dict]) -> list[dict]:
    """One row per (scene, actions, E, mode, overlap): throughput and full coverage / K, and each over
    E = 1 with the same train_overlap (and, for throughput, over E = 1 without it: today's one environment)."""
    rows = []
    keys = sorted({(r["scene"], r["actions"], r["envs"], r["mode"], overlap_of(r)) for r in runs},
                  key=lambda k: (k[0] != "three_objects", k[1], k[2], MODES.index(k[3]), str(k[4]) != "False",
                                 str(k[4])))
    for scene, actions, e, mode, overlap in keys:
        rs = [r for r in runs if (r["scene"], r["actions"], r["envs"], r["mode"], overlap_of(r))
              == (scene, actions, e, mode, overlap)]
        base = [r for r in runs if (r["scene"], r["actions"], r["envs"], overlap_of(r))
                == (scene, actions, 1, overlap)]
        plain = [r for r in runs if (r["scene"], r["actions"], r["envs"], overlap_of(r))
                 == (scene, actions, 1, False)]
        full = [r["ratio_to_K"] for r in rs]
        thr = [r["interactions_per_s_at_mark"] or r["interactions_per_s"] for r in rs]
        thr1 = [r["interactions_per_s_at_mark"] or r["interactions_per_s"] for r in base]
        k1 = [r["ratio_to_K"] for r in base if r["ratio_to_K"] is not None]
        thr0 = [r["interactions_per_s_at_mark"] or r["interactions_per_s"] for r in plain]
        row = {"scene": scene, "actions": actions, "envs": e, "mode": mode, "overlap": bool(overlap),
               "overlap_worker": overlap if isinstance(overlap, str) else None, "runs": len(rs),
               "interactions_per_s": stats(thr), "full_over_K": stats(full),
               "interactions_per_s_second_half": stats([r["interactions_per_s_second_half"] for r in rs
                                                        if r["to_full"]]),
               "full_reached": sum(x is not None for x in full), "full_runs": sum(r["to_full"] for r in rs),
               "speedup_over_E1": statistics.median(thr) / statistics.median(thr1) if thr1 else None,
               "speedup_over_E1_no_overlap": statistics.median(thr) / statistics.median(thr0) if thr0 else None,
               "full_over_K_vs_E1": (statistics.median([x for x in full if x is not None]) / statistics.median(k1)
                                     if k1 and any(x is not None for x in full) else None),
               "milestones": _milestones(rs, base)}
        rows.append(row)
    return rows


def _milestones(rs: list[dict], base: list[dict]) -> dict:
    """Per MILESTONES fraction: mean interactions to it over the runs that reached it, the same for E = 1
    (same train_overlap), their ratio, and the mean decisions (rounds of E choices) to it."""
    out = {}
    for f in MILESTONES:
        key = str(f)
        mine = [r["milestones"][key] for r in rs if key in r.get("milestones", {})]
        ones = [r["milestones"][key] for r in base if key in r.get("milestones", {})]
        if not mine:
            continue
        e = rs[0]["envs"]
        out[key] = {"mean": statistics.fmean(mine), "n": len(mine),
                    "rounds_mean": statistics.fmean(-(-n // e) for n in mine),
                    "over_E1": statistics.fmean(mine) / statistics.fmean(ones) if ones else None}
    return out


def targets(rows: list[dict]) -> dict:
    """Issue 14's targets, measured: each with the figure it rests on (None where not measured)."""
    def row(scene, e, mode, overlap):
        return next((r for r in rows if r["scene"] == scene and r["envs"] == e and r["mode"] == mode
                     and overlap_of(r) == overlap), None)
    out = {}
    for r in rows:  # a 75,000-interaction run in 15 min; the later half of a coverage run is what it would keep
        if r["scene"] == "eight_objects" and (r["envs"] == 1 or r["mode"] != "per_transition"):
            late = r["interactions_per_s_second_half"]
            rate = late["median"] if late else r["interactions_per_s"]["median"]
            out[f"eight_75_at_least_83_per_s_E{r['envs']}_{r['mode']}{_tag(r)}"] = {
                "interactions_per_s": rate, "over": "second half of a coverage run" if late else
                "the first --cap8 interactions", "minutes_for_75000": 75_000 / rate / 60, "met": rate >= 83}
    for mode, overlap in ((m, o) for m in MODES for o in (False, True, "thread", "process")):
        for scene in ("three_objects", "eight_objects"):
            r = row(scene, 4, mode, overlap)
            if r and r["speedup_over_E1"] is not None:
                out[f"E4_3x_{scene}_{mode}{_tag(r)}"] = {"speedup": r["speedup_over_E1"],
                                                         "met": r["speedup_over_E1"] >= 3}
            for e in (2, 4, 8):
                r = row(scene, e, mode, overlap)
                if r and r["full_over_K_vs_E1"] is not None:
                    out[f"coverage_within_10pct_{scene}_E{e}_{mode}{_tag(r)}"] = {
                        "full_over_K_vs_E1": r["full_over_K_vs_E1"], "met": r["full_over_K_vs_E1"] <= 1.10}
    return out


def _tag(r) -> str:
    return ("_overlap" + (f"_{r['overlap_worker']}" if r.get("overlap_worker") else "")) if r.get("overlap") else ""


def table(rows: list[dict]) -> str:
    def s(st, digits=1):
        return "-" if st is None else f"{st['median']:.{digits}f} ({st['min']:.{digits}f}..{st['max']:.{digits}f})"
    lines = [f"{'scene':14s} {'|A|':>3s} {'E':>2s} {'parallel_updates':24s} {'runs':>4s} "
             f"{'interactions/s':>22s} {'x E=1':>6s} {'full coverage / K':>22s} {'x E=1':>6s}"]
    for r in rows:
        sp = "-" if r["speedup_over_E1"] is None else f"{r['speedup_over_E1']:.2f}"
        kv = "-" if r["full_over_K_vs_E1"] is None else f"{r['full_over_K_vs_E1']:.2f}"
        full = s(r["full_over_K"], 2) + (f" {r['full_reached']}/{r['full_runs']}" if r["full_runs"] else "")
        mode = (r["mode"] + ("+overlap" if r.get("overlap") else "")
                + (f" {r['overlap_worker']}" if r.get("overlap_worker") else ""))
        lines.append(f"{r['scene']:14s} {r['actions']:>3s} {r['envs']:2d} {mode:24s} {r['runs']:4d} "
                     f"{s(r['interactions_per_s']):>22s} {sp:>6s} {full if r['full_runs'] else '-':>22s} {kv:>6s}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", default="1,2,4,8")
    ap.add_argument("--modes", default="per_transition,per_round",
                    help=f"parallel_updates values, of {', '.join(MODES)} (per_transition first: E = 1 runs it)")
    ap.add_argument("--seeds3", default="0,1,2", help="seeds of the 3-object runs")
    ap.add_argument("--actions3", default="27")
    ap.add_argument("--cap3", type=int, default=1620, help="interaction cap of a 3-object run (10 K)")
    ap.add_argument("--seeds8", default="0", help="seeds of the 8-object / 75-action runs")
    ap.add_argument("--cap8", type=int, default=1500, help="8-object runs not in --coverage8 stop here")
    ap.add_argument("--coverage8", default="1,4,8",
                    help="E values whose 8-object run goes to full coverage (every mode but per_transition; "
                         "E = 1: the one mode)")
    ap.add_argument("--cap-full8", type=int, default=16_800, help="cap of an 8-object coverage run (4 K)")
    ap.add_argument("--skip8", action="store_true", help="3-object runs only")
    ap.add_argument("--skip3", action="store_true", help="8-object runs only")
    ap.add_argument("--overlap", choices=("off", "on", "both", "workers"), default="off",
                    help="the Agent's train_overlap in the runs; both: each variant without and with it, in turn; "
                         "workers: without it, with its thread worker and with its process worker, in turn")
    ap.add_argument("--overlap-worker", choices=("process", "thread"), default="process",
                    help="train_overlap's worker in the runs with it (--overlap on or both)")
    ap.add_argument("--quick", action="store_true", help="a few minutes: 2 seeds, 8 objects capped at 300")
    ap.add_argument("--tiny", action="store_true", help="seconds: tiny networks, 9 actions, E = 1, 2")
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "envs.json"), help="'' for none")
    args = ap.parse_args(argv)
    overrides = {}
    if args.quick:
        args.seeds3, args.cap8, args.coverage8 = "0,1", 300, ""
    if args.tiny:
        args.envs, args.seeds3, args.actions3, args.cap3, args.skip8 = "1,2", "0", "9", 60, True
        args.modes = ",".join(MODES)
        overrides = TINY
    jobs = jobs_of(args)
    for j in jobs:
        j["overrides"] = overrides
    print(f"machine: {machine()}; {len(jobs)} runs, one torch thread, one after another", flush=True)
    # A short run first, not recorded: the first forward and backward passes of a process pay torch's
    # one-time set-up, which would otherwise fall on whichever variant runs first.
    if not args.tiny:
        one({**jobs[0], "envs": 1, "cap": 20, "mark": 20, "to_full": False})
    t0 = time.perf_counter()
    runs = []
    for j in jobs:
        runs.append(one(j))
        if args.json and len(runs) < len(jobs):  # what is done so far, should the machine's time run out
            write_json(args.json, "bench_envs", args, {"setting": "partial", "runs": runs, "of": len(jobs),
                                                       "rows": aggregate(runs)})
    rows = aggregate(runs)
    print(f"\n{time.perf_counter() - t0:.0f} s. Median (min..max) over seeds; x E=1: ratio of medians. "
          "8-object throughput over the first --cap8 interactions.")
    print(table(rows))
    tg = targets(rows)
    for name, t in tg.items():
        figures = ", ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in t.items() if k != "met")
        print(f"  target {name}: {'met' if t['met'] else 'NOT met'} ({figures})")
    if args.json:
        setting = "tiny" if args.tiny else "quick" if args.quick else "full"
        write_json(args.json, "bench_envs", args, {"setting": setting, "rows": rows, "targets": tg, "runs": runs,
                                                   "seconds": time.perf_counter() - t0})
    return 0


if __name__ == "__main__":
    sys.exit(main())
