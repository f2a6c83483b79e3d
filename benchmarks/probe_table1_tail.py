#!/usr/bin/env python3
"""Where a Table 1 run's tail goes (issue 42): each greedy decision's normalized Q, read as the agent
reads it, by phase of the run (the share of the K triples tried before the decision).

    nice -n 19 python benchmarks/probe_table1_tail.py --config six_objects/27 --seeds 0-19 [--set KEY=VALUE]
        [--json docs/bench/table1_tail_probe.json]

The run is the reproduction's agent job's (same config, same World, one torch thread): the probe only
wraps DQNLearner.greedy to look at the array it takes the argmax of, so the choices and counts are the
run's (the script checks full_at against bench_table1's partial file where it has the seed). Per
phase: decisions, repeats (the argmax was a triple already tried), and for the repeats the gap
max nq - max over the untried nq and the rank of the best untried entry; for new choices the lead of the
best untried over the best tried. nq is DQNConfig's normalized Q (n * softmax over every (i, r, a): mean 1).
"""
from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

from intuphys_agent.core.config import parse_overrides

from bench_table1 import CAP, _seeds
from common import write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

PHASES = ((0.0, 0.5), (0.5, 0.9), (0.9, 0.95), (0.95, 1.0))
Q = (0.1, 0.25, 0.5, 0.75, 0.9)


def one(scene: str, actions: str, seed: int, overrides: dict) -> dict:
    import torch

    from intuphys_agent.core import Agent, AgentConfig, run_loop
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    torch.set_num_threads(1)
    # The agent job's config (reproduction.jobs.agent_job), so the run is the benchmark's.
    cfg = AgentConfig.from_dict({"scene": scene, "action_set": actions, "seed": seed, "selector": "agent",
                                 "mode": "stationary", "buffers.prediction_capacity": 200_000, **overrides})
    world = World(load_scene(scene), WorldConfig(mode=cfg.mode, max_force=cfg.max_force))
    agent = Agent(cfg, world.initial_position, world.radii, world.masses)
    k = agent.coverage.K
    rows = []
    greedy = agent.learner.greedy

    def probe(nq, *a, **kw):
        choice = greedy(nq, *a, **kw)
        tried = agent.coverage.counts.reshape(-1) > 0
        flat = np.asarray(nq, np.float64).reshape(-1)
        i, j, act = choice
        chosen = np.ravel_multi_index((i, int(agent.coverage.pairs.slot(i, j)), act), agent.coverage.shape)
        best_u = flat[~tried].max()
        best_t = flat[tried].max() if tried.any() else -np.inf
        rows.append((tried.sum() / k, bool(tried[chosen]), flat.max() - best_u, int((flat > best_u).sum()),
                     best_u - best_t, float(np.median(flat[~tried])),
                     float(np.median(flat[tried])) if tried.any() else np.nan))
        return choice

    agent.learner.greedy = probe
    res = run_loop(world, agent, CAP, True)
    world.close()
    out = {"scene": scene, "actions": actions, "seed": seed, "K": k, "full_at": res.full_at, "phases": []}
    a = np.array(rows, dtype=np.float64)
    for lo, hi in PHASES:
        m = (a[:, 0] >= lo) & (a[:, 0] < hi)
        rep = m & (a[:, 1] > 0)
        new = m & (a[:, 1] == 0)
        ph = {"share": [lo, hi], "decisions": int(m.sum()), "repeats": int(rep.sum()),
              "median_untried_nq": float(np.median(a[m, 5])) if m.any() else None,
              "median_tried_nq": float(np.nanmedian(a[m, 6])) if m.any() and not np.isnan(a[m, 6]).all() else None}
        if rep.any():
            ph["repeat_gap_quantiles"] = [float(x) for x in np.quantile(a[rep, 2], Q)]
            ph["repeat_rank_quantiles"] = [float(x) for x in np.quantile(a[rep, 3], Q)]
        if new.any() and np.isfinite(a[new, 4]).any():
            ph["new_lead_quantiles"] = [float(x) for x in np.quantile(a[new & np.isfinite(a[:, 4]), 4], Q)]
        out["phases"].append(ph)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="six_objects/27")
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args(argv)
    try:
        overrides = parse_overrides(args.set)
    except ValueError as err:
        ap.error(str(err))
    scene, actions = args.config.split("/")
    import multiprocessing as mp

    seeds = _seeds(args.seeds)
    with mp.get_context("spawn").Pool(args.workers) as pool:
        runs = pool.starmap(one, [(scene, actions, s, overrides) for s in seeds])
    for r in runs:
        print(f"{scene}/{actions} seed {r['seed']}: full at {r['full_at']} ({r['full_at'] / r['K']:.2f} K)")
        for ph in r["phases"]:
            g = ph.get("repeat_gap_quantiles")
            print(f"   tried {ph['share'][0]:.2f}-{ph['share'][1]:.2f}: {ph['decisions']} decisions, "
                  f"{ph['repeats']} repeats"
                  + (f"; repeat gap q10/50/90 {g[0]:.3f}/{g[2]:.3f}/{g[4]:.3f}, best untried rank median "
                     f"{ph['repeat_rank_quantiles'][2]:.0f}" if g else "")
                  + (f"; new lead q10/50/90 {ph['new_lead_quantiles'][0]:.3f}/{ph['new_lead_quantiles'][2]:.3f}/"
                     f"{ph['new_lead_quantiles'][4]:.3f}" if "new_lead_quantiles" in ph else "")
                  + f"; median nq untried {ph['median_untried_nq']:.3f} "
                    f"tried {ph['median_tried_nq'] or float('nan'):.3f}")
    if args.json:
        write_json(args.json, "probe_table1_tail", args, {"overrides": overrides, "runs": runs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
