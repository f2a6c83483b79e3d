"""The pure checks behind every subscriber: the transition gate, the YAML rule, the rejection counters."""
import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from intuphys_sim.plumbing import validation as v
from intuphys_sim.plumbing.health import Rejections
from intuphys_sim.spec import OneOf, Range, Spec, coerce, validate

SCENE = v.SceneRef("three_objects", np.array([[0.0, 0, 0.075], [0.2, 0, 0.075], [0.4, 0, 0.075]]),
                   np.full(3, 0.075), np.ones(3))


def obj(k, radius=0.075):
    p = NS(x=float(SCENE.initial_position[k, 0]), y=0.0, z=0.075)
    return NS(id=k, position=p, velocity=NS(x=0.0, y=0.0, z=0.0), initial_position=p, radius=radius, mass=1.0)


def arrays(objects):
    from intuphys_sim.plumbing.conversions import arrays as real

    return real(objects)


def transition(k, n=3, radius=0.075, fx=10.0):
    objects = [obj(i, radius) for i in range(n)]
    cmd = NS(interaction_id=k, focus=0, relation=1, action=0, force=NS(x=fx, y=0.0, z=0.0))
    return NS(interaction_id=k, command=cmd, before=objects, after=objects)


def test_the_gate_takes_each_running_interaction_once_and_holds_what_runs_ahead_of_its_state():
    g = v.TransitionGate()
    assert g.offer(transition(0), arrays) == [] and g.holding == 1  # before any state: held
    g.on_state(SCENE, 0, 400.0)
    (msg, problem, b, a), = g.release(arrays)
    assert msg.interaction_id == 0 and problem is None and b["position"].shape == (3, 3)
    assert g.offer(transition(0), arrays)[0][1][0] == "stale interaction_id"  # once only
    # Its state still queued behind a flood: transition 3 is held, then taken when state 3 comes.
    assert g.offer(transition(3), arrays) == []
    g.on_state(SCENE, 3, 400.0)
    assert [(m.interaction_id, p) for m, p, _, _ in g.release(arrays)] == [(3, None)]
    assert g.offer(transition(1), arrays)[0][1][0] == "stale interaction_id"


@pytest.mark.parametrize("bad, reason", [(dict(n=0), "object count"), (dict(radius=0.3), "other scene"),
                                         (dict(fx=math.nan), "non-finite value"), (dict(fx=1e9), "out of range")])
def test_a_malformed_transition_is_refused_at_once_even_ahead_of_the_state(bad, reason):
    g = v.TransitionGate()
    g.on_state(SCENE, 5, 400.0)
    for k in (5, 10**15):
        (_, problem, _, _), = g.offer(transition(k, **bad), arrays)
        assert problem[0] == reason
    assert g.holding == 0


def test_far_future_ids_cannot_push_a_real_held_transition_out():
    g = v.TransitionGate()
    g.on_state(SCENE, 5, 400.0)
    assert g.offer(transition(6), arrays) == []  # real, its state not seen yet
    refused = [r for k in range(100) for r in g.offer(transition(10**15 + k), arrays)]
    assert len(refused) == 100 - (v.TransitionGate.HOLD - 1) and all(p[0] == "not running" for _, p, _, _ in refused)
    assert all(m.interaction_id >= 10**15 for m, _, _, _ in refused)
    g.on_state(SCENE, 6, 400.0)
    assert [(m.interaction_id, p) for m, p, _, _ in g.release(arrays)] == [(6, None)]


@pytest.mark.parametrize("value, default, want", [
    (75, "27", "75"), ("75", "27", "75"), (10, 400.0, 10.0), (3.0, 0, 3), (True, False, True),
    ("scene_state", ["a"], ["scene_state"]),
    # Quoted as YAML strings by a user who learned the YAML rule: the quotes are not part of the value.
    ("'75'", "27", "75"), ('"75"', "27", "75"), ("'six_objects'", "x", "six_objects"), ("''", "x", ""),
    (["'scene_state'", '"markers"'], ["a"], ["scene_state", "markers"]), ("'a'", ["x"], ["a"]),
    # Quotes inside a value, or only on one side, are the value's own.
    ("it's", "x", "it's"), ("'a", "x", "'a"), ("'a\"", "x", "'a\""),
])
def test_the_yaml_rule_gives_what_the_user_meant(value, default, want):
    got = coerce("p", value, default)
    assert got == want and type(got) is type(want)


@pytest.mark.parametrize("value, default, why", [
    (True, "27", "is not a string"), (1, False, "is not a bool"), ("loud", 1.0, "is not a number"),
    (2.5, 1, "is not an integer"), (True, 1.0, "is not a number"),
])
def test_the_yaml_rule_refuses_what_cannot_be_meant(value, default, why):
    with pytest.raises(ValueError, match=why):
        coerce("p", value, default)


def test_specs_check_ranges_and_choices_with_one_message():
    assert validate("gamma", 1, Spec(0.9, "", Range(0.0, 1.0))) == 1.0
    with pytest.raises(ValueError, match=r"gamma must be a finite number in \[0, 1\], got 1.5"):
        validate("gamma", 1.5, Spec(0.9, "", Range(0.0, 1.0)))
    with pytest.raises(ValueError, match="mode must be one of"):
        validate("mode", "bandit", Spec("stationary", "", OneOf(("stationary", "non_stationary"))))


def test_rejections_count_every_one_and_log_each_reason_once_a_second():
    now = [0.0]
    r = Rejections(clock=lambda: now[0])
    lines = [r.add("t", "bad focus", "f") for _ in range(1000)]
    assert r.counts[("t", "bad focus")] == 1000 and sum(x is not None for x in lines) == 1
    assert r.add("t", "bad relation", "x") is not None  # another reason is not throttled by the first
    now[0] = 1.5
    line = r.add("t", "bad focus", "f")
    assert "#1001" in line and "+999 more" in line
    assert r.total == 1002 and r.by_topic() == {"t": 1002}


def test_a_lasting_wait_is_said_in_the_log_then_every_period():
    from intuphys_sim.plumbing.health import WAIT_LOG_AFTER, WAIT_LOG_PERIOD, WaitLog

    now = [0.0]
    log = WaitLog(clock=lambda: now[0])
    said = []
    for t in range(0, 70):  # one status a second
        now[0] = float(t)
        said.append((t, log.seen("waiting for the simulator's scene_state" if t < 60 else "acting")))
    lines = [(t, line) for t, line in said if line]
    assert [t for t, _ in lines] == [WAIT_LOG_AFTER, WAIT_LOG_AFTER + WAIT_LOG_PERIOD]
    assert lines[0][1] == "waiting for the simulator's scene_state (for 5 s)"
    # A state that is not a wait, or a wait shorter than WAIT_LOG_AFTER, is never said.
    now[0] = 100.0
    assert log.seen("waiting for interaction 3") is None
    now[0] = 101.0
    assert log.seen("waiting for interaction 4") is None
