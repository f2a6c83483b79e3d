"""The actor's view of one environment among E (core.lockstep.Env): when its simulator counts as
stalled (dead?) so that the rounds go on without it, and the actor says so; and when a command the
simulator never takes is sent again (Pending). Pure bookkeeping on interaction ids and monotonic
times; no graph, no rclpy."""
from types import SimpleNamespace

import pytest

from intuphys_agent.core.lockstep import Env, Pending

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


def resend_ticks(pending, start, end, timeout, alive_at=()):
    """The watchdog's 1 s ticks from `start` to `end`: the times it resends `pending`'s command; at
    each time in `alive_at` the simulator publishes the state of that interaction again."""
    sent = []
    for now in range(start + 1, end + 1):
        if now in alive_at:
            pending.alive_again()
        if pending.resend_due(float(now), timeout):
            pending.mark_resent(float(now))
            sent.append(now)
    return sent


def test_a_command_that_stays_unanswered_is_resent_ever_more_rarely():
    p = Pending(7, None, None, None, None)
    p.sent = p.resent = 100.0
    sent = resend_ticks(p, 100, 400, 2.0)
    gaps = [b - a for a, b in zip([100] + sent, sent)]
    # 2, 4, 8, 16, then every 32 s (the watchdog ticks each second: each wait is passed at the tick after)
    assert gaps[:5] == [3, 5, 9, 17, 33] and set(gaps[4:]) == {33}, gaps
    assert len(sent) == 12  # every 2 s it was ~100 resends in these 300 s


def test_a_simulator_that_publishes_that_state_again_is_resent_to_at_once():
    """A restarted simulator (id_file) publishes the state it waits on: the back-off starts over, so
    it gets the command within command_timeout, not after the long wait a dead one had reached."""
    p = Pending(7, None, None, None, None)
    p.sent = p.resent = 100.0
    sent = resend_ticks(p, 100, 200, 2.0, alive_at={160})
    # at 160 the last resend (134) is more than 2 s old: sent at once, not at 167; then the waits grow again
    assert sent[:7] == [103, 108, 117, 134, 160, 165, 174], sent
