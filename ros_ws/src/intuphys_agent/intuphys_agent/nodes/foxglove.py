"""ROS 2 node `foxglove`: the graph's topics, live, over the Foxglove WebSocket protocol.

    ros2 run intuphys_agent foxglove               # then open ws://localhost:8765 in Foxglove

A thin adapter over the official Foxglove SDK (PyPI foxglove-sdk): its WebSocket
server on `host`:`port` (127.0.0.1:8765; never another interface unless asked),
one channel per topic with message encoding `cdr` and a `ros2msg` schema holding
the full definition, the very text the recorder writes (recording.message_definition).
Subscriptions are raw: each message's CDR bytes go to the clients as they came,
never deserialized, so the loop pays for one more reader and a copy, not a decode.
The reader QoS is the recorder's: the offer's reliability and durability, a deep
history. The latched topics (scene_state, markers) are read transient local, and
their last message is sent again to each client that subscribes later, so a
client sees the current scene at once (the SDK itself keeps no history).
With `envs` E > 1 each listed topic of one environment (intuphys_sim.plumbing.envs.ENV_TOPICS)
stands for its E copies `env<k>/<topic>`, as in the recorder: every environment's scene
is on its own channel, in its own frame.
"""
from __future__ import annotations

import importlib
import threading

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile

from intuphys_agent.nodes.common import run
from intuphys_agent.recording import message_definition
from intuphys_sim.plumbing import envs as environments
from intuphys_sim.plumbing.params import declare
from intuphys_sim.plumbing.qos import graph_topics
from intuphys_sim.spec import Range, Spec

TOPICS = list(graph_topics())
PARAMETERS = {
    "host": Spec("127.0.0.1", "interface the WebSocket server binds (0.0.0.0 exposes the graph to the network)"),
    "port": Spec(8765, "WebSocket port (0: any free port, logged at start)", Range(0, 65535, integer=True)),
    "topics": Spec(TOPICS, "topics to serve, relative ones resolved in the node's namespace"),
    "envs": environments.ENVS,
}
RESEND_PERIOD = 0.1  # [s] a late subscriber to a latched topic waits at most this for its current value


class _Listener:
    """Notes which latched channels a client just subscribed to (the SDK calls this on its own thread)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.subscribed: set[int] = set()

    def on_subscribe(self, client, channel) -> None:
        with self.lock:
            self.subscribed.add(channel.id)

    def take(self) -> set[int]:
        with self.lock:
            out, self.subscribed = self.subscribed, set()
        return out


class FoxgloveNode(Node):
    NODE_NAME = "foxglove"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        import foxglove

        p = declare(self, PARAMETERS)
        e = p["envs"]
        known = {self.resolve_topic_name(x): v for t, v in graph_topics().items() for x in environments.expand(e, t)}
        wanted = [self.resolve_topic_name(x) for t in p["topics"] for x in environments.expand(e, t)]
        unknown = [t for t in wanted if t not in known]
        if unknown:
            raise ValueError(f"topics {unknown} are not topics of the graph (known: {sorted(known)})")
        # A context of its own: two nodes in one process (tests, the composed graph) do not share channels.
        self.fox_context = foxglove.Context()
        self.listener = _Listener()
        self.channels, self.latched, self.last = {}, {}, {}
        for topic in wanted:
            type_name, offer = known[topic]
            schema = foxglove.Schema(name=type_name, encoding="ros2msg",
                                     data=message_definition(type_name).encode())
            channel = foxglove.Channel(topic, message_encoding="cdr", schema=schema, context=self.fox_context)
            self.channels[topic] = channel
            if offer.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                self.latched[channel.id()] = topic
            pkg, _, name = type_name.split("/")
            msg_class = getattr(importlib.import_module(f"{pkg}.msg"), name)
            # The recorder's reader: the offer's reliability and durability, a deep history, so a
            # burst is not dropped on this side of the server.
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(100, offer.depth),
                             reliability=offer.reliability, durability=offer.durability)
            self.create_subscription(msg_class, topic, lambda data, t=topic: self.on_message(t, data), qos, raw=True)
        self.latched_topics = set(self.latched.values())
        self.server = foxglove.start_server(name="intuphys", host=p["host"], port=p["port"],
                                            context=self.fox_context, server_listener=self.listener)
        self.address = f"ws://{p['host']}:{self.server.port}"
        self.create_timer(RESEND_PERIOD, self.resend_latched, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"Foxglove: {self.address} ({len(self.channels)} topics)")

    def on_message(self, topic: str, data: bytes) -> None:
        now = self.get_clock().now().nanoseconds
        if topic in self.latched_topics:
            self.last[topic] = (data, now)
        self.channels[topic].log(data, log_time=now)

    def resend_latched(self) -> None:
        for channel_id in self.listener.take():
            topic = self.latched.get(channel_id)
            if topic in self.last:
                data, stamp = self.last[topic]
                self.channels[topic].log(data, log_time=stamp)

    def destroy_node(self):
        self.server.stop()
        for channel in self.channels.values():
            channel.close()
        super().destroy_node()


def main(args=None):
    run(FoxgloveNode, args)


if __name__ == "__main__":
    main()
