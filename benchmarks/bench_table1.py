#!/usr/bin/env python3
"""Table 1 with its tail (issue 42): our agent's stationary runs to full coverage on many seeds, and
per configuration the mean, median, 90th percentile and worst seed, in interactions and in K = N(N-1)|A|.

    nice -n 19 python benchmarks/bench_table1.py [--set dqn.KEY=VALUE ...] [--against JSON] [--seeds3 0-19]
        [--seeds6 0-19] [--seeds8 0-9] [--configs all] [--workers 2] [--json docs/bench/table1_tail.json]
    python benchmarks/bench_table1.py --summary-only [--json ...]   (figures from the partial file, no run)

Each run is the reproduction's agent job (intuphys_agent.reproduction.jobs.run_job, on its process-pool
executor): the no-ROS loop (core.agent.run_loop) with the pybullet World, one torch thread, the default
config plus --set, cap 75,000 interactions (the paper's), stopped at full coverage. No wall guard: a run
paused (SIGSTOP) for hours must not be cut short and counted.

Resumable: every finished run is appended to `runs/bench_table1/<json stem>.partial.jsonl` (ignored by
git) with the commit it started at; on restart the runs already there (same configuration, seed and
overrides) are skipped, and the artefact is rewritten from all of them after each run ("complete" says
whether every requested run is in). Coverage counts depend on the CPU model, not on the load: the
partial file refuses runs from another CPU model.
"""
from __future__ import annotations

import argparse
import datetime
import json
import pathlib
import sys
import time

import numpy as np

from intuphys_agent.core.config import parse_overrides
from intuphys_agent.reproduction.executor import PoolExecutor
from intuphys_agent.reproduction.jobs import job_seconds
from intuphys_agent.reproduction.provenance import git_info
from intuphys_agent.reproduction.study import CONFIGS, SCENE_LABEL, K_of

from common import cpu_model, write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

CAP = 75000
# Shares of the K triples at which each run's interaction count is kept (where the tail begins).
MILESTONES = (0.5, 0.8, 0.9, 0.95, 0.99, 1.0)
NO_GUARD_S = 1e9  # agent_job's wall guard, off: a paused run goes on where it stopped


def _seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += range(int(a), int(b) + 1)
        elif part:
            out.append(int(part))
    return out


def _key(run: dict) -> tuple:
    return (run["scene"], run["actions"], int(run["seed"]), json.dumps(run["overrides"], sort_keys=True))


def stats(counts: list[int], k: int) -> dict:
    """Mean, median, 90th percentile (numpy's linear interpolation) and worst of interactions to full
    coverage, and the same over K."""
    a = np.asarray(counts, np.float64)
    s = {"mean": float(a.mean()), "median": float(np.median(a)), "p90": float(np.percentile(a, 90)),
         "worst": int(a.max()), "best": int(a.min()), "sd": float(a.std(ddof=1)) if len(a) > 1 else None}
    return {**s, **{f"{n}_K": (v / k if v is not None else None) for n, v in s.items()}}


def tail_split(runs: list[dict], k: int) -> dict | None:
    """Where the interactions beyond K go: a run needs at least ceil(s K) interactions to have tried a
    share s of the K triples; what it spends beyond that before the milestone, and beyond K - ceil(s K)
    after it, is its excess over K, split at s = 0.9 and 0.95 (means over the runs that reached full
    coverage, and the share of their summed excess that falls after the milestone)."""
    runs = [r for r in runs if r.get("milestones") and r["milestones"].get("0.9") is not None]
    if not runs:
        return None
    out = {"runs": len(runs), "mean_excess_over_K": float(np.mean([r["full_at"] - k for r in runs])),
           "mean_interactions_to": {m: float(np.mean([r["milestones"][m] for r in runs]))
                                    for m in map("{:g}".format, MILESTONES)}}
    total = sum(r["full_at"] - k for r in runs)
    for s in (0.9, 0.95):
        need = max(1, int(np.ceil(s * k - 1e-9)))
        after = [(r["full_at"] - r["milestones"][f"{s:g}"]) - (k - need) for r in runs]
        out[f"mean_excess_after_{s:g}"] = float(np.mean(after))
        out[f"share_of_excess_after_{s:g}"] = float(sum(after) / total) if total > 0 else None
    return out


def summarize(runs: list[dict], configs, seeds: dict) -> list[dict]:
    rows = []
    for scene, actions in configs:
        k = K_of(scene, actions)
        mine = sorted((r for r in runs if (r["scene"], r["actions"]) == (scene, actions)), key=lambda r: r["seed"])
        if not mine:
            continue
        reached = [r for r in mine if r["full_at"] is not None]
        row = {"scene": scene, "actions": actions, "K": k, "seeds": [r["seed"] for r in mine],
               "interactions": [r["full_at"] for r in mine], "of": len(seeds[scene]),
               "not_reached": [r["seed"] for r in mine if r["full_at"] is None],
               "milestones": {m: [r.get("milestones", {}).get(m) for r in mine]
                              for m in map("{:g}".format, MILESTONES)}}
        # A seed that did not reach full coverage counts as the cap (a lower bound), and is named.
        row.update(stats([r["full_at"] if r["full_at"] is not None else CAP for r in mine], k) if mine else {})
        row["target"] = {"every_seed_at_most_2K": row["worst_K"] <= 2.0 and not row["not_reached"],
                         "mean_at_most_1.3K": row["mean_K"] <= 1.3}
        row["reached"] = len(reached)
        row["tail"] = tail_split(reached, k)
        rows.append(row)
    return rows


def against(rows: list[dict], base: dict) -> list[dict]:
    """Per configuration, these runs against another artefact of this script (`base`, e.g. today's default)
    on the seeds both have: the two means, their ratio, and the seeds each is better on."""
    out = []
    by = {(r["scene"], r["actions"]): r for r in base["rows"]}
    for r in rows:
        b = by.get((r["scene"], r["actions"]))
        if b is None:
            continue
        mine, theirs = dict(zip(r["seeds"], r["interactions"])), dict(zip(b["seeds"], b["interactions"]))
        seeds = sorted(set(mine) & set(theirs))
        c = [mine[s] if mine[s] is not None else CAP for s in seeds]
        o = [theirs[s] if theirs[s] is not None else CAP for s in seeds]
        if not seeds:
            continue
        out.append({"scene": r["scene"], "actions": r["actions"], "K": r["K"], "seeds": seeds,
                    "mean": float(np.mean(c)),
                    "base_mean": float(np.mean(o)), "ratio_of_means": float(np.mean(c) / np.mean(o)),
                    "mean_K": float(np.mean(c)) / r["K"], "base_mean_K": float(np.mean(o)) / r["K"],
                    "worst_K": max(c) / r["K"], "base_worst_K": max(o) / r["K"],
                    "better_seeds": [s for s, x, y in zip(seeds, c, o) if x < y],
                    "worse_seeds": [s for s, x, y in zip(seeds, c, o) if x > y],
                    "mean_not_worse": bool(np.mean(c) <= np.mean(o))})
    return out


def print_against(rows: list[dict], path) -> None:
    print(f"against {path} (same seeds):")
    print("| configuration | seeds | base mean (K) | this mean (K) | ratio of means | base worst / K | this worst / K |"
          " seeds better / worse |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {SCENE_LABEL[r['scene']]} / {r['actions']} | {len(r['seeds'])} | {r['base_mean']:.0f} "
              f"({r['base_mean_K']:.2f}) | {r['mean']:.0f} ({r['mean_K']:.2f}) | {r['ratio_of_means']:.3f} | "
              f"{r['base_worst_K']:.2f} | {r['worst_K']:.2f} | {len(r['better_seeds'])} / {len(r['worse_seeds'])} |")


def print_rows(rows: list[dict]) -> None:
    print("| configuration | K | seeds | mean | median | p90 | worst (seed) | mean / K | median / K | p90 / K "
          "| worst / K | every seed <= 2.0 K | mean <= 1.3 K |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        worst_seed = r["seeds"][int(np.argmax([c if c is not None else CAP for c in r["interactions"]]))]
        print(f"| {SCENE_LABEL[r['scene']]} / {r['actions']} | {r['K']} | {len(r['seeds'])} of {r['of']} | "
              f"{r['mean']:.0f} | {r['median']:.0f} | {r['p90']:.0f} | {r['worst']} ({worst_seed}) | "
              f"{r['mean_K']:.2f} | {r['median_K']:.2f} | {r['p90_K']:.2f} | {r['worst_K']:.2f} | "
              f"{'yes' if r['target']['every_seed_at_most_2K'] else 'no'} | "
              f"{'yes' if r['target']['mean_at_most_1.3K'] else 'no'} |")
    for r in rows:
        t = r.get("tail")
        if t:
            print(f"  {SCENE_LABEL[r['scene']]} / {r['actions']}: mean excess over K {t['mean_excess_over_K']:.0f} "
                  f"interactions, {t['mean_excess_after_0.9']:.0f} of it after 90 % of K tried "
                  f"({100 * (t['share_of_excess_after_0.9'] or 0):.0f} %), {t['mean_excess_after_0.95']:.0f} "
                  f"after 95 % ({100 * (t['share_of_excess_after_0.95'] or 0):.0f} %)")
    for r in rows:
        print(f"  {SCENE_LABEL[r['scene']]} / {r['actions']} per seed: "
              + ", ".join(f"{s}: {c}" for s, c in zip(r["seeds"], r["interactions"]))
              + (f"; not reached at the cap: seeds {r['not_reached']}" if r["not_reached"] else ""))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override (repeatable)")
    ap.add_argument("--seeds3", default="0-19", help="seeds of the 3-object configurations [0-19]")
    ap.add_argument("--seeds6", default="0-19", help="seeds of the 6-object configurations [0-19]")
    ap.add_argument("--seeds8", default="0-9", help="seeds of the 8-object configurations [0-9]")
    ap.add_argument("--configs", default="all", help="'all' or scene/actions,... (e.g. six_objects/27)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes [2]")
    ap.add_argument("--json", type=pathlib.Path, default=ROOT / "docs" / "bench" / "table1_tail.json")
    ap.add_argument("--against", type=pathlib.Path, metavar="JSON",
                    help="also compare with another artefact of this script (e.g. today's default), seed by seed")
    ap.add_argument("--summary-only", action="store_true",
                    help="run nothing: figures and artefact from the partial file")
    args = ap.parse_args(argv)
    try:
        overrides = parse_overrides(args.set)
    except ValueError as err:
        ap.error(str(err))
    seeds = {"three_objects": _seeds(args.seeds3), "six_objects": _seeds(args.seeds6),
             "eight_objects": _seeds(args.seeds8)}
    configs = CONFIGS if args.configs == "all" else [tuple(c.split("/")) for c in args.configs.split(",")]
    partial = ROOT / "runs" / "bench_table1" / f"{args.json.stem}.partial.jsonl"
    partial.parent.mkdir(parents=True, exist_ok=True)
    done = {}
    if partial.exists():
        for line in partial.read_text().splitlines():
            if not line.strip():
                continue
            try:
                r = json.loads(line)
            except json.JSONDecodeError:  # a line cut by a kill mid-write: that run is done again
                continue
            if r.get("cpu") != cpu_model():
                print(f"bench_table1: {partial} holds a run on {r.get('cpu')!r}, this is {cpu_model()!r}: coverage "
                      "counts differ across CPU models; use another --json", file=sys.stderr)
                return 2
            done[_key(r)] = r
    jobs = [{"selector": "agent", "kind": "agent", "overrides": overrides, "scene": s, "actions": a, "seed": seed,
             "cap": CAP, "budget_s": NO_GUARD_S, "milestones": MILESTONES}
            for s, a in configs for seed in seeds[s]]
    wanted = {_key(j) for j in jobs}
    todo = [j for j in jobs if _key(j) not in done]
    todo.sort(key=job_seconds)  # cheapest first: whole configurations come in early, for progress figures
    started = datetime.datetime.now().isoformat(timespec="seconds")
    t0 = time.perf_counter()

    def write(final: bool) -> list[dict]:
        runs = [r for key, r in done.items() if key in wanted]
        rows = summarize(runs, configs, seeds)
        per_seed = [{k: r.get(k) for k in ("scene", "actions", "seed", "full_at", "interactions", "stopped", "seconds",
                                           "milestones", "git", "started")} for r in sorted(
            runs, key=lambda r: (CONFIGS.index((r["scene"], r["actions"])), r["seed"]))]
        commits = sorted({r["git"]["commit"] + ("+core-dirty" if r["git"]["core_dirty"] else "") for r in runs})
        extra = {}
        if args.against:
            base = json.loads(args.against.read_text())
            extra["against"] = {"path": str(args.against), "overrides": base.get("overrides"),
                                "run_commits": base.get("run_commits"), "rows": against(rows, base)}
        write_json(args.json, "bench_table1", args, {**extra,
            "overrides": overrides, "cap": CAP, "complete": len(runs) == len(wanted), "runs_done": len(runs),
            "runs_wanted": len(wanted), "run_commits": commits, "cpu": cpu_model(),
            "this_invocation": {"started": started, "wall_s": time.perf_counter() - t0},
            "p90": "numpy.percentile(counts, 90), linear interpolation", "rows": rows, "runs": per_seed},
            quiet=not final)
        return rows, extra

    print(f"bench_table1: {len(jobs)} runs wanted, {len(jobs) - len(todo)} already in {partial}, {len(todo)} to run on "
          f"{args.workers} processes; overrides {overrides}"
          + (" (--summary-only: none is run)" if args.summary_only else ""),
          flush=True)
    if todo and not args.summary_only:
        info = git_info()  # the code each run starts with: the workers import the checkout now
        for j in todo:
            j["git"] = info
        with open(partial, "a") as fh:
            for r in PoolExecutor(args.workers).run(todo):
                if "error" in r:
                    print(f"bench_table1: {r['scene']}/{r['actions']} seed {r['seed']}: {r['error']}\n"
                          f"{r.get('traceback', '')}", file=sys.stderr, flush=True)
                    continue  # not stored: done again on the next start
                r.pop("curve", None)
                r.pop("config", None)
                r.update(overrides=overrides, git=info, cpu=cpu_model(), started=started)
                fh.write(json.dumps(r) + "\n")
                fh.flush()
                done[_key(r)] = r
                k = r["K"]
                print(f"  [{time.perf_counter() - t0:7.0f} s] {r['scene']}/{r['actions']} seed {r['seed']}: full at "
                      f"{r['full_at']} ({r['full_at'] / k if r['full_at'] else float('nan'):.2f} K; {r['stopped']}, "
                      f"{r['seconds']:.0f} s); 90 % of K tried at {r['milestones']['0.9']}", flush=True)
                write(final=False)
    rows, extra = write(final=True)
    print_rows(rows)
    if extra:
        print_against(extra["against"]["rows"], args.against)
    return 0


if __name__ == "__main__":
    sys.exit(main())
