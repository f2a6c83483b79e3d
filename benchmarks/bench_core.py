#!/usr/bin/env python3
"""Time the learning core's steps against a naive baseline, in one run.

One predictor training step and one DQN training step at batch 1024, and one greedy
selection (batch 1), for N = 3, 6, 8 objects and |A| = 27, 75, on 1 and 2 torch threads.

  fast/stationary  the core as the stationary problem uses it: every sample shares one
                   state, so each encoder runs once per batch, and the loss touches only
                   the rows of the focus and relation objects (predictor) or the sampled
                   (i, r, a) entries (DQN).
  fast/distinct    the core on a batch of distinct states (the non-stationary problem):
                   no sharing, but still only the rows the loss needs.
  naive            the same networks and weights, every sample encoded on its own and all
                   N (N-1) pairs decoded (GraphPhysicsNetwork.forward_dense; the DQN's
                   forward on every sample's state).

Prints median and spread (min-max) over repeats, and naive / fast as a measured ratio.
    . scripts/env.sh && python benchmarks/bench_core.py [--quick]
"""
from __future__ import annotations

import argparse
import pathlib
import statistics
import time

import numpy as np
import torch

from intuphys_agent.core import (
    ActorBatch,
    DQNConfig,
    DQNLearner,
    Featurizer,
    PredictionBatch,
    Predictor,
    PredictorConfig,
    action_set,
    normalize_q,
)

from common import machine, write_json

ROOT = pathlib.Path(__file__).resolve().parent.parent


def scene(n, rng):
    xy = np.stack(np.meshgrid(np.arange(3), np.arange(3)), -1).reshape(-1, 2)[:n] * 0.2
    radii = rng.choice([0.05, 0.075], n)
    return np.c_[xy, radii], radii, rng.choice([0.25, 0.5, 0.75, 1.0], n)


def batches(n, actions, b, rng, shared: bool):
    init, radii, masses = scene(n, rng)
    before = np.repeat(init[None], b, 0)
    if not shared:
        before = before + rng.normal(0, 0.02, before.shape)
    vel = np.zeros_like(before) if shared else rng.normal(0, 1, before.shape)
    focus = rng.integers(0, n, b)
    relation = (focus + rng.integers(1, n, b)) % n
    a = rng.integers(0, len(actions), b)
    after = before + rng.normal(0, 0.01, before.shape)
    pb = PredictionBatch(before, vel, after, vel + rng.normal(0, 0.1, vel.shape), focus, relation, actions[a])
    ab = ActorBatch(before, vel, focus, relation, a, rng.random(b), after, vel, np.ones(b, bool))
    return (init, radii, masses), pb, ab


def naive_predictor_step(pred: Predictor, batch: PredictionBatch):
    fz = pred.featurizer
    d, p = fz(batch.before_pos, batch.before_vel)  # every sample encoded on its own
    b = len(batch.focus)
    forces = torch.zeros(b, pred.num_objects, 3)
    forces[torch.arange(b), torch.as_tensor(batch.focus)] = fz.scale_force(batch.force)
    dpos, dvel = pred.net.forward_dense(d, p, forces)  # all N (N-1) pairs: [B, N, 3]
    k = np.stack([batch.focus, batch.relation], 1)
    idx = np.arange(b)[:, None]
    tp, tv = fz.scale_delta(batch.after_pos - batch.before_pos, batch.after_vel - batch.before_vel)
    kt = torch.as_tensor(k)
    it = torch.as_tensor(idx)
    loss = (torch.linalg.norm(dpos[it, kt] - tp[it, kt], dim=-1)
            + torch.linalg.norm(dvel[it, kt] - tv[it, kt], dim=-1)).sum(1).mean()
    pred.optimizer.zero_grad()
    loss.backward()
    pred.optimizer.step()


def naive_dqn_step(learner: DQNLearner, batch: ActorBatch):
    d, p = learner.featurizer(batch.pos, batch.vel)  # every sample encoded on its own
    nq = normalize_q(learner.net(d, p), learner.config.normalize, learner.config.scale_by_count)
    slot = learner.pairs.slot(batch.focus, batch.relation)
    pred = nq[torch.arange(len(slot)), torch.as_tensor(batch.focus), torch.as_tensor(slot),
              torch.as_tensor(batch.action)]
    loss = torch.mean((pred - torch.as_tensor(batch.reward, dtype=torch.float32)) ** 2)
    learner.optimizer.zero_grad()
    loss.backward()
    learner.optimizer.step()


def timeit(fn, repeats):
    fn()  # warm-up
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t) * 1e3)
    return out


def fmt(ms):
    return f"{statistics.median(ms):8.2f} [{min(ms):.2f}-{max(ms):.2f}]"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repeats, N = 3 and 8, |A| = 27 only, 1 thread")
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--hidden", type=int, default=128)
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--json", default=str(pathlib.Path(__file__).resolve().parents[1] / "docs" / "bench" / "core.json"),
                    help="raw measurements to this file [docs/bench/core.json]; '' for none")
    args = ap.parse_args(argv)
    measured = []
    reps = args.repeats or (3 if args.quick else 7)
    naive_reps = max(2, reps // 2)
    ns, acts, threads = ((3, 8), ("27",), (1,)) if args.quick else ((3, 6, 8), ("27", "75"), (1, 2))
    print(f"machine: {machine()}")
    print(f"batch {args.batch}, hidden {args.hidden}; times in ms, median [min-max] over {reps} repeats "
          f"({naive_reps} for naive); ratio = naive / fast-stationary")
    head = (f"{'thr':>3} {'N':>2} {'|A|':>3} | {'what':<10} | {'fast/stationary':>24} | {'fast/distinct':>24} | "
            f"{'naive':>24} | ratio")
    print(head)
    print("-" * len(head))
    rng = np.random.default_rng(0)
    for th in threads:
        torch.set_num_threads(th)
        for n in ns:
            for a_name in acts:
                actions = action_set(a_name)
                torch.manual_seed(0)
                (init, radii, masses), pb_s, ab_s = batches(n, actions, args.batch, rng, True)
                _, pb_d, ab_d = batches(n, actions, args.batch, rng, False)
                fz = Featurizer(init, radii, masses)
                pred = Predictor(fz, PredictorConfig(hidden=args.hidden))
                learner = DQNLearner(fz, len(actions), DQNConfig(hidden=args.hidden))
                rows = []
                if a_name == acts[0]:  # the predictor does not depend on |A|
                    rows.append(("predictor", timeit(lambda: pred.train_step(pb_s), reps),
                                 timeit(lambda: pred.train_step(pb_d), reps),
                                 timeit(lambda: naive_predictor_step(pred, pb_s), naive_reps)))
                rows.append(("dqn", timeit(lambda: learner.train_step(ab_s), reps),
                             timeit(lambda: learner.train_step(ab_d), reps),
                             timeit(lambda: naive_dqn_step(learner, ab_s), naive_reps)))
                p0, v0 = init, np.zeros_like(init)
                sel = timeit(lambda: learner.select(p0, v0), reps * 20)
                rows.append(("select", sel, sel, sel))
                for what, fs, fd, nv in rows:
                    measured.append({"threads": th, "N": n, "A": len(actions), "what": what, "stationary_ms": fs,
                                     "distinct_ms": fd, "naive_ms": nv})
                    ratio = statistics.median(nv) / statistics.median(fs)
                    cols = (fmt(fs), fmt(fd), fmt(nv)) if what != "select" else (fmt(fs), "", "")
                    print(f"{th:>3} {n:>2} {len(actions):>3} | {what:<10} | {cols[0]:>24} | {cols[1]:>24} | "
                          f"{cols[2]:>24} | {'' if what == 'select' else f'{ratio:5.1f}x'}", flush=True)
    if args.json:
        write_json(args.json, "bench_core", args, {"batch": args.batch, "hidden": args.hidden, "rows": measured})


if __name__ == "__main__":
    main()
