#!/usr/bin/env python3
"""Non-stationary target: the paper's min(1, R + gamma max Q') against ours (DQNConfig.ns_target).

    python benchmarks/bench_ns_target.py [--seeds 0,1,2,3,4] [--json docs/bench/ns_target.json]

The no-ROS loop on the 3-object scene, 9 xy actions, non-stationary mode, until full action
coverage (or --cap), for each seed and each target form. Prints and records interactions to full
coverage (and / K) and the fraction of bootstrapped targets (no reset) that were exactly 1 while
R < 1: with our n-scaled softmax max Q' is about 1 while untried choices remain, so the clipped
form sets most of them to 1 and R no longer reaches the DQN.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import pathlib
import statistics
import sys

from common import machine, write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

FORMS = ("clipped", "saturating")


def one(job) -> dict:
    import time

    import torch

    from intuphys_agent.core import Agent, AgentConfig, run_loop
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    form, seed, cap = job
    torch.set_num_threads(1)
    cfg = AgentConfig.from_dict({"scene": "three_objects", "action_set": "9", "mode": "non_stationary", "seed": seed,
                                 "dqn.ns_target": form, "buffers.prediction_capacity": 50_000})
    world = World(load_scene("three_objects"), WorldConfig(mode="non_stationary", max_force=cfg.max_force))
    agent = Agent(cfg, world.initial_position, world.radii, world.masses)
    t = time.perf_counter()
    r = run_loop(world, agent, cap, True)
    world.close()
    lr = agent.learner
    return {"form": form, "seed": seed, "full_at": r.full_at, "interactions": r.interactions, "K": agent.coverage.K,
            "coverage": r.coverage, "bootstrapped_targets": lr.bootstrapped_targets,
            "clipped_targets": lr.clipped_targets,
            "clipped_fraction": lr.clipped_targets / max(1, lr.bootstrapped_targets),
            "seconds": time.perf_counter() - t}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--cap", type=int, default=1500)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "ns_target.json"), help="'' for none")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    jobs = [(f, s, args.cap) for f in FORMS for s in seeds]
    with mp.get_context("spawn").Pool(args.workers) as pool:
        runs = pool.map(one, jobs)
    print(f"machine: {machine()}")
    print("3-object scene, 9 actions, non-stationary: interactions to full coverage; bootstrapped targets at 1")
    for form in FORMS:
        rs = [r for r in runs if r["form"] == form]
        full = [r["full_at"] for r in rs if r["full_at"] is not None]
        frac = [r["clipped_fraction"] for r in rs]
        print(f"  {form:10s} full at {[r['full_at'] for r in rs]} (median {statistics.median(full) if full else '-'}, "
              f"K = {rs[0]['K']}); clipped fraction median {statistics.median(frac):.3f} "
              f"({min(frac):.3f}..{max(frac):.3f})")
    if args.json:
        write_json(args.json, "bench_ns_target", args, {"runs": runs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
