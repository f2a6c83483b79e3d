#!/usr/bin/env python3
"""One DQN training step (DQNLearner.train_step) with the written-out gradient (core/qgrad.py) and with
autograd, interleaved step by step on the same batches, from the state of a short default run.

    python benchmarks/bench_dqn_step.py                      # 3 and 8 objects, 27 and 75 actions
    python benchmarks/bench_dqn_step.py --tiny --json ''     # seconds: the script runs

Both learners start from the same weights and see the same batches, so their losses must agree to the
bit (the script checks it): only the time differs. Medians in ms, one torch thread.
"""
from __future__ import annotations

import argparse
import copy
import pathlib
import sys
import time

import numpy as np

import bench_envs
from common import machine, write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

CASES = [("three_objects", "27"), ("three_objects", "75"), ("eight_objects", "27"), ("eight_objects", "75")]


def one(scene: str, actions: str, warm: int, batches: int, reps: int, overrides: dict) -> dict:
    import torch

    from intuphys_agent.core import Agent, AgentConfig, run_loop_many
    from intuphys_agent.core.dqn import DQNLearner
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    torch.set_num_threads(1)
    cfg = AgentConfig.from_dict({"scene": scene, "action_set": actions, "seed": 0, **overrides})
    world = World(load_scene(scene), WorldConfig(mode="stationary", max_force=cfg.max_force))
    agent = Agent(cfg, world.initial_position, world.radii, world.masses)
    run_loop_many([world], agent, warm, False, None)  # a buffer and weights from a real run
    world.close()
    role = agent.actor_role
    written = role.learner
    auto = DQNLearner(written.featurizer, written.num_actions, written.config, stationary=written.stationary,
                      gradient="autograd")
    auto.net.load_state_dict(written.net.state_dict())
    # a copy: Optimizer.load_state_dict keeps the very tensors it is given, so both would step one state
    auto.optimizer.load_state_dict(copy.deepcopy(written.optimizer.state_dict()))
    assert written._written and not auto._written
    rng = np.random.default_rng(1)
    dc = written.config
    bs = [role.buffer.get(*role.buffer.sample_slots(dc.batch_size, rng, dc.include_latest, 1), next_state=False)
          for _ in range(batches)]
    tw, ta, same = [], [], True
    for _ in range(reps):
        for b in bs:
            t0 = time.perf_counter()
            lw = written.train_step(b)
            t1 = time.perf_counter()
            la = auto.train_step(b)
            t2 = time.perf_counter()
            tw.append(t1 - t0)
            ta.append(t2 - t1)
            same &= lw == la
    tw, ta = np.array(tw) * 1e3, np.array(ta) * 1e3
    ratio = ta / tw
    out = {"scene": scene, "actions": actions, "steps": len(tw), "same_losses": bool(same),
           "written_ms": float(np.median(tw)), "autograd_ms": float(np.median(ta)),
           "autograd_over_written": float(np.median(ratio)),
           "ratio_iqr": [float(np.percentile(ratio, 25)), float(np.percentile(ratio, 75))]}
    print(f"  {scene} |A|={actions}: written {out['written_ms']:.3f} ms, autograd {out['autograd_ms']:.3f} ms, "
          f"autograd / written {out['autograd_over_written']:.2f} (IQR {out['ratio_iqr'][0]:.2f}.."
          f"{out['ratio_iqr'][1]:.2f}), {len(tw)} steps, losses the same: {same}", flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true", help="seconds: tiny networks, 3 objects, 9 actions")
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "dqn_step.json"), help="'' for none")
    args = ap.parse_args(argv)
    if args.tiny:
        cases, warm, batches, reps, overrides = [("three_objects", "9")], 30, 10, 2, dict(bench_envs.TINY)
    else:
        cases, warm, batches, reps, overrides = CASES, 200, 100, 5, {}
    print(f"machine: {machine()}", flush=True)
    rows = [one(scene, actions, warm, batches, reps, overrides) for scene, actions in cases]
    if not all(r["same_losses"] for r in rows):
        print("the two gradients gave different losses", file=sys.stderr)
        return 1
    if args.json:
        write_json(args.json, "bench_dqn_step", args, {"rows": rows, "setting": "tiny" if args.tiny else "full"})
    return 0


if __name__ == "__main__":
    sys.exit(main())
