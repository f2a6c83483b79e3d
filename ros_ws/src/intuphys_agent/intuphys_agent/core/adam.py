"""Adam for the two learners: torch.optim.Adam (fused), stepped by its own kernel without the
optimizer's Python wrapper, and without importing torch._dynamo.

torch.optim's wrappers import torch._dynamo the first time one of them runs: Adam.step always
(`_use_grad_for_differentiable`), and add_param_group (so Adam's constructor), zero_grad,
state_dict and load_state_dict through `torch._disable_dynamo`. They do it only to keep
torch.compile from tracing them. Nothing here compiles, and that import cost about 2.4 s of CPU
per process on the 2-vCPU test machines (torch 2.13): every actor, predictor, offline-training and
reproduction process paid it before its first step, on top of importing torch.

- `_disable_dynamo` caches what it wraps in the wrapped function's `__dynamo_disable` attribute;
  setting it to the function itself makes the wrapper call the method directly, which is what
  the dynamo-disabled call does outside torch.compile. A torch whose wrapper differs ignores the
  attribute (then the import just happens, as before).
- `FusedAdam.step` is what Adam.step does for a plain fused group (torch.optim.adam._fused_adam):
  the state made as `Adam._init_group` makes it, steps += 1, then the fused kernel, so the same
  bits (tests/core/test_adam.py). Anything else falls back to optimizer.step().
"""
from __future__ import annotations

import torch
from torch.optim.optimizer import Optimizer

_WRAPPED = ("add_param_group", "zero_grad", "state_dict", "load_state_dict")


def _call_optimizer_methods_directly() -> list[str]:
    """Preset torch._disable_dynamo's cache on Optimizer's wrapped methods; the names it set."""
    done = []
    for name in _WRAPPED:
        wrapper = getattr(Optimizer, name, None)
        fn = getattr(wrapper, "__wrapped__", None)
        code = getattr(wrapper, "__code__", None)
        if fn is None or code is None or not code.co_filename.endswith("_compile.py"):
            continue
        setattr(fn, "__dynamo_disable", fn)
        done.append(name)
    return done


DIRECT = _call_optimizer_methods_directly()


def zero_grad(params) -> None:
    """optimizer.zero_grad(set_to_none=True), without its profiler hook."""
    for p in params:
        p.grad = None


def clip_grad_norm(params, max_norm: float) -> torch.Tensor:
    """torch.nn.utils.clip_grad_norm_(params, max_norm) to the bit, for a list of CPU float32
    parameters: the same foreach norm, total norm, clamped coefficient and foreach multiply,
    without listing and regrouping the tensors at every call: 0.17 ms instead of 0.30 ms (medians
    of 7 x 500 calls, interleaved, the DQN of 8 objects / 75 actions, AMD EPYC 2 vCPUs; a DQN step
    there is about 3 ms). Anything else goes to torch's own."""
    grads = [p.grad for p in params if p.grad is not None]
    if not grads or any(g.dtype != torch.float32 or g.device.type != "cpu" or g.is_sparse for g in grads):
        return torch.nn.utils.clip_grad_norm_(params, max_norm)
    with torch.no_grad():
        total = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads, 2.0)), 2.0)
        torch._foreach_mul_(grads, torch.clamp(float(max_norm) / (total + 1e-6), max=1.0))
    return total


def _plain_fused_group(opt) -> dict | None:
    """The one parameter group of a fused Adam that the kernel call below reproduces, or None."""
    if type(opt) is not torch.optim.Adam or len(opt.param_groups) != 1:
        return None
    group = opt.param_groups[0]
    plain = (group.get("fused") and not group.get("amsgrad") and not group.get("maximize")
             and not group.get("weight_decay") and not group.get("differentiable")
             and not group.get("capturable") and not isinstance(group["lr"], torch.Tensor)
             and not any(p.is_complex() or p.device.type != "cpu" for p in group["params"]))
    return group if plain else None


def _init_state(opt, group) -> None:
    """Adam._init_group's lazy state for a fused group: step (a 0-d scalar of the fused dtype), then the moments."""
    from torch.optim.optimizer import _get_scalar_dtype

    for p in group["params"]:
        state = opt.state[p]
        if len(state) == 0:
            state["step"] = torch.zeros((), dtype=_get_scalar_dtype(is_fused=True), device=p.device)
            state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)


class FusedAdam:
    """optimizer.step() for a learner's Adam, the per-step Python (hooks, grouping the tensors by
    device: about 0.2 ms of a 2 ms DQN step here) done once per optimizer."""

    def __init__(self):
        self._lists = None  # (params, exp_avgs, exp_avg_sqs, steps, group, optimizer)

    def reset(self) -> None:
        """Forget the state tensors (a loaded optimizer state is new tensors)."""
        self._lists = None

    def step(self, opt) -> None:
        fast = self._lists if self._lists is not None and self._lists[-1] is opt else None
        if fast is None:
            group = _plain_fused_group(opt)
            # A parameter without a gradient is skipped by Adam (its state is not made): leave that to it.
            if group is None or any(p.grad is None for p in group["params"]):
                opt.step()
                return
            _init_state(opt, group)
            state = [opt.state[p] for p in group["params"]]
            fast = self._lists = (list(group["params"]), [s["exp_avg"] for s in state],
                                  [s["exp_avg_sq"] for s in state], [s["step"] for s in state], group, opt)
        params, exp_avgs, exp_avg_sqs, steps, group, _ = fast
        grads = [p.grad for p in params]
        if any(g is None for g in grads):
            opt.step()
            return
        beta1, beta2 = group["betas"]
        with torch.no_grad():
            torch._foreach_add_(steps, 1)  # what torch.optim.adam._fused_adam does, then its kernel
            torch._fused_adam_(params, grads, exp_avgs, exp_avg_sqs, [], steps, amsgrad=False, lr=group["lr"],
                               beta1=beta1, beta2=beta2, weight_decay=0.0, eps=group["eps"], maximize=False,
                               grad_scale=None, found_inf=None)
