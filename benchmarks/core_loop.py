#!/usr/bin/env python3
"""Stationary run of the learning core with the pybullet World in the loop, no ROS.

Runs until full action coverage (or --cap interactions) and prints the interactions
to full coverage, K = N (N-1) |A|, their ratio, interactions/s, and the 1-frame
position and velocity errors on a held-out set of random pushes made by a second
World (continuous random forces, not the training transitions).

    . scripts/env.sh && python benchmarks/core_loop.py --scene three_objects --actions 27 --seed 0
    python benchmarks/core_loop.py --selector random      # a baseline
    python benchmarks/core_loop.py --set dqn.updates_per_step=3 --set predictor.hidden=64
    python benchmarks/core_loop.py --tensorboard runs/core_loop   # then tensorboard --logdir runs
"""
from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np
import yaml

from intuphys_agent.core import Agent, AgentConfig, as_batch, run_loop
from intuphys_agent.core.config import parse_overrides
from intuphys_agent.core.tensorboard_log import RunLoopScalars
from intuphys_sim.scenes import load_scene
from intuphys_sim.world import World, WorldConfig

ROOT = pathlib.Path(__file__).resolve().parent.parent


def held_out(scene_name: str, count: int, seed: int, max_force: float, actions=None):
    """Random pushes from the initial state, simulated by a fresh World: (batch, relation = most-moved other)."""
    rng = np.random.default_rng(10_000 + seed)
    with World(load_scene(scene_name), WorldConfig(mode="stationary")) as w:
        rows = []
        for _ in range(count):
            focus = int(rng.integers(w.num_objects))
            if actions is None:
                force = np.r_[rng.uniform(-1, 1, 2), rng.uniform(0, 1)] * max_force
            else:
                force = actions[rng.integers(len(actions))]
            r = w.push(focus, force)
            moved = np.linalg.norm(r.after_position - r.before_position, axis=1)
            moved[focus] = -1.0
            rows.append((r.before_position, r.before_velocity, r.after_position, r.after_velocity, focus,
                         int(np.argmax(moved)), force))
    return as_batch(*(np.stack(c) for c in zip(*rows)))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="three_objects")
    ap.add_argument("--actions", default="27", choices=["27", "75", "9"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cap", type=float, default=10.0, help="stop after this many K interactions (default 10 K)")
    ap.add_argument("--selector", default="agent", choices=["agent", "random", "epsilon_greedy", "ucb1", "sweep"])
    ap.add_argument("--config", type=pathlib.Path, help="YAML AgentConfig (nested or dotted keys)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config field")
    ap.add_argument("--eval", type=int, default=300, help="held-out pushes for the 1-frame errors")
    ap.add_argument("--extra", type=int, default=0, help="keep training this many interactions after full coverage")
    ap.add_argument("--json", type=pathlib.Path, help="also write the result here")
    ap.add_argument("--tensorboard", type=pathlib.Path, metavar="DIR",
                    help="TensorBoard scalars of every interaction into DIR (core/tensorboard_log.py)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)

    data = yaml.safe_load(args.config.read_text()) if args.config else {}
    try:
        data.update(parse_overrides(args.set))
    except ValueError as err:
        ap.error(str(err))
    data.update(scene=args.scene, action_set=args.actions, seed=args.seed, selector=args.selector)
    data.setdefault("buffers.prediction_capacity", 200_000)  # lazily mapped anyway; keeps the run small
    cfg = AgentConfig.from_dict(data)
    world = World(load_scene(args.scene), WorldConfig(mode="stationary", max_force=cfg.max_force))
    agent = Agent(cfg, world.initial_position, world.radii, world.masses)
    k = agent.coverage.K
    cap = int(args.cap * k)
    t0 = time.perf_counter()
    last = [t0]

    def progress(info):
        if not args.quiet and time.perf_counter() - last[0] > 10:
            last[0] = time.perf_counter()
            c = agent.coverage
            print(f"  {c.interactions:6d} interactions ({c.interactions / k:.2f} K): triples tried "
                  f"{c.triple_fraction():.3f}, coverage {c.action_coverage():.3f}, R {info.reward:.3f}", flush=True)

    scalars = RunLoopScalars(args.tensorboard, agent) if args.tensorboard else None

    def step(info):
        progress(info)
        if scalars:
            scalars(info)

    res = run_loop(world, agent, cap, True, step)
    if args.extra:
        run_loop(world, agent, agent.interactions + args.extra, False, scalars)
    if scalars:
        scalars.close()
    seconds = time.perf_counter() - t0
    test = agent.predictor.loss(held_out(args.scene, args.eval, args.seed, cfg.max_force))
    test_set = agent.predictor.loss(held_out(args.scene, args.eval, args.seed, cfg.max_force, agent.actions))
    out = {
        "scene": args.scene, "actions": agent.num_actions, "selector": args.selector, "seed": args.seed,
        "K": k, "full_coverage_at": res.full_at, "ratio_to_K": None if res.full_at is None else res.full_at / k,
        "interactions": agent.interactions, "coverage": res.coverage, "triples_tried": res.triple_fraction,
        "seconds": seconds, "interactions_per_s": agent.interactions / seconds,
        "pos_err_m": float(test.pos_err.mean()), "vel_err_ms": float(test.vel_err.mean()),
        "pos_err_action_set_m": float(test_set.pos_err.mean()), "vel_err_action_set_ms": float(test_set.vel_err.mean()),
        "overrides": {kk: v for kk, v in data.items() if "." in kk},
    }
    full = "not reached" if res.full_at is None else f"{res.full_at} ({res.full_at / k:.2f} K)"
    print(f"{args.scene} |A|={agent.num_actions} selector={args.selector} seed={args.seed}: full coverage at {full}; "
          f"K={k}; coverage {res.coverage:.3f}; {out['interactions_per_s']:.1f} interactions/s; "
          f"1-frame error (held-out random pushes) {out['pos_err_m']:.5f} m, {out['vel_err_ms']:.4f} m/s "
          f"(on action-set pushes {out['pos_err_action_set_m']:.5f} m, {out['vel_err_action_set_ms']:.4f} m/s)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    world.close()
    return out


if __name__ == "__main__":
    main()
