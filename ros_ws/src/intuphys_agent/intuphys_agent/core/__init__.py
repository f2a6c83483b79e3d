"""ROS-free learning core of intuphys (never imports rclpy).

Parts: config (dataclasses), seeding, actions, features, networks, predictor,
dqn, motivator, buffers, coverage, baselines, agent (the closed loop), checkpoint, and
lockstep (the actor node's bookkeeping of what is in flight to each simulator).

The names below are imported on first use (PEP 562), so that a process which needs only the
torch-free parts (config, motivator: the motivator node) does not import torch, about 2.5 s of
CPU per process on the 2-vCPU test machines.
"""
import importlib

_EXPORTS = {
    "actions": ["Choice", "action_set", "normalized_actions"],
    "agent": ["Agent", "RunResult", "StepInfo", "run_loop", "run_loop_many"],
    "baselines": ["DQNSelector", "RandomSelector", "Selector", "SweepSelector", "UCB1Selector"],
    "buffers": ["ActorBuffer", "PredictionBuffer"],
    "config": ["AgentConfig", "BufferConfig", "DQNConfig", "ExperimentConfig", "MotivatorConfig", "PredictorConfig",
               "parse_overrides"],
    "coverage": ["Coverage", "coverage_of"],
    "dqn": ["ActorBatch", "DQNLearner", "logit_spread", "normalize_q", "q_loss", "stationary_target", "td_target"],
    "features": ["FeatureScales", "Featurizer", "PairIndex", "unique_states"],
    "motivator": ["Motivator"],
    "networks": ["GraphPhysicsNetwork", "ObjectQNetwork"],
    "predictor": ["LossInfo", "PredictionBatch", "Predictor", "as_batch"],
    "seeding": ["seed_everything", "set_torch_threads"],
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE)


def __getattr__(name):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
