#!/usr/bin/env python3
"""One predictor training step with every relation decoded (forward_objects) against the per-state table
of relations without the pushed sphere (forward_one_push), in one run, on the scenes' own spheres.

A stationary batch of 1024 (one state, random focus, relation and action, as the replay buffer of the
stationary problem holds them), the default predictor, one torch thread; both paths on the same batch and
weights, alternated within each repeat so load drifts hit both. For each scene x action set x
predictor.train_objects: the median and spread of each path, their ratio, and the share of relations the
table leaves, which is what predictor.ONE_PUSH_AT compares (at 0.5 or less the predictor takes the table).

    python benchmarks/bench_one_push.py            # about 4 min
    python benchmarks/bench_one_push.py --tiny --json /tmp/one_push.json
"""
from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import time

import numpy as np
import torch

from intuphys_agent.core import AgentConfig, Featurizer, Predictor
from intuphys_agent.core import predictor as predictor_module
from intuphys_agent.core.actions import action_set
from intuphys_agent.core.predictor import as_batch

from common import machine, write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

PATHS = {"every relation": 0.0, "one push": float("inf")}  # ONE_PUSH_AT: never, always


def stationary_batch(init, actions, b, rng):
    n = len(init)
    pos = np.repeat(init[None], b, 0)
    focus = rng.integers(0, n, b)
    relation = (focus + rng.integers(1, n, b)) % n
    force = actions[rng.integers(0, len(actions), b)]
    return as_batch(pos, np.zeros_like(pos), pos + rng.normal(0, 0.01, pos.shape), rng.normal(0, 0.3, pos.shape),
                    focus, relation, force)


def default_choice(pred, batch, every_object: bool) -> tuple[float, str]:
    """The share of relations _errors computes for this batch (predictor.one_push_share) and the path it
    takes at the default ONE_PUSH_AT."""
    seen, real = [], predictor_module.one_push_share
    predictor_module.one_push_share = lambda *a: seen.append(real(*a)) or seen[-1]
    try:
        with torch.no_grad():
            pred._errors(batch, every_object=every_object)
    finally:
        predictor_module.one_push_share = real
    (share,) = seen
    return share, "one push" if share <= predictor_module.ONE_PUSH_AT else "every relation"


def measure(scene: str, actions: str, train_objects: str, repeats: int, batch_size: int, tiny: bool) -> dict:
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    w = World(load_scene(scene), WorldConfig(mode="stationary"))
    init, radii, masses = w.initial_position, w.radii, w.masses
    w.close()
    over = {"predictor.train_objects": train_objects, **({"predictor.hidden": 16, "predictor.relation_dim": 8}
                                                          if tiny else {})}
    cfg = AgentConfig.from_dict({"action_set": actions, **over})
    batch = stationary_batch(init, action_set(cfg.action_set, cfg.max_force), batch_size, np.random.default_rng(0))
    torch.manual_seed(0)
    pred = Predictor(Featurizer(init, radii, masses), cfg.predictor)
    times = {name: [] for name in PATHS}
    saved = predictor_module.ONE_PUSH_AT
    try:
        for rep in range(repeats + 1):  # the first round warms both paths up
            for name in (PATHS if rep % 2 == 0 else reversed(list(PATHS))):
                predictor_module.ONE_PUSH_AT = PATHS[name]
                t = time.perf_counter()
                pred.train_step(batch)
                if rep:
                    times[name].append((time.perf_counter() - t) * 1e3)
    finally:
        predictor_module.ONE_PUSH_AT = saved
    med = {name: statistics.median(v) for name, v in times.items()}
    share, takes = default_choice(pred, batch, train_objects == "all")
    return {"scene": scene, "objects": len(radii), "actions": actions, "train_objects": train_objects,
            "ms": times, "median_ms": med, "ratio": med["every relation"] / med["one push"],
            "relation_share": share, "default_takes": takes}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true",
                    help="seconds: tiny networks, 3 and 6 objects, 27 actions, 2 repeats")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "one_push.json"), help="'' for none")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    configs = ([(s, a) for s in ("three_objects", "six_objects", "eight_objects") for a in ("27", "75")]
               if not args.tiny else [("three_objects", "27"), ("six_objects", "27")])
    repeats, batch = (2, 256) if args.tiny else (args.repeats, 1024)
    print(f"machine: {machine()}; batch {batch}, one torch thread, {repeats} repeats per path", flush=True)
    print(f"{'objects':>7s} {'|A|':>4s} {'train_objects':>15s} {'every relation [ms]':>24s} {'one push [ms]':>22s} "
          f"{'ratio':>6s} {'share':>6s}  default")
    rows = []
    for scene, actions in configs:
        for objs in ("focus_relation", "all"):
            r = measure(scene, actions, objs, repeats, batch, args.tiny)
            rows.append(r)
            cell = {k: f"{r['median_ms'][k]:7.1f} ({min(v):.1f}..{max(v):.1f})" for k, v in r["ms"].items()}
            print(f"{r['objects']:7d} {actions:>4s} {objs:>15s} {cell['every relation']:>24s} {cell['one push']:>22s} "
                  f"{r['ratio']:6.2f} {r['relation_share']:6.2f}  {r['default_takes']}", flush=True)
    if args.json:
        write_json(args.json, "bench_one_push", args, {"setting": "tiny" if args.tiny else "full", "batch": batch,
                                                       "one_push_at": predictor_module.ONE_PUSH_AT, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
