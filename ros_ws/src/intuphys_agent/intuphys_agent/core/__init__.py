"""ROS-free learning core of intuphys (never imports rclpy).

Parts: config (dataclasses), seeding, actions, features, networks, predictor,
dqn, motivator, buffers, coverage, baselines, agent (the closed loop), checkpoint.
"""
from .actions import Choice, action_set, normalized_actions
from .agent import Agent, RunResult, StepInfo, run_loop, run_loop_many
from .baselines import DQNSelector, RandomSelector, Selector, SweepSelector, UCB1Selector
from .buffers import ActorBuffer, PredictionBuffer
from .config import (AgentConfig, BufferConfig, DQNConfig, ExperimentConfig, FeatureConfig, MotivatorConfig,
                     PredictorConfig)
from .coverage import Coverage, coverage_of
from .dqn import ActorBatch, DQNLearner, logit_spread, normalize_q, q_loss, stationary_target, td_target
from .features import Featurizer, PairIndex, unique_states
from .motivator import Motivator
from .networks import GraphPhysicsNetwork, ObjectQNetwork
from .predictor import LossInfo, PredictionBatch, Predictor, as_batch
from .seeding import seed_everything, set_torch_threads
