"""The actor's view of one environment among E (actor_node.Env): when its simulator counts as
stalled (dead?) so that the rounds go on without it, and the actor says so. Pure bookkeeping on
interaction ids and monotonic times; no graph."""
from types import SimpleNamespace

import pytest

pytest.importorskip("rclpy")
from intuphys_agent.actor_node import Env, Pending  # noqa: E402

TIMEOUT = 1.0


def env_with(state_id, last_sent, pending_id=None, sent=100.0, idle_since=None):
    env = Env(1, 2)
    env.state = SimpleNamespace(interaction_id=state_id)
    env.last_sent = last_sent
    if pending_id is not None:
        env.pending = Pending(pending_id, None, None, None, None)
        env.pending.sent = sent
    env.idle_since = idle_since
    return env


@pytest.mark.parametrize("state_id, last_sent, pending_id, idle_since, now, stalled", [
    # A command in flight the simulator still waits on: stalled once reward_timeout has passed.
    (7, 7, 7, None, 100.5, False),
    (7, 7, 7, None, 101.5, True),
    # In flight but taken (the simulator moved on): the reward is late, which is the predictor's or
    # the motivator's business ("going on without it"), not a dead simulator.
    (8, 7, 7, None, 105.0, False),
    # Nothing in flight, learned at 100: the next state must follow (the simulator publishes it right
    # after the transition); none after the timeout is a simulator killed between the two.
    (7, 7, None, 100.0, 100.5, False),
    (7, 7, None, 100.0, 101.5, True),
    # The next state came: it waits for a command, nothing is wrong however long the actor takes.
    (8, 7, None, 100.0, 150.0, False),
    # Never acted on yet (no interaction learned): not stalled.
    (0, -1, None, None, 150.0, False),
])
def test_stalled(state_id, last_sent, pending_id, idle_since, now, stalled):
    why = env_with(state_id, last_sent, pending_id, idle_since=idle_since).stalled(now, TIMEOUT)
    assert (why is not None) is stalled, why
    if stalled:
        assert f"interaction {last_sent}" in why and f"{now - 100.0:.1f} s" in why


def test_a_silent_or_stateless_environment_is_not_reported_again():
    env = env_with(7, 7, None, idle_since=100.0)
    env.silent = True
    assert env.stalled(200.0, TIMEOUT) is None
    env = Env(0, 2)
    assert env.stalled(200.0, TIMEOUT) is None


def test_reset_forgets_the_idle_time():
    env = env_with(7, 7, None, idle_since=100.0)
    env.reset()
    env.state = SimpleNamespace(interaction_id=0)
    assert env.stalled(200.0, TIMEOUT) is None
