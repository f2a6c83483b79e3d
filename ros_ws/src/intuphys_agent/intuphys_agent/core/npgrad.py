"""The DQN's training loss (dqn.q_loss) and its gradient in numpy (DQNConfig.gradient 'numpy'): the
arithmetic of core/qgrad.py, float32, on numpy views of the parameters.

Why: a stationary step on 3 objects encodes one state (6 pair rows), so nearly all of qgrad's step is
the per-call overhead of about eighty torch kernels (several microseconds each), not arithmetic. numpy's
overhead per call on arrays this small is a fraction of that (benchmarks/bench_dqn_step.py). The price:
numpy's float32 kernels (its matrix products, exp) round differently from torch's, so the loss and the
gradients agree with autograd's to float32 rounding (tests/core/test_npgrad.py), not to the bit, and a run
with it is a different run from the default's (its choices drift apart once two Q entries nearly tie).
The optimiser stays torch's fused Adam, on the gradients handed back as tensors sharing this memory.

The maths (the paper's normalized Q, Eq. normQ, and the squared error toward R; the logit penalty):
- Linear y = x W^T + b: dW = g^T x, db = sum_0 g, dx = g W (none for the encoder's first layer: data).
- SiLU y = x sig(x): dy/dx = sig(x) (1 + x (1 - sig(x))); ReLU, leaky ReLU, ELU as their derivatives.
- Softmax s of logits l: dl = s (g - sum(g s)); the count n scales it as in the forward.
- The sampled entries' squared error: a bincount of 2 diff / B into Q's flat entries.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .networks import MLP, ObjectQNetwork
from .qgrad import _ACTIVATIONS, _layers

_F32 = np.float32


def _sigmoid(x: np.ndarray) -> np.ndarray:
    """1 / (1 + exp(-x)) without overflow: exp of -|x| only."""
    e = np.exp(-np.abs(x))
    return np.where(x >= 0, 1.0 / (1.0 + e), e / (1.0 + e)).astype(_F32, copy=False)


def _numpy_layers(mlp: MLP) -> list[tuple[nn.Linear, np.ndarray, np.ndarray, nn.Module | None]]:
    """(linear, W [out, in], b [out], activation or None) per layer; W and b share the parameters' memory,
    so the optimiser's in-place steps are seen without a copy."""
    return [(lin, lin.weight.detach().numpy(), lin.bias.detach().numpy(), act) for lin, act in _layers(mlp)]


def _forward(layers, x: np.ndarray):
    """MLP(x) of rows x [R, in] and, per layer, what the backward needs."""
    saved = []
    for lin, w, b, act in layers:
        pre = x @ w.T + b  # pre: [R, out]
        aux = None
        if act is None:
            post = pre
        elif isinstance(act, nn.SiLU):
            aux = _sigmoid(pre)
            post = pre * aux
        elif isinstance(act, nn.ReLU):
            post = np.maximum(pre, _F32(0))
        elif isinstance(act, nn.LeakyReLU):
            post = np.where(pre > 0, pre, pre * _F32(act.negative_slope))
        elif isinstance(act, nn.ELU):
            post = np.where(pre > 0, pre, _F32(act.alpha) * np.expm1(np.minimum(pre, _F32(0))))
        else:
            raise TypeError(f"no numpy backward for {type(act).__name__}")
        saved.append((lin, w, act, x, pre, post, aux))
        x = post
    return x, saved


def _backward(saved, grad: np.ndarray, grads: dict, input_grad: bool) -> np.ndarray | None:
    """Backward through _forward's layers from the output gradient [R, out]; fills grads[param]."""
    for k in range(len(saved) - 1, -1, -1):
        lin, w, act, x, pre, post, aux = saved[k]
        if isinstance(act, nn.SiLU):
            grad = grad * (aux * (1 + pre * (1 - aux)))  # grad: [R, out]
        elif isinstance(act, nn.ReLU):
            grad = np.where(post > 0, grad, _F32(0))
        elif isinstance(act, nn.LeakyReLU):
            grad = np.where(pre > 0, grad, grad * _F32(act.negative_slope))
        elif isinstance(act, nn.ELU):
            grad = np.where(pre > 0, grad, grad * (post + _F32(act.alpha)))
        grads[lin.weight] = grad.T @ x  # [out, in]
        grads[lin.bias] = grad.sum(0)  # [out]
        if k == 0 and not input_grad:
            return None
        grad = grad @ w  # grad: [R, in]
    return grad


def supported(net: nn.Module) -> bool:
    """True for an ObjectQNetwork with its own encoder and activations this module differentiates."""
    if not isinstance(net, ObjectQNetwork) or hasattr(net, "_shared"):
        return False
    for mlp in (net.encoder.f_r, net.head):
        mods = [mlp.first, *mlp.rest]
        if not all(isinstance(m, (nn.Linear, *_ACTIVATIONS)) for m in mods) or type(mods[-1]) is not nn.Linear:
            return False
    return True


def loss_and_grads(net: ObjectQNetwork, d: np.ndarray, x: np.ndarray, flat_index: np.ndarray,
                   y: np.ndarray, config) -> tuple[float, dict]:
    """dqn.q_loss of net's Q on the distinct states (features d [U, N, 8], the relation encoder's input rows
    x [U, P, 2F+3], qgrad.encoder_input) at the sampled entries flat_index [B] (into Q.reshape(-1)) against
    y [B], and {parameter: gradient as a float32 tensor} of that loss."""
    enc = net.encoder
    n, u, nd = enc.pairs.n, d.shape[0], d.shape[-1]
    d = np.asarray(d, _F32)
    y = np.asarray(y, _F32)
    r_rows, enc_saved = _forward(_numpy_layers(enc.f_r), x.reshape(-1, x.shape[-1]))  # r_rows: [U P, D_r]
    r = r_rows.reshape(u, n, n - 1, enc.relation_dim)  # r: [U, N, N-1, D_r]
    s = np.concatenate([d, r.sum(axis=2)], axis=-1)  # s: [U, N, F+D_r]
    xh = np.concatenate([np.broadcast_to(s[:, :, None], (u, n, n - 1, s.shape[-1])), r], axis=-1)  # [U, N, N-1, F+2 D_r]
    q_rows, head_saved = _forward(_numpy_layers(net.head), xh.reshape(-1, xh.shape[-1]))  # q_rows: [U P, A]
    q = q_rows.reshape(u, n, n - 1, -1)  # q: [U, N, N-1, A]
    mode = config.normalize
    logits = q.reshape(u, -1) if mode == "all" else q  # logits: [U, N (N-1) A] or [U, N, N-1, A]
    if mode == "none":
        nq, count = q, 1
    else:
        z = np.exp(logits - logits.max(axis=-1, keepdims=True))
        soft = z / z.sum(axis=-1, keepdims=True)  # soft: like logits
        count = logits.shape[-1]
        nq = (soft * _F32(count) if config.scale_by_count else soft).reshape(q.shape)  # nq: [U, N, N-1, A]
    diff = nq.reshape(-1)[flat_index] - y  # diff: [B]
    loss = float(np.mean(diff.astype(np.float64) ** 2))
    g_nq = np.bincount(flat_index, weights=diff * _F32(2.0 / diff.size), minlength=nq.size)  # [U N (N-1) A], float64
    g_nq = g_nq.astype(_F32).reshape(logits.shape)
    if mode == "none":
        g_q = g_nq.reshape(q.shape)  # g_q: [U, N, N-1, A]
    else:
        g_soft = g_nq * _F32(count) if config.scale_by_count else g_nq  # like logits
        g_q = (soft * (g_soft - (g_soft * soft).sum(axis=-1, keepdims=True))).reshape(q.shape)
    if config.logit_penalty and mode != "none":
        dims = (-3, -2, -1) if mode == "all" else (-1,)
        dev = q - q.mean(axis=dims, keepdims=True)  # dev: [U, N, N-1, A]
        loss += config.logit_penalty * float(np.mean(dev.astype(np.float64) ** 2))
        g_dev = dev * _F32(2.0 * config.logit_penalty / dev.size)  # d penalty / d dev
        g_q = g_q + (g_dev - g_dev.mean(axis=dims, keepdims=True))  # through dev = q - mean(q)
    grads: dict = {}
    g_xh = _backward(head_saved, g_q.reshape(q_rows.shape), grads, input_grad=True).reshape(xh.shape)  # like xh
    width = s.shape[-1]
    g_s = g_xh[..., :width].sum(axis=2)  # g_s: [U, N, F+D_r]
    g_r = g_xh[..., width:] + g_s[:, :, None, nd:]  # g_r: [U, N, N-1, D_r]
    _backward(enc_saved, g_r.reshape(r_rows.shape), grads, input_grad=False)
    return loss, {param: torch.from_numpy(np.ascontiguousarray(g, _F32)) for param, g in grads.items()}
