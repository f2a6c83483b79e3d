"""Named AgentConfig presets: the paper's method as Choi & Yoon (2019) write it (`paper`), and our
opt-in options for long rollouts (`rollouts`) and for other object counts (`transfer`).

A preset is a flat dict of dotted AgentConfig fields ("dqn.normalize": "action"); every
field not named keeps our default. Each entry of PAPER carries its basis: what the
paper says (with its section), or how a contradiction or a silence of the paper was
resolved. `experiment --preset paper`, the launch file (`preset:=paper`) and the
reproduction's "paper's method" column all apply it through `preset_overrides`.
"""
from __future__ import annotations

from typing import Any, NamedTuple


class Setting(NamedTuple):
    value: Any
    basis: str  # "paper: ...", "contradiction: ...", or "silence: ..."


PAPER: dict[str, Setting] = {
    "dqn.normalize": Setting("action", 'paper: Eq. normQ, a softmax over the |A| actions ("Intrinsic Reward '
                             'Normalization")'),
    "dqn.scale_by_count": Setting(False, "paper: the normalized Q lies in [0, 1] (Eq. normQ), no factor n"),
    "motivator.phi": Setting("identity", 'paper: "phi to be an identity function" (Experiment Setup)'),
    "motivator.upper_bound": Setting("fixed", "contradiction: U is 'infinity' (Experiment Setup), which makes "
                                     "every R = loss / U zero; R must lie in [0, 1] (Eq. normR): U fixed and large"),
    "motivator.fixed_value": Setting(2.71e38, "contradiction: as above; the largest U for which no run's rewards "
                                     "are all read as 0 by the DQN (issue 41's rule): the float32 actor buffer, "
                                     "read with denormals flushed, makes any R below 2^-126 zero, and the smallest "
                                     "largest loss of a run measured is 3.196 (6 objects / 27 actions, seed 3; "
                                     "docs/bench/paper_u_rule.json): U = 3.196 / 2^-126, rounded down. Every R is "
                                     "then below 1.2e-38, far below the float32 resolution of the normalized Q it "
                                     "is compared with, so the DQN sees U = infinity; the U-sensitivity table of "
                                     "the reproduction shows what finite U do (docs/research/paper-method.md)"),
    "motivator.outlier_ratio": Setting(0.0, "paper: no outlier guard (unused with a fixed U)"),
    "dqn.activation": Setting("relu", "silence: no activation is named; ReLU, the default of the DQN papers "
                              "it cites"),
    "dqn.logit_penalty": Setting(0.0, "paper: no penalty on the Q logits"),
    "dqn.updates_per_step": Setting(1, "silence: updates per interaction are not given; one"),
    "predictor.updates_per_step": Setting(1, "silence: as for the DQN, one"),
    "dqn.include_latest": Setting(False, 'paper: "past experiences are sampled uniformly" (Replay Buffers)'),
    "predictor.include_latest": Setting(False, "paper: as above, uniform sampling"),
    "dqn.init_logit_std": Setting(1.0, "silence: no initialisation is given; the framework default (PyTorch's "
                                  "Linear init, std 1 x default)"),
    "dqn.grad_clip": Setting(0.0, "silence: no gradient clipping is mentioned; none"),
    "dqn.untried_margin": Setting(0.0, "paper: the greedy choice is the argmax of the normalized Q (Eq. argmaxa), "
                                  "no tie-break toward untried triples"),
    "predictor.grad_clip": Setting(0.0, "silence: as above, none"),
    "dqn.encoder": Setting("predictor", 'paper: the DQN "takes R_obj_i and s_obj_i as input" from the relation '
                           'encoder (Deep Q Network); read without gradient (silence: whether the DQN loss trains '
                           'the encoder); no-ROS loop only'),
    "predictor.train_loss": Setting("paper", 'contradiction: "sum of mean squared errors" against a formula of '
                                    "unsquared L2 norms (Position & Velocity Decoders): the formula, in physical "
                                    "units, the loss the reward uses too"),
    "predictor.prior": Setting("none", 'paper: the decoders "predict the change in position and change in '
                               'velocity" themselves, summed over relations (Position & Velocity Decoders)'),
    "predictor.frame": Setting("world", "paper: the object features in the scene's frame, object-centric "
                               "positions (Representation); no per-pair frame"),
    "predictor.reach": Setting(0.0, "paper: every pair of objects has a relation, e_i sums over all of them "
                               "(Relation Encoder)"),
    "predictor.contact": Setting("none", "paper: the decoders take s_i and r_ij (Position & Velocity "
                                 "Decoders); no contact features"),
    "dqn.ns_target": Setting("clipped", "paper: Eq. dqn, min(1, R + gamma max Q')"),
    "dqn.gamma": Setting(0.9, "silence: the discount of Eq. dqn is given only as 'in [0, 1]'; 0.9. It acts only "
                         "in the non-stationary problem (the stationary target is R); the reproduction runs 0.99, "
                         "the DQN paper's it cites (Mnih et al. 2015), beside it"),
    "dqn.batch_size": Setting(1024, 'paper: "a sampling batch size of 1024" (Stationary State); silence: whether '
                              "per object or in total: 1024 in total, split evenly over the objects (stratified), "
                              'as "samples 1024 past experiences for all objects" reads; its "525 unique actions '
                              '... from 1024 samples" reads per object, which the reproduction runs beside it '
                              "(batch 1024 N)"),
    "predictor.batch_size": Setting(1024, "silence: the predictor's batch is not given; the actor's 1024"),
    "dqn.lr": Setting(1e-3, "silence: no optimiser or learning rate is given; Adam at 1e-3 (the reproduction "
                      "runs 1e-4 beside it)"),
    "predictor.lr": Setting(1e-3, "silence: as for the DQN, Adam at 1e-3"),
    "dqn.hidden": Setting(128, "silence: no network sizes are given; MLPs of 128 hidden units"),
    "dqn.layers": Setting(2, "silence: as above, 2 hidden layers"),
    "predictor.hidden": Setting(128, "silence: as above, 128 hidden units"),
    "predictor.layers": Setting(2, "silence: as above, 2 hidden layers"),
    "predictor.relation_dim": Setting(64, "silence: the size of r_ij is not given; 64 (the DQN reads the same "
                                      "relations, dqn.encoder 'predictor')"),
    "buffers.prediction_capacity": Setting(2_500_000, 'paper: "the prediction buffer of size 2.5e+6" (Stationary '
                                           "State, Action Coverage; the figure of it is commented out of the "
                                           "source). The reproduction runs 200,000, never full below 75,000 "
                                           "interactions, and 2.5e6 beside it"),
    "buffers.actor_capacity": Setting(100_000, "silence: the actor buffer's size is not given; 100,000, split "
                                      "evenly over the focus objects"),
    "buffers.stratified": Setting(True, 'paper: "the actor replay buffer samples experiences of every object" '
                                  "(Deep Q Network)"),
    "dqn.refresh_reward": Setting(False, "paper: rewards are stored, not recomputed"),
    "dqn.epsilon": Setting(0.0, "paper: greedy argmax (Eq. argmaxa)"),
    "max_force": Setting(400.0, "paper: max force 400 N (Normalized Action Space)"),
}

# Our opt-in options for rollouts that hold (issue 10), each with the measurement that chose it. Not
# the default: the README's "Both options together" gives what they cost on Table 1 (6-object rows);
# their cost per interaction on 8 objects, about half the default's rate before the predictor's
# one-push table, is about the default's with it.
ROLLOUTS: dict[str, Setting] = {
    "predictor.prior_damping": Setting(True, "measured: pybullet's velocity damping in the free-flight prior; "
                                       "a lone sphere's 45 frames exact to 1e-8 m "
                                       "(docs/bench/transfer_ns_damping.json)"),
    "predictor.train_objects": Setting("all", "measured: every object's loss trains, not only the focus and "
                                       "relation objects'; with the damping, all three non-stationary rollout "
                                       "targets met at 10000 interactions "
                                       "(docs/bench/transfer_ns_damping_all_objects.json)"),
}

# Our opt-in options for zero-shot transfer to other object counts (issue 10), each with the measurement
# that chose it. Online they change what the agent explores (3 objects / 27 actions 1.14 of the default's
# interactions to full coverage over ten seeds, README "Transfer benchmark"), so their
# intended use is offline: `train_offline --preset transfer` on the default agent's recording (or
# `experiment --fit-offline transfer`), where Table 1 stays the default's.
TRANSFER: dict[str, Setting] = {
    "predictor.reach": Setting(0.23, "measured: no relation between spheres more than 0.23 m apart (less what "
                               "they cover in a frame), so the sums over relations do not grow with the object "
                               "count; fitted offline "
                               "on the default agent's play, worst zero-shot pair 1.86x of the in-distribution "
                               "error (docs/bench/transfer_offline_pair.json)"),
    "predictor.frame": Setting("pair", "measured: each relation in its pair's own frame (translation and rotation "
                               "about gravity invariant); with the reach, as above "
                               "(docs/bench/transfer_offline_pair.json)"),
}

PRESETS: dict[str, dict[str, Setting]] = {"paper": PAPER, "rollouts": ROLLOUTS, "transfer": TRANSFER}

# The ROS graph runs the actor and the predictor in separate processes, so it cannot read the
# predictor's encoder at every step: there, the preset keeps the DQN's own encoder.
GRAPH_EXCEPTIONS: dict[str, dict[str, Any]] = {"paper": {"dqn.encoder": "own"}}


def preset_overrides(name: str, graph: bool = False) -> dict[str, Any]:
    """The dotted AgentConfig overrides of preset `name` ('' or 'none': no overrides); with `graph`,
    the values the ROS graph can run (GRAPH_EXCEPTIONS)."""
    if name in ("", "none"):
        return {}
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; known: none, {', '.join(PRESETS)}")
    out = {key: s.value for key, s in PRESETS[name].items()}
    if graph:
        out.update(GRAPH_EXCEPTIONS.get(name, {}))
    return out
