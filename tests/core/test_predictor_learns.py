"""The predictor learns a synthetic, known dynamics: free flight after an impulse, gravity, floor."""
import time

import numpy as np
import torch

from intuphys_agent.core import Featurizer, PredictionBatch, Predictor, PredictorConfig, seed_everything

T = 1.0 / 30.0  # one frame
DT = 1.0 / 240.0  # the push lasts one physics step
G = 9.81


def free_flight(init, masses, focus, force):
    """Objects far apart at rest on a frictionless floor; the focus gets impulse force * DT.
    Horizontal motion is uniform; an upward push starts a ballistic arc (the floor stops downward)."""
    b = len(focus)
    before = np.repeat(init[None], b, 0)
    after_p = before.copy()
    after_v = np.zeros_like(before)
    v0 = force * DT / masses[focus][:, None]  # [B, 3]
    up = v0[:, 2] > 0
    dz = np.where(up, v0[:, 2] * T - 0.5 * G * T * T, 0.0)
    vz = np.where(up, v0[:, 2] - G * T, 0.0)
    idx = np.arange(b)
    after_p[idx, focus, :2] += v0[:, :2] * T
    after_p[idx, focus, 2] += dz
    after_v[idx, focus, :2] = v0[:, :2]
    after_v[idx, focus, 2] = vz
    return before, np.zeros_like(before), after_p, after_v


def make(rng, init, masses, b):
    n = len(masses)
    focus = rng.integers(0, n, b)
    relation = (focus + rng.integers(1, n, b)) % n
    force = np.c_[rng.uniform(-400, 400, (b, 2)), np.where(rng.random(b) < 0.5, 0.0, rng.uniform(300, 400, b))]
    bp, bv, ap, av = free_flight(init, masses, focus, force)
    return PredictionBatch(bp, bv, ap, av, focus, relation, force)


def test_predictor_learns_free_flight_in_seconds():
    rng = seed_everything(0)
    torch.set_num_threads(1)
    init = np.array([[0.0, 0.0, 0.075], [1.0, 0.0, 0.05], [0.0, 1.0, 0.075]])
    masses = np.array([1.0, 0.5, 0.25])
    pred = Predictor(Featurizer(init, init[:, 2], masses), PredictorConfig(relation_dim=16, hidden=32, lr=3e-3))
    test = make(np.random.default_rng(99), init, masses, 500)
    before = pred.loss(test)
    t0 = time.perf_counter()
    for step in range(800):  # a fixed budget (about 2 s here), so the outcome does not depend on the machine
        pred.train_step(make(rng, init, masses, 128))
        if step == 560:
            for group in pred.optimizer.param_groups:
                group["lr"] = 6e-4
    assert time.perf_counter() - t0 < 30.0
    after = pred.loss(test)
    # 0.22 m and 6.7 m/s are the largest changes; ask for ~1-2 % of that on held-out pushes.
    assert after.pos_err.mean() < 0.002, after.pos_err.mean()
    assert after.vel_err.mean() < 0.06, after.vel_err.mean()
    assert after.loss.mean() < 0.1 * before.loss.mean()
    # the rollout of a held-out push agrees with the known dynamics too
    forces = np.zeros((3, 3))
    forces[2] = [200.0, -100.0, 0.0]
    p1, v1 = pred.predict(init, np.zeros((3, 3)), forces)
    _, _, ap, av = free_flight(init, masses, np.array([2]), forces[2][None])
    assert np.abs(p1 - ap[0]).max() < 0.01 and np.abs(v1 - av[0]).max() < 0.3
