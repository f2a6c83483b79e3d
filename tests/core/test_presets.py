"""Issue 12: the paper's method as a preset, field by field; the non-stationary target fix."""
import pathlib

import numpy as np
import pytest

from intuphys_agent.core import Agent, AgentConfig
from intuphys_agent.core.presets import GRAPH_EXCEPTIONS, PAPER, preset_overrides

ROOT = pathlib.Path(__file__).resolve().parents[2]

# The paper's values, transcribed here a second time from Choi & Yoon (2019), independently of
# core/presets.py: a change to any value there (or a field added or dropped) fails.
PAPER_AS_WRITTEN = {
    "dqn.normalize": "action",  # Eq. normQ: softmax over the |A| actions
    "dqn.scale_by_count": False,  # normalized Q in [0, 1]
    "motivator.phi": "identity",  # Experiment Setup
    "motivator.upper_bound": "fixed",  # U "infinity": fixed and large
    "motivator.fixed_value": 2.71e38,  # issue 41's rule: 3.196 (the smallest largest loss) / 2^-126
    "motivator.outlier_ratio": 0.0,
    "dqn.activation": "relu",  # silence
    "dqn.logit_penalty": 0.0,
    "dqn.updates_per_step": 1,  # silence
    "predictor.updates_per_step": 1,
    "dqn.include_latest": False,  # uniform sampling (Replay Buffers)
    "predictor.include_latest": False,
    "dqn.init_logit_std": 1.0,  # silence: framework default
    "dqn.grad_clip": 0.0,
    "dqn.untried_margin": 0.0,  # the argmax of Eq. argmaxa, no tie-break
    "predictor.grad_clip": 0.0,
    "dqn.encoder": "predictor",  # the DQN takes R_obj and s_obj (Deep Q Network)
    "predictor.train_loss": "paper",  # the norm formula
    "predictor.prior": "none",  # the decoders predict the whole change
    "predictor.frame": "world",  # the features in the scene's frame
    "predictor.reach": 0.0,  # every pair has a relation
    "predictor.contact": "none",  # the decoders take s_i and r_ij, no contact features
    "dqn.ns_target": "clipped",  # Eq. dqn
    "dqn.gamma": 0.9,  # silence (issue 41 names it)
    "dqn.batch_size": 1024,
    "predictor.batch_size": 1024,
    "dqn.lr": 1e-3,  # silences: learning rates and network sizes
    "predictor.lr": 1e-3,
    "dqn.hidden": 128,
    "dqn.layers": 2,
    "predictor.hidden": 128,
    "predictor.layers": 2,
    "predictor.relation_dim": 64,
    "buffers.prediction_capacity": 2_500_000,
    "buffers.actor_capacity": 100_000,  # silence
    "buffers.stratified": True,
    "dqn.refresh_reward": False,
    "dqn.epsilon": 0.0,
    "max_force": 400.0,
}


def flat(cfg) -> dict:
    out = {}

    def walk(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                walk(v, f"{prefix}{k}.")
            else:
                out[prefix + k] = v
    walk(cfg.to_dict())
    return out


def test_the_paper_preset_is_the_paper_field_by_field():
    got = preset_overrides("paper")
    assert got == PAPER_AS_WRITTEN
    assert {k: type(v) for k, v in got.items()} == {k: type(v) for k, v in PAPER_AS_WRITTEN.items()}
    cfg = flat(AgentConfig.from_dict(got))
    for key, value in PAPER_AS_WRITTEN.items():
        assert cfg[key] == value, key
    # every entry says where it comes from
    assert all(s.basis.split(":")[0] in ("paper", "contradiction", "silence") for s in PAPER.values())


@pytest.mark.parametrize("key", sorted(PAPER_AS_WRITTEN))
def test_a_changed_preset_value_is_caught(key, monkeypatch):
    """The comparison above fails for any one value changed (checked here for each)."""
    from intuphys_agent.core import presets

    old = presets.PAPER[key]
    new = {str: lambda v: v + "x", bool: lambda v: not v, int: lambda v: v + 1,
           float: lambda v: v * 1.5 + 0.5}[type(old.value)](old.value)  # * 1.5: 2.71e38 + 0.5 is 2.71e38
    monkeypatch.setitem(presets.PAPER, key, presets.Setting(new, old.basis))
    assert preset_overrides("paper") != PAPER_AS_WRITTEN


def test_the_papers_u_follows_its_rule_from_the_committed_loss_scale():
    """Issue 41: U = (the smallest largest loss of a run) / FLT_MIN, rounded down to three digits, from the
    artefact of benchmarks/bench_paper_u.py; every such run's largest reward is then a normal float32 (not read
    as 0 by the DQN), and the reproduction's copy of the value is the preset's."""
    import json
    import math

    from intuphys_agent.reproduction.study import PAPER_U

    art = json.loads((ROOT / "docs" / "bench" / "paper_u_rule.json").read_text())
    tiny = float(np.finfo(np.float32).tiny)
    lmax = min(r["max_loss"] for r in art["runs"])
    assert {(r["scene"], r["actions"]) for r in art["runs"]} == {(s, a) for s in ("three_objects", "six_objects",
                                                                  "eight_objects") for a in ("27", "75")}
    u = PAPER["motivator.fixed_value"].value
    exact = lmax / tiny
    e = math.floor(math.log10(exact)) - 2
    assert u == PAPER_U == float(math.floor(exact / 10 ** e) * 10 ** e)  # rounded down, to three digits
    assert np.float32(lmax / u) >= tiny  # the run with the smallest largest loss: one reward not read as 0
    assert np.float32(lmax / (lmax / tiny * 1.01)) < tiny  # 1 % more and it would be


def test_the_graph_variant_differs_only_in_its_named_exceptions():
    graph = preset_overrides("paper", graph=True)
    full = preset_overrides("paper")
    assert {k for k in full if graph[k] != full[k]} == set(GRAPH_EXCEPTIONS["paper"]) == {"dqn.encoder"}
    assert preset_overrides("none") == {}
    with pytest.raises(ValueError, match="unknown preset 'papr'; known: none, paper, rollouts, transfer"):
        preset_overrides("papr")


def test_the_committed_preset_files_are_generated_from_the_core():
    from intuphys_agent.nodes.parameters import preset_file_text

    folder = ROOT / "ros_ws" / "src" / "intuphys_agent" / "config" / "presets"
    for name in ("none", "paper", "rollouts", "transfer"):
        assert (folder / f"{name}.yaml").read_text() == preset_file_text(name), name


def test_the_paper_preset_runs_in_process_and_its_dqn_reads_the_predictors_encoder():
    from intuphys_agent.core import run_loop
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    cfg = AgentConfig.from_dict({**preset_overrides("paper"), "buffers.prediction_capacity": 5000, "seed": 1})
    world = World(load_scene("three_objects"), WorldConfig())
    try:
        agent = Agent(cfg, world.initial_position, world.radii, world.masses)
        net = agent.learner.net
        assert not hasattr(net, "encoder") and net._shared[0] is agent.predictor.net.encoder
        own = {id(p) for p in net.parameters()}
        assert not own & {id(p) for p in agent.predictor.net.encoder.parameters()}  # the DQN does not train it
        before = [p.detach().clone() for p in agent.predictor.net.encoder.parameters()]
        head = [p.detach().clone() for p in net.head.parameters()]
        run_loop(world, agent, 5)
        # the predictor trained its encoder, the DQN its head
        assert any(not np.array_equal(a, b.detach()) for a, b in zip(before, agent.predictor.net.encoder.parameters()))
        assert any(not np.array_equal(a, b.detach()) for a, b in zip(head, net.head.parameters()))
    finally:
        world.close()


def test_the_shared_encoder_is_refused_without_a_predictor():
    from intuphys_agent.core.roles import ActorRole

    cfg = AgentConfig.from_dict({"dqn.encoder": "predictor"})
    with pytest.raises(ValueError, match="needs the predictor's relation encoder in this process"):
        ActorRole(cfg, np.zeros((3, 3)), np.full(3, 0.05), np.ones(3))


def _ns_clipped_fraction(ns_target: str) -> tuple[int, int]:
    from intuphys_agent.core import run_loop
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    cfg = AgentConfig.from_dict({"mode": "non_stationary", "action_set": "9", "seed": 0, "dqn.ns_target": ns_target,
                                 "buffers.prediction_capacity": 5000})
    world = World(load_scene("three_objects"), WorldConfig(mode="non_stationary"))
    try:
        agent = Agent(cfg, world.initial_position, world.radii, world.masses)
        run_loop(world, agent, 40, stop_at_full_coverage=False)
        return agent.learner.clipped_targets, agent.learner.bootstrapped_targets
    finally:
        world.close()


def test_non_stationary_targets_are_not_clipped_to_one():
    """The fix's promise: no bootstrapped target is set to exactly 1 while R < 1 (the paper's min(1, .)
    set 93-98% of them to 1 in full runs, so R barely reached the DQN)."""
    clipped, boot = _ns_clipped_fraction("saturating")
    assert boot > 1000 and clipped == 0
    clipped, boot = _ns_clipped_fraction("clipped")
    assert boot > 1000 and clipped / boot > 0.5


def test_saturating_target_is_increasing_in_reward_and_below_one():
    from intuphys_agent.core.dqn import td_target

    r = np.linspace(0, 0.99, 50)
    for v in (0.0, 0.5, 1.0, 1.3):
        y = td_target(r, np.zeros(50, bool), np.full(50, v), 0.9, "saturating")
        assert np.all(np.diff(y) > 0) and np.all(y < 1) and np.all(y >= r - 1e-12)
    # small R and V': the paper's sum, to first order
    assert td_target([0.01], [False], [0.02], 0.9, "saturating")[0] == pytest.approx(0.01 + 0.9 * 0.02, abs=2e-4)
    assert td_target([0.3], [True], [1.0], 0.9, "saturating")[0] == 0.3  # a reset: R alone


def test_the_rollouts_preset_is_the_two_measured_options_and_reaches_only_the_predictor():
    """`rollouts`: prior_damping and train_objects: all (the README's "Both options together"), written
    here a second time; in the graph both are the predictor node's parameters."""
    from intuphys_agent.core.presets import PRESETS, ROLLOUTS
    from intuphys_agent.nodes.parameters import preset_params

    want = {"predictor.prior_damping": True, "predictor.train_objects": "all"}
    assert preset_overrides("rollouts") == preset_overrides("rollouts", graph=True) == want
    cfg = AgentConfig.from_dict(want).predictor
    assert cfg.prior_damping is True and cfg.train_objects == "all"
    default = AgentConfig().predictor
    assert default.prior_damping is False and default.train_objects == "focus_relation"  # opt-in
    assert all(s.basis.startswith("measured: ") and "docs/bench/" in s.basis for s in ROLLOUTS.values())
    for rel in {s.basis.split("(")[-1].rstrip(")") for s in ROLLOUTS.values()}:
        assert (ROOT / rel).is_file(), rel
    assert preset_params("rollouts") == {"predictor": want}
    assert set(PRESETS) == {"paper", "rollouts", "transfer"}


def test_the_transfer_preset_is_the_two_measured_options_and_reaches_only_the_predictor():
    """`transfer`: reach 0.23 and the pair frame (the README's `transfer_offline` block), written here a
    second time; both are the predictor node's parameters, and the default keeps neither."""
    from intuphys_agent.core.presets import TRANSFER
    from intuphys_agent.nodes.parameters import preset_params

    want = {"predictor.reach": 0.23, "predictor.frame": "pair"}
    assert preset_overrides("transfer") == preset_overrides("transfer", graph=True) == want
    cfg = AgentConfig.from_dict(want)
    assert cfg.predictor.reach == 0.23 and cfg.predictor.frame == "pair" and cfg.dqn.encoder == "own"
    default = AgentConfig().predictor
    assert default.reach == 0.0 and default.frame == "world"  # opt-in
    assert all(s.basis.startswith("measured: ") and "docs/bench/" in s.basis for s in TRANSFER.values())
    for rel in {s.basis.split("(")[-1].rstrip(")") for s in TRANSFER.values()}:
        assert (ROOT / rel).is_file(), rel
    assert preset_params("transfer") == {"predictor": want}
