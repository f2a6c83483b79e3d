#!/usr/bin/env python3
"""The loss scale of the paper's method and the U it gives by issue 41's rule (docs/research/paper-method.md).

    nice -n 19 python benchmarks/bench_paper_u.py [--interactions 200] [--seeds 0-4]
        [--json docs/bench/paper_u_rule.json]

The paper sets U = infinity (Experiment Setup) and states R = phi(loss) / U in [0, 1] (Eq. normR). Any
U at or above the largest loss keeps R in [0, 1]; what bounds U from above is the arithmetic the DQN
trains in. The actor buffer stores R in float32 and the DQN's steps run with denormals flushed to zero
(core.seeding.denormals_flushed, the CPU's FTZ/DAZ), so a reward below FLT_MIN = 2^-126 is read as 0. The
rule: U is the largest value for which no run's rewards are all read as 0, i.e. the smallest over runs
of (the largest loss of the run) / FLT_MIN, rounded down to three significant digits.

The largest loss of a run comes at its start, from the untrained predictor (the losses fall as it
learns), and does not depend on U: the first choices are the untrained DQN's argmax. So each run here is
the paper preset with every reward exactly 0 (U = the largest float64: R rounds to 0 in float32) for
--interactions interactions, on every configuration and seed; the artefact keeps each run's largest and
smallest loss, the losses' quantiles, and U_rule.
"""
from __future__ import annotations

import argparse
import math
import pathlib
import sys

import numpy as np

from common import write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

CONFIGS = [("three_objects", "27"), ("three_objects", "75"), ("six_objects", "27"), ("six_objects", "75"),
           ("eight_objects", "27"), ("eight_objects", "75")]
FLT_MIN = float(np.finfo(np.float32).tiny)  # 2^-126, the smallest normal float32
U_INFINITY = float(np.finfo(np.float64).max)  # "U = infinity" in float64: every R is 0 in float32


def round_down(x: float, digits: int = 3) -> float:
    e = math.floor(math.log10(x)) - digits + 1
    return float(math.floor(x / 10 ** e) * 10 ** e)


def losses_of(scene: str, actions: str, seed: int, n: int) -> list[float]:
    import torch

    from intuphys_agent.core import Agent, AgentConfig, run_loop
    from intuphys_agent.reproduction.study import paper_overrides
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    torch.set_num_threads(1)
    cfg = AgentConfig.from_dict({**paper_overrides(), "scene": scene, "action_set": actions, "seed": seed,
                                 "motivator.upper_bound": "fixed", "motivator.fixed_value": U_INFINITY,
                                 "buffers.prediction_capacity": 200_000})
    world = World(load_scene(scene), WorldConfig(mode=cfg.mode, max_force=cfg.max_force))
    agent = Agent(cfg, world.initial_position, world.radii, world.masses)
    out, rewards = [], []

    def cb(info):
        out.append(float(info.loss))
        rewards.append(float(np.float32(info.reward)))

    run_loop(world, agent, n, False, cb)
    world.close()
    assert not any(rewards), "U = the largest float64 must give R = 0 in float32"
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--interactions", type=int, default=200)
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--json", type=pathlib.Path, default=ROOT / "docs" / "bench" / "paper_u_rule.json")
    args = ap.parse_args(argv)
    a, _, b = args.seeds.partition("-")
    seeds = list(range(int(a), int(b or a) + 1))
    runs = []
    for scene, actions in CONFIGS:
        for seed in seeds:
            ls = np.asarray(losses_of(scene, actions, seed, args.interactions))
            r = {"scene": scene, "actions": actions, "seed": seed, "max_loss": float(ls.max()),
                 "argmax": int(ls.argmax()) + 1, "min_loss": float(ls.min()), "first_loss": float(ls[0]),
                 "quantiles": {q: float(np.quantile(ls, float(q))) for q in ("0.1", "0.5", "0.9")},
                 "last_50_median": float(np.median(ls[-50:]))}
            runs.append(r)
            print(f"{scene}/{actions} seed {seed}: max loss {r['max_loss']:.4g} (interaction {r['argmax']}), "
                  f"median {r['quantiles']['0.5']:.4g}, min {r['min_loss']:.3g}", flush=True)
    lmax = min(r["max_loss"] for r in runs)
    u_rule = round_down(lmax / FLT_MIN)
    print(f"smallest largest loss over runs {lmax:.6g}; U_rule = {lmax:.6g} / 2^-126 = {lmax / FLT_MIN:.6g}, "
          f"rounded down: {u_rule:.3g}", flush=True)
    write_json(args.json, "bench_paper_u", args, {
        "rule": "U = (the smallest over runs of the run's largest loss) / FLT_MIN, FLT_MIN = 2^-126 (the float32 "
                "actor buffer, read with denormals flushed to zero), rounded down to three significant digits: "
                "the largest U for which no run's rewards are all read as 0",
        "flt_min": FLT_MIN, "smallest_max_loss": lmax, "u_rule_exact": lmax / FLT_MIN, "u_rule": u_rule,
        "runs": runs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
