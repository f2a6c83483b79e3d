"""Graph physics network (the predictor) and the object-oriented DQN (paper Sec. "Network Models").

Factored like graph_nets' InteractionNetwork: a block does the gather/scatter over
object pairs, small injected MLPs do the learning. Every module takes the states
of U *distinct* scenes (the caller deduplicates a batch, see features.unique_states)
and the decoders then gather only the rows a sample needs, so the stationary
problem (one shared state) encodes once per batch.

Decoder input (the paper leaves the action input implicit): row (i, j) gets s_i,
r_ij, the force on i and the force on the partner j (zero for objects not pushed).
The partner's force is our addition: without it object i's decoder cannot know
that a pushed neighbour is about to hit it, so the relation object's motion would
be unpredictable. Both forces enter the first layer linearly, so that layer is
split into a per-state part (computed once per distinct state) and a per-sample
part (a 3 -> H product), which is exactly a Linear layer on the concatenation.
"""
from __future__ import annotations

import torch
from torch import nn

from .features import FEATURE_DIM, PairIndex


ACTIVATIONS = {"relu": nn.ReLU, "leaky_relu": lambda: nn.LeakyReLU(0.1), "silu": nn.SiLU, "elu": nn.ELU}


class MLP(nn.Module):
    """MLP: in -> hidden x layers -> out (ReLU unless `activation` names another of ACTIVATIONS);
    `first` is kept separate so callers can split it."""

    def __init__(self, in_dim: int, hidden: int, out_dim: int, layers: int = 2, activation: str = "relu"):
        super().__init__()
        act = ACTIVATIONS[activation]
        self.first = nn.Linear(in_dim, hidden)
        rest: list[nn.Module] = [act()]
        for _ in range(layers - 1):
            rest += [nn.Linear(hidden, hidden), act()]
        rest.append(nn.Linear(hidden, out_dim))
        self.rest = nn.Sequential(*rest)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.rest(self.first(x))

    def first_parts(self, *sizes: int) -> list[torch.Tensor]:
        """Column blocks of the first weight, one per input part: W x = sum_k W_k x_k."""
        assert sum(sizes) == self.first.in_features
        return list(torch.split(self.first.weight, list(sizes), dim=1))


class RelationEncoder(nn.Module):
    """r_ij = f_r(d_i, d_j, p_j - p_i) for every ordered pair (paper Eq. 2, plus the displacement),
    e_i = sum_j r_ij (Eq. 4), s_i = [d_i, e_i] (Eq. 5)."""

    def __init__(self, pairs: PairIndex, relation_dim: int, hidden: int, layers: int, activation: str = "relu"):
        super().__init__()
        self.pairs = pairs
        self.relation_dim = relation_dim
        self.f_r = MLP(2 * FEATURE_DIM + 3, hidden, relation_dim, layers, activation)

    def forward(self, d: torch.Tensor, p: torch.Tensor, mask: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """mask [U, N, N-1] (1: the pair interacts, 0: it has no relation) or None (every pair)."""
        n = self.pairs.n
        recv, send = self.pairs.recv_t, self.pairs.send_t
        x = torch.cat([d[:, recv], d[:, send], p[:, send] - p[:, recv]], dim=-1)  # x: [U, P, 2F+3]
        r = self.f_r(x).view(d.shape[0], n, n - 1, self.relation_dim)  # r: [U, N, N-1, D_r]
        if mask is not None:  # a pair out of reach has no relation, so it adds nothing to e_i
            r = r * mask.unsqueeze(-1)  # r: [U, N, N-1, D_r]
        e = r.sum(dim=2)  # e: [U, N, D_r]
        s = torch.cat([d, e], dim=-1)  # s: [U, N, F+D_r]
        return s, r


class PairDecoder(nn.Module):
    """A decoder over relations: out_i = sum_j g(s_i, r_ij, F_i, F_j) (paper Sec. "Position & Velocity Decoders")."""

    def __init__(self, state_dim: int, relation_dim: int, hidden: int, layers: int, out_dim: int = 3):
        super().__init__()
        self.sizes = (state_dim, relation_dim, 3, 3)
        self.g = MLP(sum(self.sizes), hidden, out_dim, layers)

    def shared(self, s: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
        """Per-state part of the first layer, W_s s_i + W_r r_ij + b."""
        w_s, w_r, _, _ = self.g.first_parts(*self.sizes)
        a_s = s @ w_s.T  # a_s: [U, N, H]
        a_r = r @ w_r.T  # a_r: [U, N, N-1, H]
        return a_r + a_s.unsqueeze(2) + self.g.first.bias  # [U, N, N-1, H]

    def rows(self, shared: torch.Tensor, f_self: torch.Tensor, f_other: torch.Tensor,
             mask: torch.Tensor | None = None) -> torch.Tensor:
        """Finish gathered rows: shared [B, K, N-1, H], f_self [B, K, 3], f_other [B, K, N-1, 3],
        mask [B, K, N-1] or None -> [B, K, 3]."""
        _, _, w_fs, w_fo = self.g.first_parts(*self.sizes)
        h = shared + (f_self @ w_fs.T).unsqueeze(2) + f_other @ w_fo.T  # h: [B, K, N-1, H]
        out = self.g.rest(h)  # out: [B, K, N-1, 3]
        if mask is not None:  # a pair out of reach contributes nothing (not even the MLP's bias)
            out = out * mask.unsqueeze(-1)  # out: [B, K, N-1, 3]
        return out.sum(dim=2)  # sum over relations j: [B, K, 3]

    def dense(self, s, r, f_self, f_other, mask=None) -> torch.Tensor:
        """Reference: the concatenated input through the whole MLP; s [B, N, S], r [B, N, N-1, D_r],
        f_self [B, N, 3], f_other [B, N, N-1, 3], mask [B, N, N-1] or None -> [B, N, 3]."""
        n1 = r.shape[2]
        x = torch.cat([s.unsqueeze(2).expand(-1, -1, n1, -1), r,
                       f_self.unsqueeze(2).expand(-1, -1, n1, -1), f_other], dim=-1)  # x: [B, N, N-1, S+D_r+6]
        out = self.g(x)  # out: [B, N, N-1, 3]
        if mask is not None:
            out = out * mask.unsqueeze(-1)  # out: [B, N, N-1, 3]
        return out.sum(dim=2)  # [B, N, 3]


class GraphPhysicsNetwork(nn.Module):
    """The predictor: relation encoder + position decoder + velocity decoder; outputs scaled changes."""

    def __init__(self, num_objects: int, relation_dim: int = 64, hidden: int = 128, layers: int = 2):
        super().__init__()
        self.pairs = PairIndex(num_objects)
        self.encoder = RelationEncoder(self.pairs, relation_dim, hidden, layers)
        state_dim = FEATURE_DIM + relation_dim
        self.pos_decoder = PairDecoder(state_dim, relation_dim, hidden, layers)
        self.vel_decoder = PairDecoder(state_dim, relation_dim, hidden, layers)

    def forward_objects(self, d, p, inverse, objects, forces, mask=None):
        """Changes of chosen objects of each sample.

        d [U, N, 8], p [U, N, 3]: distinct states; inverse [B]: state of each sample;
        objects [B, K]: objects wanted; forces [B, N, 3] scaled forces on every object;
        mask [U, N, N-1]: which pairs of each state interact (features.pair_mask), None: all.
        Returns (dpos, dvel), each [B, K, 3], scaled.
        """
        s, r = self.encoder(d, p, mask)  # s: [U, N, S], r: [U, N, N-1, D_r]
        b = torch.arange(objects.shape[0]).unsqueeze(1)  # b: [B, 1]
        u = inverse.unsqueeze(1)  # u: [B, 1]
        f_self = forces[b, objects]  # f_self: [B, K, 3]
        f_other = forces[b.unsqueeze(2), self.pairs.partner_t[objects]]  # f_other: [B, K, N-1, 3]
        # Multiply then gather when states are few (stationary: U = 1), gather then multiply otherwise.
        per_state = d.shape[0] * self.pairs.n <= objects.numel()
        if not per_state:
            s, r = s[u, objects], r[u, objects]  # s: [B, K, S], r: [B, K, N-1, D_r]
        m = None if mask is None else mask[u, objects]  # m: [B, K, N-1]
        out = []
        for dec in (self.pos_decoder, self.vel_decoder):
            shared = dec.shared(s, r)  # shared: [U, N, N-1, H] or [B, K, N-1, H]
            if per_state:
                shared = shared[u, objects]  # shared: [B, K, N-1, H]
            out.append(dec.rows(shared, f_self, f_other, m))  # [B, K, 3]
        return out[0], out[1]

    def forward_dense(self, d, p, forces, mask=None):
        """Reference implementation: every sample encoded on its own, all N(N-1) pairs decoded.
        d [B, N, 8], p [B, N, 3], forces [B, N, 3], mask [B, N, N-1] or None -> (dpos, dvel) [B, N, 3] each."""
        s, r = self.encoder(d, p, mask)  # s: [B, N, S], r: [B, N, N-1, D_r]
        f_other = forces[:, self.pairs.partner_t]  # f_other: [B, N, N-1, 3]
        return (self.pos_decoder.dense(s, r, forces, f_other, mask),
                self.vel_decoder.dense(s, r, forces, f_other, mask))


class ObjectQNetwork(nn.Module):
    """Object-oriented DQN: for every object i, from s_i and R_i = [r_i1 ... r_iN], an (N-1) x |A| block.

    Q[i, k, a] = h([s_i, r_ij]) with j the k-th partner of i, so Q is [N, N-1, |A|]
    (paper Sec. "Deep Q Network"). By default the DQN has its own relation encoder, so training
    it does not disturb the predictor's; given `shared_encoder` (the predictor's, as in the paper)
    it reads s_i and r_ij from that one without gradient and learns only its head.
    """

    def __init__(self, num_objects: int, num_actions: int, relation_dim: int = 32, hidden: int = 128,
                 layers: int = 2, init_logit_std: float = 0.0, activation: str = "relu",
                 shared_encoder: RelationEncoder | None = None):
        super().__init__()
        self.pairs = PairIndex(num_objects)
        self.num_actions = num_actions
        if shared_encoder is None:
            self.encoder = RelationEncoder(self.pairs, relation_dim, hidden, layers, activation)
        else:
            # A tuple, so the module is not registered: not in this network's parameters, optimiser
            # or state_dict (the predictor owns and saves it).
            self._shared = (shared_encoder,)
            relation_dim = shared_encoder.relation_dim
        self.head = MLP(FEATURE_DIM + 2 * relation_dim, hidden, num_actions, layers, activation)
        last = self.head.rest[-1]
        with torch.no_grad():
            # Zero (or small) final layer: every (i, r, a) starts with the same Q, so no
            # choice is preferred before anything was learned.
            last.weight.mul_(init_logit_std)
            last.bias.zero_()

    def forward(self, d: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """d [U, N, 8], p [U, N, 3] -> Q [U, N, N-1, |A|]."""
        if hasattr(self, "_shared"):
            with torch.no_grad():
                s, r = self._shared[0](d, p)  # s: [U, N, S], r: [U, N, N-1, D_r]
        else:
            s, r = self.encoder(d, p)  # s: [U, N, S], r: [U, N, N-1, D_r]
        x = torch.cat([s.unsqueeze(2).expand(-1, -1, r.shape[2], -1), r], dim=-1)  # x: [U, N, N-1, S+D_r]
        return self.head(x)  # q: [U, N, N-1, A]
