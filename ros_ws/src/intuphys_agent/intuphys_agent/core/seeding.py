"""Seeding and thread settings shared by every learner (no ROS)."""
from __future__ import annotations

import contextlib
import random

import numpy as np
import torch


def seed_everything(seed: int) -> np.random.Generator:
    """Seed Python's `random`, numpy's global RNG and torch; return a fresh numpy Generator.

    Library code takes its randomness from the returned Generator (passed in
    explicitly), so two runs with the same seed on the CPU make the same choices.
    """
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    random.seed(int(seed))
    np.random.seed(int(seed) % (2**32))
    torch.manual_seed(int(seed))
    return np.random.default_rng(int(seed))


TORCH_THREADS = 1
"""torch's intra-op threads for every step, acting and training. Acting at batch 1 is all overhead (two
threads made batch-1 inference 1.2-3.5x slower, shared/perf-facts.md), and in the ROS graph the predictor
and the actor train at the same time, one core each."""


def set_torch_threads(num_threads: int = TORCH_THREADS) -> None:
    """Set torch's intra-op threads (TORCH_THREADS unless told)."""
    if not isinstance(num_threads, int) or num_threads < 1:
        raise ValueError(f"num_threads must be an integer >= 1, got {num_threads!r}")
    if torch.get_num_threads() != num_threads:
        torch.set_num_threads(num_threads)


@contextlib.contextmanager
def denormals_flushed(on: bool = True):
    """Flush denormals to zero (torch.set_flush_denormal: the CPU's FTZ/DAZ) inside the block, in this
    thread only (the flag is per thread; a thread started inside the block inherits it), and restore
    torch's default (off) after it. Scoped, not set once: outside training, numpy's finfo would warn
    that the smallest subnormal is zero.

    Every training step runs in it (core.roles, offline training), as TensorFlow has it on the CPU by
    default: late in a long 8-object run the DQN's steps had grown 1.8x slower on denormals
    (docs/research/core-speed.md), and the paper preset's U (core.presets) counts on a reward below
    2^-126 being read as 0. `on=False` is IEEE gradual underflow, torch's default, for a study."""
    if not on:
        yield
        return
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)
