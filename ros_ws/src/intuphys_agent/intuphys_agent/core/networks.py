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

ACTIVATIONS = {"relu": nn.ReLU, "silu": nn.SiLU}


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


FRAMES = ("world", "pair", "pair_mirror")
# y -> -y in a pair's frame: the mirror image across the line through i and j (x points from i to j)
_MIRROR = torch.tensor([1.0, -1.0, 1.0])
_MIRROR_FEATURES = torch.tensor([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0])  # position y, velocity y


def pair_rotation(p: torch.Tensor, pairs: PairIndex) -> torch.Tensor:
    """[U, N, N-1, 2] (cos, sin) of the angle about the gravity axis from the world x axis to the
    horizontal direction i -> j of every pair (p [U, N, 3]); (1, 0) for a pair stacked vertically."""
    delta = p[:, pairs.send_t] - p[:, pairs.recv_t]  # delta: [U, P, 3]
    h = torch.sqrt(delta[..., 0] ** 2 + delta[..., 1] ** 2)  # h: [U, P]
    ok = h > 1e-9
    safe = torch.where(ok, h, torch.ones_like(h))
    c = torch.where(ok, delta[..., 0] / safe, torch.ones_like(h))  # c: [U, P]
    s = torch.where(ok, delta[..., 1] / safe, torch.zeros_like(h))  # s: [U, P]
    return torch.stack([c, s], -1).view(p.shape[0], pairs.n, pairs.n - 1, 2)  # [U, N, N-1, 2]


def to_pair(v: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
    """World vectors v [..., 3] into the pair frame of rot [..., 2] (turned by -angle about z)."""
    c, s = rot[..., 0], rot[..., 1]
    x, y = v[..., 0], v[..., 1]
    return torch.stack([c * x + s * y, c * y - s * x, v[..., 2]], -1)


def to_world(v: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
    """Pair-frame vectors v [..., 3] back into the world frame (turned by +angle about z)."""
    c, s = rot[..., 0], rot[..., 1]
    x, y = v[..., 0], v[..., 1]
    return torch.stack([c * x - s * y, s * x + c * y, v[..., 2]], -1)


def features_to_pair(d: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
    """Object features d [..., 8] (position, velocity, radius, mass) with both vectors in the pair frame."""
    return torch.cat([to_pair(d[..., 0:3], rot), to_pair(d[..., 3:6], rot), d[..., 6:]], -1)


class RelationEncoder(nn.Module):
    """r_ij = f_r(d_i, d_j, p_j - p_i) for every ordered pair (paper Eq. 2, plus the displacement),
    e_i = sum_j r_ij (Eq. 4), s_i = [d_i, e_i] (Eq. 5)."""

    def __init__(self, pairs: PairIndex, relation_dim: int, hidden: int, layers: int, activation: str = "relu"):
        super().__init__()
        self.pairs = pairs
        self.relation_dim = relation_dim
        self.f_r = MLP(2 * FEATURE_DIM + 3, hidden, relation_dim, layers, activation)

    def forward(self, d: torch.Tensor, p: torch.Tensor, mask: torch.Tensor | None = None,
                rot: torch.Tensor | None = None, mirror: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """mask [U, N, N-1] (1: the pair interacts, 0: it has no relation) or None (every pair);
        rot [U, N, N-1, 2] (pair_rotation) or None: with it every pair's vectors are read in the pair's
        frame, so r_ij and e_i do not change when the scene turns about the gravity axis, and s_i is
        given per pair ([U, N, N-1, F+D_r], d_i in that pair's frame) instead of per object;
        mirror (with rot): every pair's vectors mirrored in that frame (y -> -y), which is exactly how
        the pair frames see the scene mirrored about any vertical plane."""
        n, u = self.pairs.n, d.shape[0]
        recv, send = self.pairs.recv_t, self.pairs.send_t
        d_i, d_j, disp = d[:, recv], d[:, send], p[:, send] - p[:, recv]  # [U, P, F], [U, P, F], [U, P, 3]
        if rot is not None:
            flat = rot.view(u, n * (n - 1), 2)  # flat: [U, P, 2]
            d_i, d_j, disp = features_to_pair(d_i, flat), features_to_pair(d_j, flat), to_pair(disp, flat)
            if mirror:
                d_i, d_j, disp = d_i * _MIRROR_FEATURES, d_j * _MIRROR_FEATURES, disp * _MIRROR  # [U, P, F], [U, P, 3]
        x = torch.cat([d_i, d_j, disp], dim=-1)  # x: [U, P, 2F+3]
        r = self.f_r(x).view(u, n, n - 1, self.relation_dim)  # r: [U, N, N-1, D_r]
        if mask is not None:  # a pair out of reach has no relation, so it adds nothing to e_i
            r = r * mask.unsqueeze(-1)  # r: [U, N, N-1, D_r]
        e = r.sum(dim=2)  # e: [U, N, D_r]
        if rot is not None:
            # s: [U, N, N-1, F+D_r]
            s = torch.cat([d_i.view(u, n, n - 1, -1), e.unsqueeze(2).expand(-1, -1, n - 1, -1)], -1)
        else:
            s = torch.cat([d, e], dim=-1)  # s: [U, N, F+D_r]
        return s, r


class PairDecoder(nn.Module):
    """A decoder over relations: out_i = sum_j g(s_i, r_ij, F_i, F_j[, c_ij]) (paper Sec. "Position & Velocity
    Decoders"; c_ij, the pair's contact features, only with contact_dim > 0)."""

    def __init__(self, state_dim: int, relation_dim: int, hidden: int, layers: int, out_dim: int = 3,
                 contact_dim: int = 0):
        super().__init__()
        self.contact_dim = contact_dim
        self.sizes = (state_dim, relation_dim, 3, 3) + ((contact_dim,) if contact_dim else ())
        self.g = MLP(sum(self.sizes), hidden, out_dim, layers)

    def shared(self, s: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
        """Per-state part of the first layer, W_s s_i + W_r r_ij + b (s per object [.., N, S] or, in the
        pair frame, per pair [.., N, N-1, S])."""
        w_s, w_r = self.g.first_parts(*self.sizes)[:2]
        a_s = s @ w_s.T  # a_s: [U, N, H] or [U, N, N-1, H]
        a_r = r @ w_r.T  # a_r: [U, N, N-1, H]
        if a_s.dim() < a_r.dim():
            a_s = a_s.unsqueeze(-2)  # a_s: [U, N, 1, H]
        return a_r + a_s + self.g.first.bias  # [U, N, N-1, H]

    def rows(self, shared: torch.Tensor, f_self: torch.Tensor, f_other: torch.Tensor,
             mask: torch.Tensor | None = None, rot: torch.Tensor | None = None, mirror: bool = False,
             contact: torch.Tensor | None = None) -> torch.Tensor:
        """Finish gathered rows: shared [B, K, N-1, H], f_self [B, K, 3], f_other [B, K, N-1, 3],
        mask [B, K, N-1] or None, rot [B, K, N-1, 2] or None (forces read, and terms given, in the
        pair frame, each term turned back to the world before the sum), mirror (with rot: forces
        mirrored in the pair frame and each term mirrored back), contact [B, K, N-1, C] (with
        contact_dim C; invariant, so the same in every frame) -> [B, K, 3]."""
        # the sum over relations j: [B, K, 3]
        return self.terms(shared, f_self, f_other, mask, rot, mirror, contact).sum(dim=2)

    def terms(self, shared: torch.Tensor, f_self: torch.Tensor, f_other: torch.Tensor,
              mask: torch.Tensor | None = None, rot: torch.Tensor | None = None, mirror: bool = False,
              contact: torch.Tensor | None = None) -> torch.Tensor:
        """rows' g(s_i, r_ij, F_i, F_j[, c_ij]) of every relation before the sum: [B, K, N-1, 3] (any
        number of relations in the third axis: the shapes of `rows` with N-1 replaced)."""
        parts = self.g.first_parts(*self.sizes)
        w_fs, w_fo = parts[2], parts[3]
        if rot is None:
            h = shared + (f_self @ w_fs.T).unsqueeze(2) + f_other @ w_fo.T  # h: [B, K, N-1, H]
        else:
            f_self = to_pair(f_self.unsqueeze(2).expand_as(f_other), rot)  # f_self: [B, K, N-1, 3]
            f_other = to_pair(f_other, rot)  # f_other: [B, K, N-1, 3]
            if mirror:
                f_self, f_other = f_self * _MIRROR, f_other * _MIRROR
            h = shared + f_self @ w_fs.T + f_other @ w_fo.T  # h: [B, K, N-1, H]
        if self.contact_dim:
            h = h + contact @ parts[4].T  # h: [B, K, N-1, H]
        out = self.g.rest(h)  # out: [B, K, N-1, 3]
        if rot is not None:
            out = to_world(out * _MIRROR if mirror else out, rot)  # out: [B, K, N-1, 3]
        if mask is not None:  # a pair out of reach contributes nothing (not even the MLP's bias)
            out = out * mask.unsqueeze(-1)  # out: [B, K, N-1, 3]
        return out  # [B, K, N-1, 3]

    def dense(self, s, r, f_self, f_other, mask=None, rot=None, mirror=False, contact=None) -> torch.Tensor:
        """Reference: the concatenated input through the whole MLP; s [B, N, S] (or [B, N, N-1, S] in the
        pair frame), r [B, N, N-1, D_r], f_self [B, N, 3], f_other [B, N, N-1, 3], mask [B, N, N-1] or None,
        rot [B, N, N-1, 2] or None, mirror as in rows, contact [B, N, N-1, C] or None -> [B, N, 3]."""
        n1 = r.shape[2]
        f_self = f_self.unsqueeze(2).expand(-1, -1, n1, -1)  # f_self: [B, N, N-1, 3]
        if rot is not None:
            f_self, f_other = to_pair(f_self, rot), to_pair(f_other, rot)
            if mirror:
                f_self, f_other = f_self * _MIRROR, f_other * _MIRROR
        s = s if s.dim() == 4 else s.unsqueeze(2).expand(-1, -1, n1, -1)  # s: [B, N, N-1, S]
        parts = [s, r, f_self, f_other] + ([contact] if self.contact_dim else [])
        x = torch.cat(parts, dim=-1)  # x: [B, N, N-1, S+D_r+6(+C)]
        out = self.g(x)  # out: [B, N, N-1, 3]
        if rot is not None:
            out = to_world(out * _MIRROR if mirror else out, rot)  # out: [B, N, N-1, 3]
        if mask is not None:
            out = out * mask.unsqueeze(-1)  # out: [B, N, N-1, 3]
        return out.sum(dim=2)  # [B, N, 3]


class GraphPhysicsNetwork(nn.Module):
    """The predictor: relation encoder + position decoder + velocity decoder; outputs scaled changes."""

    def __init__(self, num_objects: int, relation_dim: int = 64, hidden: int = 128, layers: int = 2,
                 frame: str = "world", contact_dim: int = 0):
        super().__init__()
        if frame not in FRAMES:
            raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
        self.frame = frame  # PredictorConfig.frame (no weights of its own: any checkpoint loads)
        # 'pair_mirror': the mean of the network and of its mirror image, f(x) and M f(M x), so the
        # prediction for a mirrored scene is exactly the mirrored prediction
        self.mirrors = (False, True) if frame == "pair_mirror" else (False,)
        self.pairs = PairIndex(num_objects)
        self.encoder = RelationEncoder(self.pairs, relation_dim, hidden, layers)
        state_dim = FEATURE_DIM + relation_dim
        self.contact_dim = contact_dim  # PredictorConfig.contact: per-row contact features into the decoders
        self.pos_decoder = PairDecoder(state_dim, relation_dim, hidden, layers, contact_dim=contact_dim)
        self.vel_decoder = PairDecoder(state_dim, relation_dim, hidden, layers, contact_dim=contact_dim)

    def forward_objects(self, d, p, inverse, objects, forces, mask=None, contact=None):
        """Changes of chosen objects of each sample.

        d [U, N, 8], p [U, N, 3]: distinct states; inverse [B]: state of each sample;
        objects [B, K]: objects wanted; forces [B, N, 3] scaled forces on every object;
        mask [U, N, N-1]: which pairs of each state interact (features.pair_mask), None: all;
        contact [B, K, N-1, C]: each row's contact features (features.contact_features; needed when
        contact_dim C > 0). Returns (dpos, dvel), each [B, K, 3], scaled.
        """
        self._check_contact(contact)
        return self._over_mirrors(p, lambda rot, mirror: self._objects(d, p, inverse, objects, forces, mask, rot,
                                                                       mirror, contact))  # [B, K, 3] each

    def _over_mirrors(self, p, pass_):
        """(dpos, dvel) of pass_(rot, mirror), rot the pair rotation of the states p [U, N, 3] (None in the world
        frame), averaged over the frame's mirrors ('pair_mirror': the network and its mirror image)."""
        rot = pair_rotation(p, self.pairs) if self.frame != "world" else None  # rot: [U, N, N-1, 2]
        outs = [pass_(rot, mirror) for mirror in self.mirrors]
        if len(outs) == 1:
            return outs[0]
        return (outs[0][0] + outs[1][0]) * 0.5, (outs[0][1] + outs[1][1]) * 0.5  # [.., K, 3] each

    def _check_contact(self, contact) -> None:
        if (contact is None) != (self.contact_dim == 0):
            raise ValueError(f"this network takes {self.contact_dim} contact features per row (0: none), "
                             f"got {'none' if contact is None else tuple(contact.shape)}")

    def _objects(self, d, p, inverse, objects, forces, mask, rot, mirror, contact):
        # s: [U, N, S] ([U, N, N-1, S] in the pair frame), r: [U, N, N-1, D_r]
        s, r = self.encoder(d, p, mask, rot, mirror)
        b = torch.arange(objects.shape[0]).unsqueeze(1)  # b: [B, 1]
        u = inverse.unsqueeze(1)  # u: [B, 1]
        f_self = forces[b, objects]  # f_self: [B, K, 3]
        f_other = forces[b.unsqueeze(2), self.pairs.partner_t[objects]]  # f_other: [B, K, N-1, 3]
        # Multiply then gather when states are few (stationary: U = 1), gather then multiply otherwise.
        per_state = d.shape[0] * self.pairs.n <= objects.numel()
        if not per_state:
            s, r = s[u, objects], r[u, objects]  # s: [B, K, S], r: [B, K, N-1, D_r]
        m = None if mask is None else mask[u, objects]  # m: [B, K, N-1]
        rk = None if rot is None else rot[u, objects]  # rk: [B, K, N-1, 2]
        out = []
        for dec in (self.pos_decoder, self.vel_decoder):
            shared = dec.shared(s, r)  # shared: [U, N, N-1, H] or [B, K, N-1, H]
            if per_state:
                shared = shared[u, objects]  # shared: [B, K, N-1, H]
            out.append(dec.rows(shared, f_self, f_other, m, rk, mirror, contact))  # [B, K, 3]
        return out[0], out[1]

    def forward_one_push(self, d, p, inverse, pushed, objects, force, mask=None, contact=None, contact_rest=None):
        """forward_objects for rows in which one object is pushed: the same changes, fewer MLP rows.

        d [U, N, 8], p [U, N, 3]: distinct states; inverse [R]: state of each row; pushed [R]: the object
        pushed; objects [R, K]: objects wanted; force [R, 3] the scaled force on `pushed` (the others get
        none); mask [U, N, N-1] or None; contact [R, K, N-1, C]: each row's contact features, and
        contact_rest [U, N, N-1, C]: each state's with no push (None for both when contact_dim is 0).
        Returns (dpos, dvel), each [R, K, 3], scaled.

        A relation (i, j) with neither sphere pushed sees zero forces and the state's unpushed contact
        features, so its term g(s_i, r_ij, 0, 0, c_ij) is one per (state, i, j) whatever the push: it is
        computed once for every pair of every state, and a row pays only for its relations with the pushed
        sphere, N-1 for the pushed object and one for any other. In the stationary problem (U = 1) that is
        2 (N-1) relations per push for every object's change instead of N (N-1). The sum is the same, in
        another order of additions (a row's total is the unpushed one with its pushed relation swapped).
        """
        self._check_contact(contact)
        self._check_contact(contact_rest)
        # ([R, K, 3], [R, K, 3])
        return self._over_mirrors(p, lambda rot, mirror: self._one_push(d, p, inverse, pushed, objects, force, mask,
                                                                        rot, mirror, contact, contact_rest))

    def _one_push(self, d, p, inverse, pushed, objects, force, mask, rot, mirror, contact, contact_rest):
        # s: [U, N, S] ([U, N, N-1, S] in the pair frame), r: [U, N, N-1, D_r]
        s, r = self.encoder(d, p, mask, rot, mirror)
        u, n = d.shape[0], self.pairs.n
        rows, k = objects.shape
        state = inverse.unsqueeze(1).expand(rows, k)  # state: [R, K]
        hit = pushed.unsqueeze(1).expand(rows, k)  # hit: [R, K] the pushed object of each row
        own = objects == hit  # own: [R, K] the pushed object's own change
        si, sk = own.nonzero(as_tuple=True)  # [R1] each: rows asking for the pushed object
        oi, ok = (~own).nonzero(as_tuple=True)  # [R2] each: rows asking for another object
        a = state[si, sk], objects[si, sk]  # the (state, object) of each R1 row
        slot = torch.where(hit < objects, hit, hit - 1)[oi, ok]  # slot: [R2] the pushed sphere in the object's block
        b = state[oi, ok], objects[oi, ok], slot  # the (state, object, slot) of each R2 row
        quiet_self, quiet_other = torch.zeros(u, n, 3), torch.zeros(u, n, n - 1, 3)  # no push anywhere
        out = []
        for dec in (self.pos_decoder, self.vel_decoder):
            shared = dec.shared(s, r)  # shared: [U, N, N-1, H]
            quiet = dec.terms(shared, quiet_self, quiet_other, mask, rot, mirror, contact_rest)  # quiet: [U, N, N-1, 3]
            mine = dec.rows(shared[a].unsqueeze(1), force[si].unsqueeze(1), torch.zeros(len(si), 1, n - 1, 3),
                            None if mask is None else mask[a].unsqueeze(1),
                            None if rot is None else rot[a].unsqueeze(1),
                            mirror, None if contact is None else contact[si, sk].unsqueeze(1))[:, 0]  # mine: [R1, 3]
            swap = dec.terms(shared[b][:, None, None], torch.zeros(len(oi), 1, 3), force[oi][:, None, None],
                             None if mask is None else mask[b][:, None, None],
                             None if rot is None else rot[b][:, None, None], mirror,
                             None if contact is None else contact[oi, ok, slot][:, None, None]
                             )[:, 0, 0]  # swap: [R2, 3]
            others = quiet.sum(2)[b[:2]] - quiet[b] + swap  # others: [R2, 3]
            res = torch.zeros(rows, k, 3).index_put((si, sk), mine).index_put((oi, ok), others)  # res: [R, K, 3]
            out.append(res)
        return out[0], out[1]

    def forward_dense(self, d, p, forces, mask=None, contact=None):
        """Reference implementation: every sample encoded on its own, all N(N-1) pairs decoded.
        d [B, N, 8], p [B, N, 3], forces [B, N, 3], mask [B, N, N-1] or None, contact [B, N, N-1, C] or None
        -> (dpos, dvel) [B, N, 3] each."""
        self._check_contact(contact)
        rot = pair_rotation(p, self.pairs) if self.frame != "world" else None  # rot: [B, N, N-1, 2]
        f_other = forces[:, self.pairs.partner_t]  # f_other: [B, N, N-1, 3]
        pos, vel = 0.0, 0.0
        for mirror in self.mirrors:
            s, r = self.encoder(d, p, mask, rot, mirror)  # s: [B, N, S] or [B, N, N-1, S], r: [B, N, N-1, D_r]
            pos = pos + self.pos_decoder.dense(s, r, forces, f_other, mask, rot, mirror, contact) / len(self.mirrors)
            vel = vel + self.vel_decoder.dense(s, r, forces, f_other, mask, rot, mirror, contact) / len(self.mirrors)
        return pos, vel  # [B, N, 3] each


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
