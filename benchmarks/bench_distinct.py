#!/usr/bin/env python3
"""How different is the data that curiosity, random choices and the count sweep collect? (issue 10's
"curiosity's data beats random data" target.)

    . scripts/env.sh && python benchmarks/bench_distinct.py            # ~5 min here
    python benchmarks/bench_distinct.py --tiny --out /tmp/d.json       # seconds (tests; numbers meaningless)

In the stationary problem every interaction starts from the scene file's resting layout (the world
resets after each push), and pybullet is deterministic, so a transition is a function of the pushed
sphere and the action alone: the relation object picks whose loss counts, not what moves. On 3 objects
and 27 actions there are at most 3 x 27 = 81 distinct transitions, whoever chooses. This script runs
each exploration policy in the no-ROS loop (core.Agent + the pybullet World, as bench_transfer does)
and counts, in its prediction buffer at each budget: the distinct pushes (sphere, force), the distinct
transitions (the whole before and after state, to 1e-9), and how unevenly the pushes are repeated
(fewest and most copies of one push). If two policies hold the same distinct transitions, a predictor
fitted to convergence on either sees the same physics: only the weights of the copies differ.
A non-stationary row (9 xy actions) shows the other case: there every state is new.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]

FULL = {"selectors": ["agent", "random", "sweep"], "seeds": [0, 1, 2], "budgets": [100, 215, 500, 1000, 3000],
        "ns_budgets": [1000]}
TINY = {"selectors": ["agent", "random"], "seeds": [0], "budgets": [20, 40], "ns_budgets": [20]}


def distinct(buf, n: int) -> dict:
    """Counts over the first n stored transitions (oldest first)."""
    b = buf.get(np.arange(n))
    push = np.concatenate([b.focus[:, None].astype(np.float64), b.force], axis=1)  # [n, 4]
    keys, copies = np.unique(np.round(push, 6), axis=0, return_counts=True)
    whole = np.concatenate([a.reshape(n, -1) for a in (b.before_pos, b.before_vel, b.after_pos, b.after_vel)]
                           + [push], axis=1)  # [n, 12N + 4]
    states = np.unique(np.round(b.before_pos.reshape(n, -1), 9), axis=0)
    return {"interactions": n, "distinct_pushes": int(len(keys)),
            "distinct_transitions": int(len(np.unique(np.round(whole, 9), axis=0))),
            "distinct_start_states": int(len(states)), "fewest_copies": int(copies.min()),
            "most_copies": int(copies.max())}


def run(selector: str, seed: int, mode: str, actions: str, budgets: list[int]) -> dict:
    import torch

    from intuphys_agent.core import Agent, AgentConfig, run_loop
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    torch.set_num_threads(1)
    cfg = AgentConfig.from_dict({"scene": "three_objects", "action_set": actions, "seed": seed, "selector": selector,
                                 "mode": mode, "buffers.prediction_capacity": 200_000})
    world = World(load_scene("three_objects"), WorldConfig(mode=cfg.mode, max_force=cfg.max_force))
    agent = Agent(cfg, world.initial_position, world.radii, world.masses)
    rows = []
    t0 = time.perf_counter()

    def at_budget(info):
        if agent.interactions in budgets:
            rows.append(distinct(agent.prediction_buffer, agent.interactions))

    run_loop(world, agent, max(budgets), False, at_budget)
    world.close()
    return {"selector": selector, "seed": seed, "mode": mode, "actions": actions, "seconds": time.perf_counter() - t0,
            "rows": rows}


def main(argv=None) -> int:
    from intuphys_agent.evaluation.transfer import git_info
    from intuphys_agent.reproduction.provenance import machine

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true", help="the test setting (seconds)")
    ap.add_argument("--out", type=pathlib.Path, help="JSON artefact [docs/bench/distinct.json; --tiny: /tmp]")
    args = ap.parse_args(argv)
    prof = TINY if args.tiny else FULL
    out = args.out or (pathlib.Path("/tmp/bench_distinct_tiny.json") if args.tiny
                       else ROOT / "docs/bench/distinct.json")
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    runs = []
    for sel in prof["selectors"]:
        for seed in prof["seeds"]:
            runs.append(run(sel, seed, "stationary", "27", prof["budgets"]))
            print(f"stationary {sel} seed {seed}: " + "; ".join(
                f"{r['interactions']}: {r['distinct_transitions']} distinct ({r['fewest_copies']}..{r['most_copies']} "
                f"copies)" for r in runs[-1]["rows"]), flush=True)
    for sel in ("agent", "random"):
        runs.append(run(sel, prof["seeds"][0], "non_stationary", "9", prof["ns_budgets"]))
        r = runs[-1]["rows"][-1]
        print(f"non-stationary {sel} seed {prof['seeds'][0]}: {r['interactions']} interactions, "
              f"{r['distinct_start_states']} distinct start states, {r['distinct_transitions']} distinct", flush=True)
    result = {"command": " ".join(["benchmarks/bench_distinct.py", *(argv if argv is not None else sys.argv[1:])]),
              "started_utc": started, "machine": machine(), "git": git_info(), "profile": prof, "runs": runs,
              "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
