"""See it live: a real WebSocket client on the foxglove node of a short experiment run, the
run's TensorBoard scalars, and the committed Foxglove layout and RViz config.

The client is a plain `websockets` client speaking the Foxglove WebSocket protocol as
foxglove-sdk 0.30 serves it (subprotocol foxglove.sdk.v1; it refuses the older name
foxglove.websocket.v1): JSON advertise/subscribe, binary message data frames (opcode
0x01, subscription id u32 LE, log time u64 LE, payload).
"""
import asyncio
import importlib
import json
import socket
import struct
import subprocess
import time

import pytest
import yaml

pytest.importorskip("rclpy")
websockets = pytest.importorskip("websockets")

from intuphys_agent.recording import message_definition, read_messages  # noqa: E402

from rosutil import ROOT, executable  # noqa: E402

CONFIG = ROOT / "ros_ws" / "src" / "intuphys_agent" / "config"
GRAPH_TOPICS = {"/scene_state", "/force_command", "/transition", "/prediction_loss", "/intrinsic_reward",
                "/agent_status", "/markers", "/clock", "/diagnostics"}
WATCHED = ["/agent_status", "/markers"]
INTERACTIONS = 150


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def watch(url: str, deadline: float):
    """Connect (retrying until the server is up), subscribe to WATCHED, collect until the server goes away."""
    while True:
        try:
            ws = await websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.2)
    channels, received = {}, []
    async with ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        try:
            while time.monotonic() < deadline:
                frame = await asyncio.wait_for(ws.recv(), max(0.1, deadline - time.monotonic()))
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "advertise":
                        fresh = [c for c in msg["channels"] if c["topic"] in WATCHED]
                        channels.update({c["id"]: c for c in msg["channels"]})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": c["id"], "channelId": c["id"]} for c in fresh]}))
                elif frame[0] == 0x01:
                    sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                    received.append((channels[sub_id]["topic"], log_time, bytes(frame[13:])))
        except websockets.ConnectionClosed:
            pass  # the runner stopped the foxglove node: the run is over
    return channels, received


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("live")
    port = free_port()
    params = tmp / "params.yaml"
    params.write_text(yaml.safe_dump({"foxglove": {"ros__parameters": {"port": port}}}))
    log = tmp / "experiment.log"
    cmd = [str(executable("intuphys_agent", "experiment")), "--runs-dir", str(tmp / "runs"), "--quiet",
           "--foxglove", "--params", str(params), "--max-interactions", str(INTERACTIONS),
           "--no-stop-at-full-coverage", "--timeout", "180"]
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, text=True)
        try:
            channels, received = asyncio.run(watch(f"ws://127.0.0.1:{port}", time.monotonic() + 200))
            assert proc.wait(60) == 0, log.read_text()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    (run_dir,) = (tmp / "runs").iterdir()
    return {"run_dir": run_dir, "output": log.read_text(), "port": port, "channels": channels, "received": received}


@pytest.mark.slow
def test_the_run_prints_the_foxglove_address(live):
    assert f"Foxglove: ws://127.0.0.1:{live['port']}" in live["output"]


@pytest.mark.slow
def test_every_graph_topic_is_advertised_with_the_recorders_schema(live):
    channels = live["channels"].values()
    assert {c["topic"] for c in channels} == GRAPH_TOPICS
    for c in channels:
        assert c["encoding"] == "cdr" and c["schemaEncoding"] == "ros2msg", c["topic"]
        assert c["schema"] == message_definition(c["schemaName"]), c["topic"]


@pytest.mark.slow
def test_the_client_gets_what_the_recorder_recorded(live):
    from rclpy.serialization import deserialize_message

    by_topic = {t: [(stamp, data) for topic, stamp, data in live["received"] if topic == t] for t in WATCHED}
    assert len(by_topic["/agent_status"]) >= INTERACTIONS // 2, "the client saw too few agent_status"
    assert by_topic["/markers"], "no markers: the latched scene never reached a late subscriber"
    recorded = {t: {m.data for m in read_messages(live["run_dir"] / "recording", topics=[t])} for t in WATCHED}
    types = {c["topic"]: c["schemaName"] for c in live["channels"].values()}
    for topic, msgs in by_topic.items():
        cls = get_message(types[topic])
        for stamp, data in msgs:
            assert stamp > 0
            assert data in recorded[topic], f"a {topic} payload the recorder never wrote"
            deserialize_message(data, cls)
    status = [deserialize_message(d, get_message(types["/agent_status"])) for _, d in by_topic["/agent_status"]]
    counts = [s.interactions for s in status]
    assert counts == sorted(set(counts)) and counts[-1] == INTERACTIONS


def get_message(type_name):
    """The message class a schemaName names (pkg/msg/Name), as a client would look it up."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def scalars(log_dir):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(log_dir), size_guidance={"scalars": 0})
    acc.Reload()
    return {tag: [e.step for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


@pytest.mark.slow
def test_the_run_folder_has_tensorboard_scalars(live):
    from rclpy.serialization import deserialize_message

    from intuphys_msgs.msg import AgentStatus

    tb = live["run_dir"] / "tensorboard"
    steps = scalars(tb)
    status = [deserialize_message(m.data, AgentStatus).interactions
              for m in read_messages(live["run_dir"] / "recording", topics=["/agent_status"])]
    for tag in ("coverage/action_coverage", "coverage/triples_tried", "loss/mean_prediction", "reward/mean",
                "reward/intrinsic"):
        assert steps[tag] == status, tag  # one point per agent_status the runner received
    ids = list(range(1, INTERACTIONS + 1))  # interaction id + 1: the count, as agent_status counts
    for tag in ("loss/prediction", "error/position", "error/velocity"):
        assert steps[tag][:INTERACTIONS] == ids, tag
    assert steps["speed/interactions_per_s"] and steps["speed/interactions_per_s"][-1] <= INTERACTIONS
    dqn = scalars(tb / "actor")["dqn/loss"]
    assert dqn and dqn == sorted(set(dqn)) and dqn[-1] == INTERACTIONS


# -- the committed layout and RViz config -------------------------------------------------------
def layout_topics(node):
    """Every topic a Foxglove layout names (in topic or topicPath-like fields)."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "topics" and isinstance(value, dict):  # the 3D panel: {topic: settings}
                yield from value
            if isinstance(value, str) and key in ("topic", "topicPath", "value") and value.startswith("/"):
                yield value.split(".", 1)[0].split("{", 1)[0]
            else:
                yield from layout_topics(value)
    elif isinstance(node, list):
        for item in node:
            yield from layout_topics(item)


def test_the_foxglove_layout_names_only_graph_topics():
    layout = json.loads((CONFIG / "foxglove_layout.json").read_text())
    topics = set(layout_topics(layout["configById"]))
    assert {"/markers", "/agent_status", "/scene_state"} <= topics <= GRAPH_TOPICS
    paths = {s["value"] for cfg in layout["configById"].values() for s in cfg.get("paths", [])}
    assert {"/agent_status.action_coverage", "/agent_status.mean_loss", "/agent_status.mean_reward"} <= paths
    (three_d,) = [cfg for key, cfg in layout["configById"].items() if key.startswith("3D!")]
    assert three_d["followTf"] == "world" and three_d["topics"]["/markers"]["visible"] is True


def test_the_rviz_config_shows_the_markers_in_the_world_frame():
    rviz = yaml.safe_load((CONFIG / "intuphys.rviz").read_text())
    manager = rviz["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "world"
    displays = {d["Class"]: d for d in manager["Displays"]}
    assert "rviz_default_plugins/Grid" in displays
    markers = displays["rviz_default_plugins/MarkerArray"]["Topic"]
    assert markers["Value"] == "/markers" and markers["Value"] in GRAPH_TOPICS
    assert markers["Reliability Policy"] == "Reliable" and markers["Durability Policy"] == "Transient Local"
    named = {d["Topic"]["Value"] for d in manager["Displays"] if isinstance(d.get("Topic"), dict)}
    assert named <= GRAPH_TOPICS


def test_a_late_client_gets_the_current_latched_scene_at_once(ros, tmp_path):
    """The SDK keeps no history: without the node's resend, a client that subscribes after the
    last scene_state would see no scene until the next push (in a paused graph, never)."""
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message

    from intuphys_msgs.msg import SceneState
    from intuphys_sim.plumbing.qos import LATCHED

    from rosutil import Proc, spin_until

    port = free_port()
    fox = Proc("intuphys_agent", "foxglove", "-p", f"port:={port}", log_dir=tmp_path)
    node = Node("latched_publisher")
    try:
        pub = node.create_publisher(SceneState, "scene_state", LATCHED)
        spin_until(node, lambda: pub.get_subscription_count() > 0, 20, "the foxglove node's reader")
        msg = SceneState(interaction_id=7)
        pub.publish(msg)
        time.sleep(1.0)  # published and delivered well before any client subscribes

        async def first_scene():
            async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]) as ws:
                ids = {}
                while True:
                    frame = await asyncio.wait_for(ws.recv(), 2.0)
                    if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
                        ids = {c["topic"]: c["id"] for c in json.loads(frame)["channels"]}
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": 1, "channelId": ids["/scene_state"]}]}))
                    elif isinstance(frame, bytes) and frame[0] == 0x01:
                        return bytes(frame[13:])

        # Compared decoded: CDR alignment padding is not the same bytes from every serializer.
        assert deserialize_message(asyncio.run(first_scene()), SceneState) == msg
    finally:
        node.destroy_node()
        assert fox.stop() == 0, fox.output()


def test_with_two_environments_every_environment_has_its_channels(ros, tmp_path):
    """envs 2: the environment topics are served once per namespace (env0/, env1/), like the recorder
    records them; the agent's own topic stays one."""
    from rosutil import Proc

    port = free_port()
    fox = Proc("intuphys_agent", "foxglove", "-p", f"port:={port}", "-p", "envs:=2", log_dir=tmp_path)
    try:
        async def advertised():
            deadline = time.monotonic() + 30
            while True:
                try:
                    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]) as ws:
                        while True:
                            frame = await asyncio.wait_for(ws.recv(), 5.0)
                            if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
                                return {c["topic"] for c in json.loads(frame)["channels"]}
                except OSError:
                    if time.monotonic() > deadline:
                        raise
                    await asyncio.sleep(0.2)

        topics = asyncio.run(advertised())
        for name in ("scene_state", "markers", "transition"):
            assert {f"/env0/{name}", f"/env1/{name}"} <= topics and f"/{name}" not in topics, topics
        assert "/agent_status" in topics
    finally:
        assert fox.stop() == 0, fox.output()
