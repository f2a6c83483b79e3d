#!/usr/bin/env python3
"""CPU cost of one interaction of the paper's method (preset `paper`) and of our default, per
configuration, to budget issue 41's runs before launching them.

    nice -n 19 python benchmarks/bench_paper_cost.py [--interactions 600] [--warmup 100]
        [--json docs/bench/paper_cost.json]

Each configuration runs the reproduction's agent job setup (the no-ROS loop with the pybullet World,
one torch thread, prediction buffer 200,000) for --interactions interactions without stopping at full
coverage; the figure is the process CPU time (time.process_time, so another engineer's load on the
shared cores does not enter it) per interaction after the first --warmup ones (the batches are full
size from the first step: both buffers sample with replacement). Wall time is reported beside it.
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import time

from common import write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

CONFIGS = [("three_objects", "27"), ("three_objects", "75"), ("six_objects", "27"), ("six_objects", "75"),
           ("eight_objects", "27"), ("eight_objects", "75")]


def measure(scene: str, actions: str, overrides: dict, n: int, warmup: int) -> dict:
    import torch

    from intuphys_agent.core import Agent, AgentConfig, run_loop
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    torch.set_num_threads(1)
    cfg = AgentConfig.from_dict({"scene": scene, "action_set": actions, "seed": 0,
                                 "buffers.prediction_capacity": 200_000, **overrides})
    world = World(load_scene(scene), WorldConfig(mode=cfg.mode, max_force=cfg.max_force))
    agent = Agent(cfg, world.initial_position, world.radii, world.masses)
    marks = {}

    def cb(info):
        if agent.interactions in (warmup, n):
            marks[agent.interactions] = (time.process_time(), time.perf_counter())

    run_loop(world, agent, n, False, cb)
    world.close()
    (c0, w0), (c1, w1) = marks[warmup], marks[n]
    m = n - warmup
    return {"scene": scene, "actions": actions, "measured_interactions": m,
            "cpu_ms_per_interaction": 1e3 * (c1 - c0) / m,
            "wall_ms_per_interaction": 1e3 * (w1 - w0) / m, "coverage": agent.coverage.action_coverage(),
            "triples": agent.coverage.triple_fraction()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--interactions", type=int, default=600)
    ap.add_argument("--warmup", type=int, default=100)
    ap.add_argument("--json", type=pathlib.Path, default=ROOT / "docs" / "bench" / "paper_cost.json")
    args = ap.parse_args(argv)
    from intuphys_agent.reproduction.study import paper_overrides

    methods = {"paper_method": paper_overrides(), "agent": {}}
    rows = []
    for name, ov in methods.items():
        for scene, actions in CONFIGS:
            r = {"method": name, **measure(scene, actions, ov, args.interactions, args.warmup)}
            rows.append(r)
            print(f"{name:13s} {scene}/{actions}: {r['cpu_ms_per_interaction']:.2f} ms CPU, "
                  f"{r['wall_ms_per_interaction']:.2f} ms wall per interaction", flush=True)
    write_json(args.json, "bench_paper_cost", args, {"rows": rows, "overrides": methods})
    return 0


if __name__ == "__main__":
    sys.exit(main())
