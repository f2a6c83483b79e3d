"""The DQN's training loss (dqn.q_loss) and its gradient, written out: the same aten kernels, on the
same tensors, in the order autograd's backward of that loss runs them, so the same bits
(tests/core/test_qgrad.py), without recording a graph or walking it.

Why: a stationary DQN step encodes one state (N (N-1) pair rows), so what it costs is mostly the
overhead around small kernels, and the DQN's `updates_per_step` steps per interaction are the
critical path of the loop (issue 14; README, *Many simulators*). The arithmetic is autograd's:
- Linear (addmm(b, x, W^T)): dW = g^T x (AddmmBackward0's mat2 gradient for a column-major W^T),
  db = sum_0 g, dx = g W; no dx for the encoder's first layer, whose input is data.
- Activations: their own aten backward kernels (silu_backward, threshold_backward, ...).
- Normalized Q (paper Eq. normQ): softmax backward by _softmax_backward_data, then the count n.
- The loss: mean-square of the sampled entries (an index_add of their gradients), plus
  logit_penalty times the logits' spread; the three gradients reaching Q (spread, spread's mean,
  softmax) are summed in autograd's order.
Covers an ObjectQNetwork with its own encoder and any DQNConfig; `supported` says when. The shared
encoder (DQNConfig.encoder 'predictor') trains through autograd as before.
"""
from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from .networks import MLP, ObjectQNetwork

_aten = torch.ops.aten


def _act_backward(act: nn.Module, grad: torch.Tensor, pre: torch.Tensor, post: torch.Tensor) -> torch.Tensor:
    """The gradient through activation `act` at pre-activation `pre` (output `post`), as autograd forms it."""
    if isinstance(act, nn.SiLU):
        return _aten.silu_backward(grad, pre)
    if isinstance(act, nn.ReLU):
        return _aten.threshold_backward(grad, post, 0)
    raise TypeError(f"no written-out backward for {type(act).__name__}")


_ACTIVATIONS = (nn.SiLU, nn.ReLU)


def _layers(mlp: MLP) -> list[tuple[nn.Linear, nn.Module | None]]:
    """(linear, the activation after it or None) for every layer of an MLP."""
    mods = [mlp.first, *mlp.rest]
    out = []
    for k, m in enumerate(mods):
        if isinstance(m, nn.Linear):
            nxt = mods[k + 1] if k + 1 < len(mods) else None
            out.append((m, nxt if isinstance(nxt, _ACTIVATIONS) else None))
    return out


def supported(net: nn.Module) -> bool:
    """True for an ObjectQNetwork with its own encoder and activations this module can differentiate."""
    if not isinstance(net, ObjectQNetwork) or hasattr(net, "_shared"):
        return False
    for mlp in (net.encoder.f_r, net.head):
        mods = [mlp.first, *mlp.rest]
        if not all(isinstance(m, (nn.Linear, *_ACTIVATIONS)) for m in mods):
            return False
        if type(mods[-1]) is not nn.Linear:
            return False
    return True


def _mlp_forward(mlp: MLP, x: torch.Tensor):
    """MLP(x) of rows x [R, in] and, per layer, (linear, activation, input, pre-activation, output) for
    the backward. Rows, not [..., in]: F.linear folds a batched input into these rows for its addmm
    anyway, so the same kernel on the same memory, without a reshape per layer and direction."""
    saved = []
    for lin, act in _layers(mlp):
        pre = F.linear(x, lin.weight, lin.bias)  # pre: [R, out]
        post = act(pre) if act is not None else pre  # post: [R, out]
        saved.append((lin, act, x, pre, post))
        x = post
    return x, saved


def _mlp_backward(saved, grad: torch.Tensor, grads: dict, input_grad: bool) -> torch.Tensor | None:
    """Backward through _mlp_forward's layers from the output gradient; fills grads[param]."""
    for k in range(len(saved) - 1, -1, -1):
        lin, act, x, pre, post = saved[k]
        if act is not None:
            grad = _act_backward(act, grad, pre, post)  # grad: [R, out]
        grads[lin.weight] = grad.t().mm(x)  # [out, in]
        grads[lin.bias] = grad.sum(0)  # [out]
        if k == 0 and not input_grad:
            return None
        grad = grad.mm(lin.weight)  # grad: [R, in]
    return grad


def encoder_input(net: ObjectQNetwork, d: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """The relation encoder's input rows x [U, P, 2F+3] of the distinct states d [U, N, 8], p [U, N, 3],
    as ObjectQNetwork.forward builds them. Data only: a caller whose states repeat may keep it."""
    pairs = net.encoder.pairs
    recv, send = pairs.recv_t, pairs.send_t
    with torch.inference_mode():
        return torch.cat([d[:, recv], d[:, send], p[:, send] - p[:, recv]], dim=-1)  # x: [U, P, 2F+3]


def loss_and_grads(net: ObjectQNetwork, d: torch.Tensor, p: torch.Tensor, flat_index: torch.Tensor,
                   y: torch.Tensor, config, x: torch.Tensor | None = None) -> tuple[torch.Tensor, dict]:
    """dqn.q_loss of net's Q on the distinct states d [U, N, 8], p [U, N, 3] at the sampled entries
    flat_index [B] (into Q.reshape(-1)) against y [B], and {parameter: gradient} of that loss.
    `x`: encoder_input(net, d, p), where the caller has it already.

    The tensors made here are inference tensors (torch.inference_mode, which skips the view and
    version-counter bookkeeping that no_grad still does: 10 % of this function's time, the same
    bits). A caller that changes the gradients in place does it inside inference_mode too."""
    enc = net.encoder
    n, u = enc.pairs.n, d.shape[0]
    grads: dict = {}
    with torch.inference_mode():
        # forward, as ObjectQNetwork.forward and q_loss compute it
        if x is None:
            x = encoder_input(net, d, p)  # x: [U, P, 2F+3]
        r_rows, enc_saved = _mlp_forward(enc.f_r, x.view(-1, x.shape[-1]))  # r_rows: [U P, D_r]
        r = r_rows.view(u, n, n - 1, enc.relation_dim)  # r: [U, N, N-1, D_r]
        e = r.sum(dim=2)  # e: [U, N, D_r]
        s = torch.cat([d, e], dim=-1)  # s: [U, N, F+D_r]
        xh = torch.cat([s.unsqueeze(2).expand(-1, -1, n - 1, -1), r], dim=-1)  # xh: [U, N, N-1, F+2 D_r]
        q_rows, head_saved = _mlp_forward(net.head, xh.view(-1, xh.shape[-1]))  # q_rows: [U P, A]
        q = q_rows.view(u, n, n - 1, -1)  # q: [U, N, N-1, A]
        mode = config.normalize
        if mode == "all":
            logits = q.flatten(start_dim=-3)  # logits: [U, N (N-1) A]
        else:
            logits = q  # logits: [U, N, N-1, A]
        if mode == "none":
            nq, count = q, 1
        else:
            soft = torch.softmax(logits, dim=-1)  # soft: like logits
            count = logits.shape[-1]
            nq = soft.view(q.shape) * count if config.scale_by_count else soft.view(q.shape)  # nq: [U, N, N-1, A]
        pred = nq.reshape(-1).index_select(0, flat_index)  # pred: [B]
        diff = pred - y  # diff: [B]
        loss = torch.mean(diff ** 2)
        spread_dims = (-3, -2, -1) if mode == "all" else (-1,)
        penalty = config.logit_penalty and mode != "none"
        if penalty:
            dev = q - q.mean(dim=spread_dims, keepdim=True)  # dev: [U, N, N-1, A]
            loss = loss + config.logit_penalty * (dev ** 2).mean()

        # backward, in autograd's order: the penalty's branch (created last) first
        g_q = None
        if penalty:
            # MeanBackward's grad.expand(shape) / numel, then PowBackward's grad * (2 * x.pow(1)): every entry
            # of the expanded gradient is one value, so it is divided once (a 0-d tensor, the same float32
            # division), and x.pow(1) is x; elementwise the same operations, so the same bits.
            g_spread = torch.full((), config.logit_penalty, dtype=q.dtype) / dev.numel()  # 0-d
            g_dev = g_spread * (2 * dev)  # g_dev: [U, N, N-1, A]
            reduced = 1
            for dim in spread_dims:
                reduced *= q.shape[dim]
            g_mean = (-g_dev).sum(dim=spread_dims, keepdim=True)  # g_mean: [U, 1, 1, 1] or [U, N, N-1, 1]
            g_q = g_dev + g_mean.expand(q.shape) / reduced  # g_q: [U, N, N-1, A]
        g_diff = (torch.ones((), dtype=q.dtype) / diff.numel()) * (2 * diff)  # [B], as g_dev above
        g_nq = torch.zeros(nq.numel(), dtype=q.dtype).index_add_(0, flat_index, g_diff).view(q.shape)
        if mode == "none":
            g_loss_q = g_nq  # [U, N, N-1, A]
        else:
            g_soft = (g_nq * count if config.scale_by_count else g_nq).view(logits.shape)  # like logits
            g_loss_q = _aten._softmax_backward_data(g_soft, soft, -1, soft.dtype).view(q.shape)  # [U, N, N-1, A]
        g_q = g_loss_q if g_q is None else g_q + g_loss_q  # g_q: [U, N, N-1, A]
        g_xh = _mlp_backward(head_saved, g_q.view(q_rows.shape), grads, input_grad=True).view(xh.shape)  # like xh
        width = s.shape[-1]
        g_s = g_xh[..., :width].sum(2)  # g_s: [U, N, F+D_r]
        g_r = g_xh[..., width:] + g_s[..., d.shape[-1]:].unsqueeze(2).expand(r.shape)  # g_r: [U, N, N-1, D_r]
        _mlp_backward(enc_saved, g_r.reshape(r_rows.shape), grads, input_grad=False)
    return loss, grads
