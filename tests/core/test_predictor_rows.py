"""The predictor's distinct-row computation is exact: same loss and gradient as row by row."""
import numpy as np
import pytest
import torch

from intuphys_agent.core.config import PredictorConfig
from intuphys_agent.core.features import Featurizer
from intuphys_agent.core.predictor import Predictor, as_batch, unique_rows


@pytest.mark.parametrize("seed", [0, 1])
def test_unique_rows_is_numpy_unique(seed):
    rng = np.random.default_rng(seed)
    key = np.concatenate([rng.integers(0, 2, (300, 3)), rng.choice([-400.0, 0.0, 0.5, 400.0], (300, 3))], 1)
    rows, inverse = unique_rows(key)
    ref_rows, ref_inverse = np.unique(key, axis=0, return_inverse=True)
    assert np.array_equal(rows, ref_rows) and np.array_equal(inverse, ref_inverse.ravel())
    assert np.array_equal(rows[inverse], key)


def batch_with_duplicates(n=4, b=64, seed=0, pushers=None):
    rng = np.random.default_rng(seed)
    init = np.stack([np.arange(n) * 0.2, np.zeros(n), np.full(n, 0.05)], 1)
    pos = np.repeat(init[None], b, 0)
    vel = np.zeros_like(pos)
    focus = rng.integers(0, pushers or n, b)  # pushers: only the first objects are pushed
    relation = (focus + rng.integers(1, n, b)) % n
    force = 400.0 * rng.choice([-1.0, 0.0, 1.0], (b, 3))[:, :] * np.array([1, 1, 0])
    force[: b // 2] = force[b // 2:]  # many exact duplicates, as in the stationary problem
    focus[: b // 2] = focus[b // 2:]
    relation[: b // 2] = relation[b // 2:]  # the relation object is never the pushed one
    after = pos + rng.normal(0, 0.01, pos.shape)
    after_v = rng.normal(0, 0.5, pos.shape)
    return init, as_batch(pos, vel, after, after_v, focus, relation, force)


@pytest.mark.parametrize("n, pushers, path", [(4, None, "forward_objects"), (6, 2, "forward_one_push")])
@pytest.mark.parametrize("every_object", [False, True])
@pytest.mark.parametrize("contact", ["none", "sweep"])
def test_distinct_rows_give_the_same_loss_and_gradient_as_one_sample_at_a_time(contact, every_object, n, pushers,
                                                                                path, monkeypatch):
    """The batch (one state, its rows deduplicated; with 6 objects and many relation rows per push, the
    per-state table of forward_one_push) against each sample alone (two or N rows, too few for the table:
    every relation decoded by forward_objects), for the paper's two objects and for every object."""
    torch.manual_seed(0)
    init, batch = batch_with_duplicates(n, 64 if pushers is None else 256, pushers=pushers)
    fz = Featurizer(init, np.full(n, 0.05), np.ones(n))
    pred = Predictor(fz, PredictorConfig(hidden=16, relation_dim=8, contact=contact))
    paths = []
    for name in ("forward_one_push", "forward_objects"):
        method = getattr(pred.net, name)
        monkeypatch.setattr(pred.net, name, lambda *a, _m=method, _n=name, **k: paths.append(_n) or _m(*a, **k))
    ep, ev = pred._errors(batch, every_object=every_object)
    assert paths == [path]
    (ep + ev).sum().backward()
    grads = [p.grad.clone() for p in pred.net.parameters()]
    pred.net.zero_grad()
    total = 0.0
    for k in range(len(batch.focus)):
        one = type(batch)(*[None if a is None else a[k:k + 1] for a in batch])
        e1, v1 = pred._errors(one, every_object=every_object)
        (e1 + v1).sum().backward()
        total += float((e1 + v1).sum().detach())
    assert set(paths[1:]) == {"forward_objects"}
    assert float((ep + ev).sum().detach()) == pytest.approx(total, rel=1e-5)
    for g, p in zip(grads, pred.net.parameters()):
        assert torch.allclose(g, p.grad, rtol=1e-4, atol=1e-6)



@pytest.mark.slow
def test_bench_one_push_tiny_times_both_paths_and_reports_the_default_choice(tmp_path):
    import json

    from rosutil import run_script

    out = tmp_path / "one_push.json"
    run_script("benchmarks/bench_one_push.py", "--tiny", "--json", out)
    r = json.loads(out.read_text())
    assert r["benchmark"] == "bench_one_push" and r["setting"] == "tiny" and len(r["rows"]) == 4
    for row in r["rows"]:
        assert all(len(v) == 2 and min(v) > 0 for v in row["ms"].values())
        assert row["default_takes"] == ("one push" if row["relation_share"] <= r["one_push_at"] else "every relation")
    takes = {(row["objects"], row["train_objects"]): row["default_takes"] for row in r["rows"]}
    assert takes[(3, "focus_relation")] == takes[(3, "all")] == "every relation" and takes[(6, "all")] == "one push"
