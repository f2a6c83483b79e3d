"""core/adam.py: Adam stepped by its fused kernel is optimizer.step() to the bit, from the first
step on, and a learner process never imports torch._dynamo (2.4 s of CPU per process here)."""
import subprocess
import sys

import numpy as np
import pytest
import torch

from intuphys_agent.core import AgentConfig
from intuphys_agent.core.adam import DIRECT, FusedAdam, clip_grad_norm, zero_grad
from intuphys_agent.core.roles import PredictorRole

from rosutil import source_env


def net(seed):
    torch.manual_seed(seed)
    return torch.nn.Sequential(torch.nn.Linear(5, 7), torch.nn.Tanh(), torch.nn.Linear(7, 3))


def steps(model, opt, step, n, frozen=()):
    gen = torch.Generator().manual_seed(1)
    losses = []
    for k in range(n):
        x = torch.randn(11, 5, generator=gen)
        zero_grad(model.parameters())
        loss = (model(x) ** 2).mean()
        loss.backward()
        for p in frozen if k < 2 else ():  # no gradient for a while: Adam skips the parameter
            p.grad = None
        step(opt)
        losses.append(float(loss.detach()))
    return losses


@pytest.mark.parametrize("max_norm", [1e-3, 0.5, 1e6])  # clipped hard, clipped, not clipped (coefficient 1)
@pytest.mark.parametrize("missing", [False, True])
def test_clip_grad_norm_is_torchs_to_the_bit(max_norm, missing):
    a, b, raw = net(0), net(0), net(0)
    for model in (a, b, raw):
        loss = (model(torch.randn(11, 5, generator=torch.Generator().manual_seed(2))) ** 3).sum()
        loss.backward()
        if missing:
            list(model.parameters())[1].grad = None  # a parameter without a gradient is left out
    want = torch.nn.utils.clip_grad_norm_(a.parameters(), max_norm)
    got = clip_grad_norm(list(b.parameters()), max_norm)
    assert torch.equal(got, want)
    for p, q, r in zip(a.parameters(), b.parameters(), raw.parameters()):
        assert (p.grad is None and q.grad is None) or torch.equal(p.grad, q.grad)
        if q.grad is not None:  # clipped below the norm, untouched above it
            assert torch.equal(q.grad, r.grad) == (max_norm > float(want))


@pytest.mark.parametrize("case", ["plain", "a parameter without a gradient first", "lr changed midway"])
def test_fused_adam_is_torchs_step_to_the_bit_from_the_first_step(case):
    a, b = net(0), net(0)
    oa = torch.optim.Adam(a.parameters(), lr=3e-3, fused=True)
    ob = torch.optim.Adam(b.parameters(), lr=3e-3, fused=True)
    fast = FusedAdam()
    frozen = ([list(a.parameters())[0]], [list(b.parameters())[0]]) if "without" in case else ((), ())
    la = steps(a, oa, fast.step, 4, frozen[0])
    lb = steps(b, ob, lambda o: o.step(), 4, frozen[1])
    if "lr" in case:
        oa.param_groups[0]["lr"] = ob.param_groups[0]["lr"] = 1e-4  # what train_offline's plateau does
    la += steps(a, oa, fast.step, 5, frozen[0])
    lb += steps(b, ob, lambda o: o.step(), 5, frozen[1])
    assert la == lb
    assert fast._lists is not None, "the kernel path was taken"
    for p, q in zip(a.parameters(), b.parameters()):
        assert torch.equal(p, q)
        sa, sb = oa.state[p], ob.state[q]
        assert list(sa) == list(sb) == ["step", "exp_avg", "exp_avg_sq"]
        assert all(torch.equal(sa[k], sb[k]) and sa[k].dtype == sb[k].dtype for k in sa)
    sd_a, sd_b = oa.state_dict(), ob.state_dict()
    assert sd_a["param_groups"] == sd_b["param_groups"] and sd_a["state"].keys() == sd_b["state"].keys()


def test_another_optimizer_is_stepped_by_its_own_step():
    a, b = net(0), net(0)
    oa, ob = torch.optim.SGD(a.parameters(), lr=0.1), torch.optim.SGD(b.parameters(), lr=0.1)
    fast = FusedAdam()
    assert steps(a, oa, fast.step, 3) == steps(b, ob, lambda o: o.step(), 3)
    assert fast._lists is None
    assert all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters()))


def test_the_predictor_step_is_torchs_adam_step_across_a_checkpoint(tmp_path):
    torch.set_num_threads(1)  # bit-exact comparisons (two threads may sum in another order)
    rng = np.random.default_rng(0)
    pos = np.c_[np.eye(3)[:, :2] * 0.3, np.full(3, 0.075)]
    cfg = AgentConfig.from_dict({"predictor.hidden": 16, "predictor.relation_dim": 8, "predictor.batch_size": 8})

    def role():
        torch.manual_seed(0)
        return PredictorRole(cfg, pos, np.full(3, 0.075), np.ones(3))

    fast, ref = role(), role()
    ref.predictor._adam.step = lambda opt: opt.step()  # torch's own step
    for k in range(12):
        after = pos + rng.normal(0, 0.01, (3, 3))
        tr = (pos, np.zeros((3, 3)), after, np.zeros((3, 3)), k % 3, (k + 1) % 3, rng.normal(0, 100, 3))
        assert np.array_equal(fast.observe(*tr).loss, ref.observe(*tr).loss)
        if k == 5:
            fast.save(tmp_path / "p.pt")
            fast = PredictorRole.load(tmp_path / "p.pt")
    assert fast.predictor._adam._lists is not None
    for p, q in zip(fast.predictor.net.parameters(), ref.predictor.net.parameters()):
        assert torch.equal(p, q)


def test_a_learner_process_never_imports_torch_dynamo():
    """Broken by hand (DIRECT emptied, or Predictor.train_step back on optimizer.step()), this fails."""
    assert set(DIRECT) == {"add_param_group", "zero_grad", "state_dict", "load_state_dict"}
    code = """
import sys, tempfile, pathlib
import numpy as np
from intuphys_agent.core import AgentConfig
from intuphys_agent.core.roles import ActorRole, PredictorRole
pos = np.c_[np.eye(3)[:, :2] * 0.3, np.full(3, 0.075)]
cfg = AgentConfig.from_dict({"predictor.hidden": 16, "predictor.relation_dim": 8, "predictor.batch_size": 4,
                             "dqn.hidden": 16, "dqn.batch_size": 4, "dqn.grad_clip": 1.0})
pred, actor = PredictorRole(cfg, pos, np.full(3, 0.075), np.ones(3)), ActorRole(cfg, pos, np.full(3, 0.075), np.ones(3))
rng = np.random.default_rng(0)
for k in range(6):
    choice = actor.act(pos, np.zeros((3, 3)))
    after = pos + rng.normal(0, 0.01, (3, 3))
    pred.observe(pos, np.zeros((3, 3)), after, np.zeros((3, 3)), choice[0], choice[1], actor.force(choice))
    actor.observe(choice, pos, np.zeros((3, 3)), 0.5, after, np.zeros((3, 3)), False)
d = pathlib.Path(tempfile.mkdtemp())
pred.save(d / "p.pt"); actor.save(d / "a.pt")
PredictorRole.load(d / "p.pt"); ActorRole.load(d / "a.pt")
assert actor.learner.updates > 0 and pred.predictor.updates > 0
bad = [m for m in sys.modules if m.startswith("torch._dynamo")]
assert not bad, bad[:5]
"""
    subprocess.run([sys.executable, "-c", code], check=True, env=source_env())
