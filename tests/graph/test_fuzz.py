"""Any message on any topic: a sixth process publishes malformed messages on all five input topics
of a running graph. Every node stays alive, the run completes, every refusal is counted (the
/diagnostics counters add up to what was sent) and nothing learned is lost or reset.

Each malformed message is wrong in a way that does not depend on timing (a bad index, a NaN, an
object count no scene has, an id no interaction will reach, bytes that are no whole message...),
so every receiving node must refuse every one of them. Some are aimed at the interaction the actor
waits on (same id, same command), as an attacker who reads force_command would: a NaN reward for it
used to stall the loop for good, a -0.0 loss for it used to become a reward.
"""
import math
import time

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Point, Vector3  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402

from intuphys_msgs.msg import (  # noqa: E402
    AgentStatus,
    ForceCommand,
    IntrinsicReward,
    ObjectState,
    PredictionLoss,
    SceneState,
    Transition,
)
from intuphys_sim.plumbing.qos import INBOX, LATCHED_INBOX  # noqa: E402

from rosutil import Proc, spin_until  # noqa: E402

pytestmark = pytest.mark.slow  # the whole graph under 10,000 malformed messages

NAN, INF = float("nan"), float("inf")
FAR = 10**15  # an interaction id no run reaches
PER_TOPIC = 2100  # x 5 topics: >= 10,000 messages
ROUND = 100  # messages per topic between two pauses
ORDER = [("intuphys_agent", "recorder"), ("intuphys_sim", "simulator"), ("intuphys_agent", "predictor"),
         ("intuphys_agent", "motivator"), ("intuphys_agent", "actor")]
CAP = 200  # past the flood with room to spare (it ended near 65 interactions, on 2 vCPUs)


def objects(n, pos=0.0, radius=0.075, mass=1.0):
    return [ObjectState(id=k, position=Point(x=float(k), y=0.0, z=pos), velocity=Vector3(),
                        initial_position=Point(x=float(k), y=0.0, z=0.075), radius=radius, mass=mass)
            for k in range(n)]


def bad_commands(k, pending):
    i = k % 4
    f = ForceCommand(interaction_id=pending.interaction_id if pending else k, focus=0, relation=1)
    if i == 0:
        f.focus = 7  # no such object
    elif i == 1:
        f.relation = 0  # relation == focus
    elif i == 2:
        f.force = Vector3(x=NAN)
    else:
        f.force = Vector3(z=1e9)
    return f


def bad_transitions(k, pending):
    i = k % 5
    t = Transition(interaction_id=FAR + k, before=objects(3), after=objects(3))
    t.command.interaction_id = t.interaction_id
    t.command.relation = 1
    if i == 0:  # zero objects, for the interaction that runs: the predictor used to exit
        t.before, t.after = [], []
        if pending:
            t.interaction_id = t.command.interaction_id = pending.interaction_id
    elif i == 1:  # other spheres, same id as the running one: the predictor used to start over
        t.before, t.after = objects(3, radius=0.3), objects(3, radius=0.3)
        if pending:
            t.interaction_id = t.command.interaction_id = pending.interaction_id
            t.command.focus, t.command.relation = pending.focus, pending.relation
    elif i == 2:
        t.after = objects(3, pos=NAN)
    elif i == 3:
        t.command.interaction_id = 0  # disagrees with its own interaction_id
    elif k % 2:  # no whole Transition at all: the readers take these raw (plumbing.cdr)
        return serialize_message(t)[:-9]
    return t


def bad_losses(k, pending):
    i = k % 4
    m = PredictionLoss(interaction_id=FAR + k, loss=1.0)
    if i == 0:
        m.loss = NAN
    elif i == 1:
        m.loss = -INF
    elif i == 2 and pending:  # -0.0 for the interaction that runs, its very command
        m.interaction_id, m.focus, m.relation, m.action = (pending.interaction_id, pending.focus,
                                                           pending.relation, pending.action)
        m.loss = -0.0
    elif i == 3:
        m.loss = 1e300  # finite, but for no interaction the graph runs (held, then refused)
    else:
        m.loss = -1.0
    return m


def bad_rewards(k, pending):
    i = k % 3
    r = IntrinsicReward(interaction_id=FAR + k, reward=0.5, loss=1.0, upper_bound=1.0)
    if i == 0 and pending:  # NaN for the id and command the actor waits on: it used to stall for good
        r.interaction_id, r.focus, r.relation, r.action = (pending.interaction_id, pending.focus,
                                                           pending.relation, pending.action)
        r.reward = NAN
    elif i == 1:
        r.reward = 2.0
    return r


def bad_states(k, pending):
    i = k % 5
    s = SceneState(interaction_id=FAR, scene="three_objects", mode="stationary", max_force=400.0,
                   objects=objects(3))
    if i == 0:
        s.objects = []
    elif i == 1:
        s.objects = objects(3, pos=INF)
    elif i == 2:
        s.mode = "bandit"
    elif i == 3:
        s.max_force = -1.0
    elif k % 2:
        s.objects = objects(65)  # more spheres than any scene may have
    else:  # bytes that end inside the objects: taken raw, no whole SceneState
        return serialize_message(s)[:-40]
    return s


TOPICS = {"force_command": (ForceCommand, bad_commands), "transition": (Transition, bad_transitions),
          "prediction_loss": (PredictionLoss, bad_losses), "intrinsic_reward": (IntrinsicReward, bad_rewards),
          "scene_state": (SceneState, bad_states)}
RECEIVERS = {"force_command": ["simulator"], "transition": ["predictor", "motivator"],
             "prediction_loss": ["motivator"], "intrinsic_reward": ["actor"],
             "scene_state": ["actor", "predictor", "motivator"]}


def spin_for(node, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)


def values(status):
    return {kv.key: kv.value for kv in status.values}


def test_ten_thousand_malformed_messages_crash_stall_and_reset_nothing(ros, tmp_path):
    from rclpy.node import Node

    params = tmp_path / "params.yaml"
    ckpt = str(tmp_path / "ckpt")
    # The readers' gates, as experiment sets them (a publisher holds its stream until every reader has
    # matched it): without them a reward sent before the actor had matched the motivator was lost, the
    # actor went on without it after reward_timeout, and the predictor had learned one transition more
    # than the actor counted (CI, 2026-12-24). The fuzzer reads force_command and agent_status too.
    params.write_text(yaml.safe_dump({
        "simulator": {"ros__parameters": {"transition_readers": 3}},  # predictor, motivator, recorder
        "actor": {"ros__parameters": {"checkpoint_dir": ckpt, "max_interactions": CAP, "stop_at_full_coverage": False,
                                      "command_readers": 3, "status_readers": 2}},  # (simulator,) recorder, fuzzer
        "predictor": {"ros__parameters": {"checkpoint_dir": ckpt, "loss_readers": 2}},  # motivator, recorder
        "motivator": {"ros__parameters": {"checkpoint_dir": ckpt, "reward_readers": 2}},  # actor, recorder
        "recorder": {"ros__parameters": {"output": str(tmp_path / "bag")}},
    }))
    procs = {name: Proc(pkg, name, "--params-file", str(params), log_dir=tmp_path) for pkg, name in ORDER}
    node = Node("fuzzer")
    diag, status, pending = {}, [], []
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: diag.update({s.name.split("/")[-1]: s for s in m.status}), 100)
    node.create_subscription(AgentStatus, "agent_status", status.append, 100)
    node.create_subscription(ForceCommand, "force_command", pending.append, 1000)
    # Keep-all writers: a keep-last writer drops a sample its readers have not acknowledged once its
    # depth is exceeded, so a receiving node that stalls (measured: the predictor SIGSTOPped for 10 s
    # mid-flood, depth 1000) never gets 499 of them and could not count them. The nodes' readers keep
    # all too, and the writers take the same profiles (reliable, keep all; scene_state also latched):
    # nothing sent is lost, only delayed, and every message must be counted.
    pubs = {t: node.create_publisher(cls, t, LATCHED_INBOX if t == "scene_state" else INBOX)
            for t, (cls, _) in TOPICS.items()}
    try:
        spin_until(node, lambda: status and status[-1].interactions >= 20, 90, "the graph's first interactions")
        before = status[-1].interactions
        sent = dict.fromkeys(TOPICS, 0)
        t0 = time.monotonic()
        for start in range(0, PER_TOPIC, ROUND):
            for k in range(start, start + ROUND):
                real = [c for c in pending[-1:] if c.focus < 3 and c.relation < 3 and c.relation != c.focus
                        and max(abs(c.force.x), abs(c.force.y), abs(c.force.z)) <= 400]
                for topic, (_, make) in TOPICS.items():
                    pubs[topic].publish(make(k, real[0] if real else None))
                    sent[topic] += 1
            spin_for(node, 0.3)
        flood_s = time.monotonic() - t0
        during = status[-1].interactions - before
        assert sum(sent.values()) >= 10_000
        for name, p in procs.items():
            assert p.alive(), f"{name} died:\n{p.output()[-2000:]}"
        spin_until(node, lambda: status[-1].interactions >= CAP, 120, f"the run to reach its cap of {CAP}")
        spin_for(node, 2.5)  # two more /diagnostics periods after the last message
        print(f"\nfuzz: {sum(sent.values())} messages in {flood_s:.1f} s; {during} interactions meanwhile")
        # Every node reports on /diagnostics; the recorder refuses nothing (it keeps the evidence).
        assert set(diag) == {"simulator", "predictor", "motivator", "actor", "recorder"}, set(diag)
        assert int(values(diag["recorder"])["recorded /transition [count]"]) >= sent["transition"]
        for topic, receivers in RECEIVERS.items():
            for name in receivers:
                got = int(values(diag[name]).get(f"rejected {topic} [count]", "0"))
                print(f"  {name:9s} {topic:16s} refused {got} of {sent[topic]}")
                if name == "motivator" and topic == "prediction_loss":
                    got += int(values(diag[name])["losses held [count]"])  # still waiting for a transition
                if topic == "transition":
                    got += int(values(diag[name])["transitions held [count]"])  # still waiting for a state
                if name == "simulator":
                    # A command the actor sent again (it logs each) is refused as stale if the first
                    # one was only late, not lost.
                    resent = procs["actor"].output().count("sending it again")
                    assert sent[topic] <= got <= sent[topic] + resent, (name, topic, values(diag[name]))
                else:
                    assert got == sent[topic], (name, topic, values(diag[name]))
        for name, p in procs.items():
            assert p.alive(), f"{name} died:\n{p.output()[-2000:]}"
        # Nothing learned was lost or reset: one scene all along, every interaction learned once,
        # U as the real losses made it (a 1e300 would have become U).
        pred, mot = values(diag["predictor"]), values(diag["motivator"])
        assert procs["predictor"].output().count("predictor for scene") == 1
        assert procs["actor"].output().count("actor for 3 spheres") == 1
        assert int(pred["transitions learned"]) == status[-1].interactions == CAP
        assert math.isfinite(float(mot["upper bound U"])) and float(mot["upper bound U"]) < 1e3
        assert during > 0, "the loop went on during the flood"
    finally:
        node.destroy_node()
        for name in ("actor", "motivator", "predictor", "simulator", "recorder"):
            procs[name].stop()
    # What the actor learned from holds only real rewards (a NaN or 2.0 taken would be in its buffer
    # and its Q): its checkpoint, written on the way out.
    import numpy as np
    import torch

    from intuphys_agent.core.roles import ActorRole

    actor = ActorRole.load(tmp_path / "ckpt" / "actor.pt")
    buf = actor.buffer
    rewards = np.concatenate([buf.reward[o, :buf.sizes[o]] for o in range(len(buf.sizes))])
    assert len(rewards) == CAP and np.all(np.isfinite(rewards)) and rewards.min() >= 0 and rewards.max() <= 1
    assert all(torch.isfinite(p).all() for p in actor.learner.net.parameters())
