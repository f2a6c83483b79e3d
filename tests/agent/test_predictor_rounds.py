"""The predictor node with E > 1 environments evaluates the transitions that arrive together in one forward
pass, as the no-ROS loop's observe_many does, and still gives each its own loss, from the network before any
training on them; a training step never falls inside a pass."""
import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from intuphys_agent.nodes.predictor import PredictorNode  # noqa: E402
from intuphys_msgs.msg import ForceCommand, SceneState, Transition  # noqa: E402
from intuphys_sim.plumbing.conversions import object_states  # noqa: E402


@pytest.fixture
def node():
    rclpy.init(args=["--ros-args", "-p", "envs:=2"])
    n = PredictorNode()
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.shutdown()


def pushes(k: int):
    """k real pushes of the three-object scene (pybullet), as the predictor's verdicts and the samples."""
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    world = World(load_scene("three_objects"), WorldConfig())
    pos, radii, masses = world.initial_position, world.radii, world.masses
    out = []
    for i in range(k):
        force = np.array([60.0 * (i + 1), -40.0, 0.0])
        r = world.push(i % 3, force)
        msg = Transition(interaction_id=1, command=ForceCommand(interaction_id=1, focus=i % 3,
                                                                relation=(i + 1) % 3, action=i))
        msg.command.force.x, msg.command.force.y, msg.command.force.z = (float(f) for f in force)
        b = {"position": r.before_position, "velocity": r.before_velocity}
        a = {"position": r.after_position, "velocity": r.after_velocity}
        out.append(((msg, None, b, a), (r.before_position, r.before_velocity, r.after_position,
                                       r.after_velocity, i % 3, (i + 1) % 3, force)))
    world.close()
    return pos, radii, masses, out


def ready(node, pos, radii, masses, monkeypatch):
    state = SceneState(interaction_id=1, scene="three_objects", mode="stationary", max_force=400.0,
                       objects=object_states(pos, np.zeros_like(pos), pos, radii, masses))
    for env in node.envs:
        node.on_state(env, state)
    published, passes = [], []
    for env in node.envs:
        monkeypatch.setattr(env.pub, "publish", lambda m, k=env.k: published.append((k, m)))
    role = node.envs[0].role
    assert all(env.role is role for env in node.envs)  # one scene: one network for both environments
    evaluate, train = role.evaluate, role.train

    def counted(*sample):
        passes.append(np.asarray(sample[0]).shape)
        return evaluate(*sample)

    monkeypatch.setattr(role, "evaluate", counted)
    monkeypatch.setattr(role, "train", lambda latest=1: (passes.append(("train", latest)), train(latest))[1])
    return role, evaluate, published, passes


def test_a_rounds_transitions_share_one_pass_and_keep_their_own_losses(node, monkeypatch):
    pos, radii, masses, items = pushes(2)
    role, evaluate, published, passes = ready(node, pos, radii, masses, monkeypatch)
    one_by_one = [float(evaluate(*sample).loss[0]) for _, sample in items]  # the untrained network, each alone
    for env, (verdict, _) in zip(node.envs, items):
        node.take(env, verdict)
    assert not published and len(node.pending) == 2  # both wait for the executor's next wake-up
    node.flush()
    assert passes == [(2, 3, 3), ("train", 2)]  # one pass over both, then the round's one training step
    assert [k for k, _ in published] == [0, 1]
    np.testing.assert_allclose([m.loss for _, m in published], one_by_one, rtol=1e-5)
    assert role.interactions == 2 and not node.pending


def test_no_pass_spans_a_training_step(node, monkeypatch):
    """One transition of a round already stored: the next completes the round (training), so the one after
    it is evaluated by the trained network, in a pass of its own."""
    pos, radii, masses, items = pushes(3)
    role, evaluate, published, passes = ready(node, pos, radii, masses, monkeypatch)
    node.take(node.envs[0], items[0][0])
    node.flush()
    assert passes == [(3, 3)] and node.untrained == 1
    passes.clear()
    node.take(node.envs[1], items[1][0])
    node.take(node.envs[0], items[2][0])
    node.flush()
    assert passes == [(3, 3), ("train", 2), (3, 3)]
    assert [k for k, _ in published] == [0, 1, 0]
