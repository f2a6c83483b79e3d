"""Configuration: one dataclass per component, a docstring per field (CleanRL Args style).

`from_dict` / `to_dict` map flat or nested dicts (YAML files, ROS parameters
named `predictor.lr`, ...) onto these classes; `validate()` raises ValueError
with a message that names the field, the value and what is accepted.
"""
from __future__ import annotations

import dataclasses
from typing import Any

from intuphys_sim.scenes import DEFAULT_SCENE
from intuphys_sim.spec import OneOf, Range

from .actions import NAMES as ACTION_SET_NAMES


class _Config:
    """Shared from_dict/to_dict/validate helpers of the config dataclasses."""

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (YAML-safe)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None = None, **overrides):
        """Build from a nested dict, or a flat one with dotted keys ("dqn.lr": 1e-3).

        Unknown keys raise ValueError (a typo in a YAML file must not be ignored).
        """
        merged: dict[str, Any] = {}
        for key, value in {**(data or {}), **overrides}.items():
            head, _, rest = str(key).partition(".")
            if rest:
                merged.setdefault(head, {})
                if not isinstance(merged[head], dict):
                    raise ValueError(f"{cls.__name__}: {head!r} given both as a value and as a section")
                merged[head][rest] = value
            elif isinstance(value, dict) and isinstance(merged.get(head), dict):
                merged[head].update(value)
            else:
                merged[head] = value
        fields = {f.name: f for f in dataclasses.fields(cls)}
        kwargs = {}
        for key, value in merged.items():
            if key not in fields and key in cls.RETIRED:
                cls._retired(key, value)
                continue
            if key not in fields:
                raise ValueError(f"{cls.__name__}: unknown field {key!r}; known: {', '.join(fields)}")
            default = fields[key].default_factory() if fields[key].default_factory is not dataclasses.MISSING else None
            if isinstance(default, _Config):
                kwargs[key] = value if isinstance(value, _Config) else type(default).from_dict(value)
            else:
                kwargs[key] = value
        obj = cls(**kwargs)
        obj.validate()
        return obj

    CONSTRAINTS: dict = {}
    """{field: Range or OneOf}: what each field accepts; validate() checks them, and the ROS
    parameter of the field carries the same range or choices (nodes.parameters)."""

    RETIRED: dict = {}
    """{name: (values, what the code does instead)}: fields that left the config (issue 39: no default
    path, preset or documented workflow set them). A checkpoint or file written before names them:
    one of these values (what the code now always does) loads as if absent; any other is refused
    with what became of the field. A section (features) gives the values of its fields, {name: value}."""

    @classmethod
    def _retired(cls, key: str, value) -> None:
        values, instead = cls.RETIRED[key]
        values = values() if callable(values) else values
        if isinstance(values, dict):  # a retired section: each field given must have its one value
            ok = isinstance(value, dict) and all(k in values and _same(v, values[k]) for k, v in value.items())
        else:
            ok = any(_same(value, v) for v in values)
        if not ok:
            raise ValueError(f"{cls.__name__}: {key!r} = {value!r} is no longer a config field (issue 39): "
                             f"{instead}")

    def validate(self) -> None:
        for name, constraint in self.CONSTRAINTS.items():
            constraint.check(f"{type(self).__name__}.{name}", getattr(self, name))
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, _Config):
                value.validate()


def _same(a, b) -> bool:
    """a == b, a bool never equal to a number (True is not 1 thread)."""
    return a == b and isinstance(a, bool) == isinstance(b, bool)


def _feature_scales() -> dict:
    from .features import FeatureScales  # torch: only when an old checkpoint is read

    return dataclasses.asdict(FeatureScales())


def _positive(integer=False, allow_zero=False) -> Range:
    return Range(1 if integer and not allow_zero else 0, low_open=not allow_zero and not integer, integer=integer)


POSITIVE, NON_NEGATIVE, COUNT = _positive(), _positive(allow_zero=True), _positive(integer=True)
UNIT = Range(0.0, 1.0)


@dataclasses.dataclass
class PredictorConfig(_Config):
    """The graph physics network (relation encoder + position/velocity decoders) and its training."""

    relation_dim: int = 64
    """Size D_r of a relation r_ij (and of e_i = sum_j r_ij)."""
    hidden: int = 128
    """Hidden units of every MLP of the predictor."""
    layers: int = 2
    """Hidden layers of every MLP of the predictor."""
    lr: float = 1e-3
    """Adam learning rate."""
    batch_size: int = 1024
    """Transitions per training step (the paper gives 1024 for the actor buffer's batch, none for this one)."""
    updates_per_step: int = 1
    """Training steps per interaction."""
    include_latest: bool = True
    """Put the newest transition into every batch (combined experience replay, Zhang & Sutton 2017),
    so the model learns what it has just seen before the next reward is computed."""
    grad_clip: float = 10.0
    """Max global gradient norm (0: no clipping)."""
    train_objects: str = "focus_relation"
    """Whose errors the training loss sums: 'focus_relation' (the paper's: the pushed object and the relation
    object of each transition) or 'all' (every object's: the others' motion, at rest or rolling and hit, is
    in every transition too; not in the paper). The reward is always the paper's focus and relation."""
    train_loss: str = "scaled"
    """Training objective over focus and relation: 'scaled' = ||dpos error|| / position_scale +
    ||dvel error|| / velocity_scale (ours: both terms of order 1), 'paper' = the paper's loss formula
    in physical units, ||.|| [m] + ||.|| [m/s] (velocity dominates), 'mse' = squared errors in
    physical units (the paper's words, "sum of mean squared errors"). The reward always uses 'paper'."""

    prior: str = "free_flight"
    """What the decoders' outputs are added to: 'free_flight' (the change core.physics.free_flight predicts:
    impulse / mass, gravity, floor friction, no sphere-sphere contacts), so they learn only the residual,
    contacts and the model's own errors (the default by measurement: the README's transfer levers and
    Table 1 with the prior); or 'none' (the whole change, the paper's)."""
    prior_spin: str = "carried"
    """The spin the free-flight prior gives every sphere at a frame's start, which the paper's state (Eq. 1)
    does not carry: 'rolling' (no slip, the contact point at rest, at every frame's start: the reproduction's
    ablation abl_spin) or 'carried' (a spin state the prior carries from frame to frame: none after a reset
    or in a state whose history is unknown, then the spin its own floor friction leaves, through a rollout's
    frames and through the transitions of one episode in training; the default by measurement,
    docs/research/rollouts.md). Both are the same for spheres at rest, so the stationary problem's
    predictions do not change."""
    prior_damping: bool = False
    """Put pybullet's velocity damping into the free-flight prior (core.physics.DAMPING: each step the force
    -m v (k1 + k2 |v|) and the like torque on the spin, k1 = k2 = 0.04, pybullet's default, which the
    simulator keeps): a lone sphere's motion is then exact to about 1e-8 m over 45 frames, so the network
    learns only the contacts. False (the default, Table 1's): the network learns the damping too. It changes
    the stationary problem's predictions as well: a pushed sphere is damped from the push's step on."""
    frame: str = "world"
    """The frame each pair's vectors are read in (not in the paper): 'world' (as the Featurizer gives them);
    'pair' = turned about the gravity axis so that x points from i to j, each pair's decoder term turned
    back before the sum, so a scene turned about the gravity axis gives exactly the turned prediction,
    without augmentation (a mirrored one does not); 'pair_mirror' = 'pair', and every prediction the mean
    of the network's and its mirror image's (each pair's inputs mirrored across the i -> j line, each term
    mirrored back), so a mirrored scene gives exactly the mirrored prediction too, at twice the cost."""
    reach: float = 0.0
    """Pairs of spheres whose surfaces are farther apart than this [m], less the distance both cover in a
    frame at their speeds, have no relation: nothing of theirs enters e_i or the decoders' sums, so a far
    sphere changes nothing and the sums do not grow with the object count (GNS's connectivity radius;
    not in the paper). 0.23 covers a push from rest (400 N on 0.25 kg: 0.22 m in a frame). Needs the
    prior 'free_flight': a sphere with no partner in reach gets the prior's change. 0: every pair."""
    contact: str = "sweep"
    """Per-pair inputs of the decoders that say where a contact falls (not in the paper): 'sweep' = both
    spheres moved on straight lines by their free-flight change over the frame (the push included), the
    smallest gap between the surfaces, when in the frame it falls, the gap at the frame's end and the
    closing speed (features.contact_features): a contact inside a frame is a threshold in these, and each
    is the same for a turned or mirrored scene and any object count (the default by measurement: the
    README's contact features and Table 1 with them); 'none' (the paper's decoder inputs)."""

    RETIRED = {"augment": (("none",), "training batches are not augmented (the transfer-prior study's lever, "
                                      "off by its decision; the code is in git, commit 3c05727)"),
               "input_noise": ((0.0,), "training inputs get no noise (the transfer-prior study's lever, off by "
                                       "its decision; the code is in git, commit 3c05727)")}

    CONSTRAINTS = {**{name: COUNT for name in ("relation_dim", "hidden", "layers", "batch_size", "updates_per_step")},
                   "lr": POSITIVE, "grad_clip": NON_NEGATIVE, "reach": NON_NEGATIVE,
                   "train_loss": OneOf(("scaled", "paper", "mse")),
                   "train_objects": OneOf(("focus_relation", "all")),
                   "prior": OneOf(("none", "free_flight")), "prior_spin": OneOf(("rolling", "carried")),
                   "frame": OneOf(("world", "pair", "pair_mirror")),
                   "contact": OneOf(("none", "sweep"))}

    def validate(self) -> None:
        super().validate()
        if self.reach > 0 and self.prior == "none":
            raise ValueError(f"PredictorConfig.reach {self.reach} needs prior 'free_flight': with prior 'none' a "
                             "sphere with no partner in reach would be predicted not to move; set reach 0 "
                             "(every pair) or prior 'free_flight'")


@dataclasses.dataclass
class DQNConfig(_Config):
    """The object-oriented deep Q network (paper Sec. "Deep Q Network") and its training."""

    relation_dim: int = 32
    """Size of the DQN's own relations r_ij (encoder 'own'; unused with 'predictor')."""
    encoder: str = "own"
    """Where the DQN's s_i and r_ij come from: 'own' = its own relation encoder, trained by the DQN
    loss; 'predictor' = the predictor's relation encoder (paper Sec. "Deep Q Network": the DQN takes
    R_obj_i and s_obj_i), read without gradient, so only the physics loss shapes it. 'predictor'
    needs the predictor in the same process: the no-ROS loop, not the ROS graph."""
    hidden: int = 128
    """Hidden units of every MLP of the DQN."""
    layers: int = 2
    """Hidden layers of every MLP of the DQN."""
    lr: float = 1e-3
    """Adam learning rate."""
    batch_size: int = 1024
    """Experiences per training step (paper: 1024)."""
    updates_per_step: int = 5
    """Training steps per interaction (the paper gives none). Cheap in the stationary problem (one state,
    encoded once), and the exploration depends on it: each tried choice must fall below the untried ones
    before the next greedy pick (the reproduction's ablation abl_one_update measures 1 against 5)."""
    normalize: str = "all"
    """Softmax set of the normalized Q (paper Eq. normQ): 'all' = over every (i, r, a) the agent can
    choose, 'action' = over the action set of each (i, r), 'none' = raw Q (the epsilon-greedy baseline)."""
    scale_by_count: bool = True
    """Multiply the softmax by its size n, so an untried choice starts at 1 and R in [0, 1] is on the
    same scale; False is the paper's literal softmax in [0, 1] (every entry ~1/n, far below R)."""
    gamma: float = 0.9
    """Discount of the non-stationary target (see ns_target)."""
    ns_target: str = "saturating"
    """Non-stationary target when no reset follows, with V' = max over the focus object's next-state
    normalized Q: 'clipped' = min(1, R + gamma V') (paper Eq. dqn), 'saturating' = 1 - (1 - R)(1 -
    gamma min(1, V')), which stays below 1 while R < 1. With the n-scaled softmax V' >= ~1 until every
    choice is tried, so 'clipped' sets most of the targets to exactly 1 and R barely reaches the
    DQN (benchmarks/bench_ns_target.py measures both)."""
    include_latest: bool = True
    """Put the newest experience into every batch (combined experience replay)."""
    refresh_reward: bool = False
    """Recompute R of sampled experiences with the current predictor (needs the predictor in-process)."""
    epsilon: float = 0.0
    """Random-choice probability (0 for the agent; the epsilon-greedy baseline sets it)."""
    init_logit_std: float = 0.0
    """Scale of the Q head's final layer at init (0: zero init, every choice starts equal)."""
    activation: str = "silu"
    """Hidden-layer activation of the DQN: 'silu' (default) or 'relu' (the paper preset's: the DQN papers it
    cites). With ReLU the Q head's units died near the end of 8-object/75-action exploration, Q went flat
    and the agent repeated itself; SiLU has no dead units."""
    grad_clip: float = 0.0
    """Max global gradient norm of a DQN step (0: no clipping). Off by default: no full reproduction
    has run with it."""
    logit_penalty: float = 0.01
    """Weight of an L2 penalty on the raw Q logits' deviation from their mean over the softmax set
    (not in the paper). It keeps the softmax from saturating: without it one entry of the
    8-object/27-action Q took all the mass, its gradient underflowed and the agent repeated it forever."""

    untried_margin: float = 0.2
    """Tie-break of the greedy choice toward untried triples (not in the paper): an (i, r, a) the
    agent has never tried is taken before a tried one whose normalized Q is higher by less than this, in
    normalized-Q units (the n-scaled softmax has mean 1, R lies in [0, 1]); among the untried, and where a
    tried one leads by more, the order is the normalized Q's, as in the paper's argmax (Eq. argmaxa). In
    the tail of a stationary run the normalized Q is nearly flat over the last untried triples, and the
    plain argmax spends most decisions on repeats (docs/research/table1-tail.md). "Tried" is the actor's
    coverage matrix, which the paper's method does without. 0: the plain argmax (the `paper` preset). 0.2 was
    chosen on seeds Table 1 does not use; on Table 1's own seeds it lowers the mean and the worst seed of every
    configuration measured (docs/bench/table1_margin.json against docs/bench/table1_tail.json)."""

    RETIRED = {"gradient": (("written", "autograd"), "the DQN's steps take the written gradient (core/qgrad.py, "
                                                     "autograd's bits); DQNLearner(gradient='autograd') is the "
                                                     "reference its tests and bench_dqn_step compare it with")}

    CONSTRAINTS = {**{name: COUNT for name in ("relation_dim", "hidden", "layers", "batch_size", "updates_per_step")},
                   "lr": POSITIVE, "normalize": OneOf(("all", "action", "none")),
                   "encoder": OneOf(("own", "predictor")), "ns_target": OneOf(("clipped", "saturating")),
                   "activation": OneOf(("relu", "silu")), "gamma": UNIT, "epsilon": UNIT,
                   **{name: NON_NEGATIVE
                      for name in ("init_logit_std", "logit_penalty", "grad_clip", "untried_margin")}}


@dataclasses.dataclass
class MotivatorConfig(_Config):
    """The internal motivator R = phi(loss) / U (paper Eq. phi and normR)."""

    phi: str = "identity"
    """phi: 'identity' (paper), 'sqrt' or 'log1p'; continuous and increasing, phi(0) = 0."""
    upper_bound: str = "running_max"
    """U: 'running_max' (max phi(loss) seen so far, so R in [0, 1]), 'fixed' (= fixed_value) or
    'none' (U = 1, R = phi(loss)). R is always clipped to [0, 1], the range the DQN's targets assume
    (paper Eq. normR)."""
    fixed_value: float = 1.0
    """U when upper_bound == 'fixed' [loss units]."""
    outlier_ratio: float = 10.0
    """With running_max, U is at most this times the second largest phi(loss) seen, so one outlier
    (a rogue 1e300 loss, a predictor spike) cannot set U for good; 0: the plain running max."""

    RETIRED = {"clip": ((True,), "R is always clipped to [0, 1] (the DQN's targets assume it)"),
               "eps": ((1e-8,), "U's floor is core.motivator.U_FLOOR, 1e-8")}

    CONSTRAINTS = {"phi": OneOf(("identity", "sqrt", "log1p")), "upper_bound": OneOf(("running_max", "fixed", "none")),
                   "fixed_value": POSITIVE, "outlier_ratio": NON_NEGATIVE}


@dataclasses.dataclass
class BufferConfig(_Config):
    """The prediction and actor replay buffers (paper Sec. "Replay Buffers")."""

    prediction_capacity: int = 2_500_000
    """Transitions kept by the prediction buffer (paper: 2.5e6; memory is allocated lazily)."""
    actor_capacity: int = 100_000
    """Experiences kept by the actor buffer (split evenly over focus objects)."""
    stratified: bool = True
    """Sample the actor buffer evenly over focus objects (paper Sec. "Deep Q Network")."""

    CONSTRAINTS = {"prediction_capacity": COUNT, "actor_capacity": COUNT}


SELECTORS = ("agent", "random", "epsilon_greedy", "ucb1", "sweep")
MODES = ("stationary", "non_stationary")
PARALLEL_UPDATES = ("per_transition", "per_round", "predictor_per_round")


@dataclasses.dataclass
class AgentConfig(_Config):
    """A whole agent: scene, action set, selector and the configs of its parts."""

    scene: str = DEFAULT_SCENE
    """Scene name (intuphys_sim scenes)."""
    action_set: str = "27"
    """Action set: '27', '75' or '9' (paper Sec. "Experiment Setup")."""
    max_force: float = 400.0
    """Each action's components (x, y in {-1, 0, 1} or {-1, -0.5, 0, 0.5, 1}, z in {0, 0.75, 1}) times
    this [N] (paper: 400 N); component-wise, as the paper's text says, so not unit vectors."""
    mode: str = "stationary"
    """'stationary' (target y = R) or 'non_stationary' (y = min(1, R + gamma max Q'))."""
    selector: str = "agent"
    """'agent' (normalized-Q DQN), or a baseline: 'random', 'epsilon_greedy', 'ucb1', 'sweep'."""
    seed: int = 0
    """Seed of random, numpy and torch."""
    ucb_c: float = 1.0
    """Exploration constant c of the UCB1 baseline."""
    parallel_updates: str = "predictor_per_round"
    """E environments: 'per_transition' trains E times a round, 'per_round' once, each batch with the E newest;
    'predictor_per_round' trains the predictor once and the DQN E times (bench_envs: what coverage needs).
    With one environment the three are the same run; with E > 1 the default, by measurement (README,
    *Parallel environments in the no-ROS loop*), is as good as per_transition to full coverage and faster."""
    predictor: PredictorConfig = dataclasses.field(default_factory=PredictorConfig)
    """Predictor network and training."""
    dqn: DQNConfig = dataclasses.field(default_factory=DQNConfig)
    """Object-oriented DQN and training."""
    motivator: MotivatorConfig = dataclasses.field(default_factory=MotivatorConfig)
    """Intrinsic reward."""
    buffers: BufferConfig = dataclasses.field(default_factory=BufferConfig)
    """Replay buffers."""

    RETIRED = {"features": (_feature_scales, "the feature scales are constants of core.features.FeatureScales"),
               "train_threads": ((1,), "torch runs one thread (core.seeding.TORCH_THREADS)"),
               "act_threads": ((1,), "torch runs one thread (core.seeding.TORCH_THREADS)"),
               "flush_denormal": ((True,), "every training step flushes denormals (core.seeding.denormals_flushed)"),
               "train_overlap": ((False,), "the no-ROS loop's two-core training is core.agent.Agent(..., "
                                           "train_overlap='process' or 'thread')"),
               "overlap_worker": (("process", "thread"), "it is the value of Agent(..., train_overlap=...)")}

    CONSTRAINTS = {"action_set": OneOf(tuple(ACTION_SET_NAMES)), "max_force": POSITIVE, "ucb_c": POSITIVE,
                   "mode": OneOf(MODES), "selector": OneOf(SELECTORS), "seed": Range(0, integer=True),
                   "parallel_updates": OneOf(PARALLEL_UPDATES)}

    @property
    def predictor_per_round(self) -> bool:
        """parallel_updates: the predictor trains once per round of E transitions (else after each)."""
        return self.parallel_updates in ("per_round", "predictor_per_round")

    @property
    def dqn_per_round(self) -> bool:
        """parallel_updates: the DQN trains once per round of E transitions (else after each)."""
        return self.parallel_updates == "per_round"

    def validate(self) -> None:
        # 27 (an int, as YAML reads it) names the same action set as '27'.
        if isinstance(self.action_set, int) and not isinstance(self.action_set, bool):
            self.action_set = str(self.action_set)
        super().validate()
        if self.dqn.encoder == "predictor" and (self.predictor.frame != "world" or self.predictor.reach > 0):
            raise ValueError("dqn.encoder 'predictor' reads the predictor's relation encoder in the world frame over "
                             "every pair, but predictor.frame is {!r} and predictor.reach {}: set frame 'world' and "
                             "reach 0, or dqn.encoder 'own'".format(self.predictor.frame, self.predictor.reach))


@dataclasses.dataclass
class ExperimentConfig(_Config):
    """A run: an agent and when to stop."""

    max_interactions: int = 75_000
    """Stop after this many interactions (paper: 75000)."""
    stop_at_full_coverage: bool = True
    """Stop as soon as action coverage reaches 1."""
    eval_samples: int = 200
    """Held-out random pushes for the 1-frame error."""
    agent: AgentConfig = dataclasses.field(default_factory=AgentConfig)
    """The agent."""

    CONSTRAINTS = {"max_interactions": COUNT, "eval_samples": COUNT}


def _field_default(cls, dotted: str):
    """The default of a dotted field of a config class (KeyError: no such leaf field)."""
    head, _, rest = dotted.partition(".")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    f = fields[head]
    value = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
    if isinstance(value, _Config) != bool(rest):
        raise KeyError(dotted)
    return _field_default(type(value), rest) if rest else value


def _number(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def parse_overrides(items, only: str = "", flag: str = "--set") -> dict[str, Any]:
    """`KEY=VALUE` strings (the `--set` of every command that takes one) -> {KEY: value}: KEY a dotted
    AgentConfig field (`dqn.lr`, `seed`), VALUE read as YAML and coerced to the field's type, as a ROS
    parameter of that name would be (`predictor.reach=1` is 1.0, `action_set=75` the string '75',
    `dqn.lr=1e-4` a float). Each item and then all of them together are checked by AgentConfig, so a
    typo or a value it does not accept is a ValueError that names it, never ignored. `only`: a prefix
    every KEY must have (train_offline's 'predictor.'); `flag` names the option in the message."""
    import yaml

    from intuphys_sim.spec import coerce

    expected = (f"expected {only}KEY=VALUE (KEY a dotted AgentConfig field{' under ' + only if only else ''}, "
                f"VALUE YAML), e.g. {flag} {only + 'lr=0.001' if only else 'predictor.frame=pair'}")
    out: dict[str, Any] = {}
    for item in items:
        key, eq, text = str(item).partition("=")
        key = key.strip()
        if not eq or not key or not key.startswith(only) or key == only:
            raise ValueError(f"{flag} {item!r}: {expected}")
        try:
            default = _field_default(AgentConfig, key)
        except KeyError:
            raise ValueError(f"{flag} {item!r}: no AgentConfig field {key!r}; {expected}") from None
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ValueError(f"{flag} {item!r}: the value is not YAML ({' '.join(str(err).split())})") from None
        try:
            if isinstance(value, str) and isinstance(default, float):
                value = _number(value)  # 1e-4: a string to PyYAML, a float to rcl (as `-p dqn.lr:=1e-4` is)
            value = coerce(key, value, default)
            AgentConfig.from_dict({key: value})
        except (ValueError, TypeError) as err:
            raise ValueError(f"{flag} {item!r}: {err}") from None
        out[key] = value
    try:  # fields that are fine alone but not together
        AgentConfig.from_dict(out)
    except (ValueError, TypeError) as err:
        raise ValueError(f"{flag} {' '.join(map(str, items))}: {err}") from None
    return out
