"""ROS 2 node `recorder`: every topic of the graph into one rosbag2 directory (MCAP storage).

A thin adapter over intuphys_agent.recording.McapWriter. Subscriptions are raw (the CDR
bytes are written as they arrive, never deserialized) and are made once a listed topic
has a publisher: the QoS requested follows the publishers' offers (reliable if all
offer it, else best effort; transient local if all offer it, so the latched
scene_state and markers are recorded), and the offers go into the channel metadata,
as `ros2 bag record` does. Chunks are flushed when full and every `flush_period`, so
a SIGKILL loses at most that much. SIGINT or SIGTERM: the file is finalised (summary,
metadata.yaml), the counts per topic are logged, exit code 0.

Restarted with the `output` of a killed recorder, it continues that bag in the next
file (`<name>_<k>.mcap`, see recording.McapWriter.create_bag); on close, metadata.yaml
lists every file, and its custom_data names the transition ids no file holds (the
gap while no recorder ran). A finished bag is refused unless `append` is true.

With `envs` E > 1 each listed topic of one environment (intuphys_sim.plumbing.envs.ENV_TOPICS:
scene_state, transition, ...) is recorded in every namespace, `env0/scene_state` to
`env<E-1>/scene_state`; agent_status and /clock once. Each simulator counts its own
interaction ids, so metadata.yaml's transition-id summary (and its gap) is per namespace
(recording.transition_summary: `intuphys.transition_gap.env1`, ...).
"""
from __future__ import annotations

import importlib
import pathlib

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from intuphys_agent.recording import (
    CUSTOM_GAP,
    CUSTOM_IDS,
    McapWriter,
    interaction_id,
    new_bag_directory,
    qos_profile,
    transition_summary,
    type_hash,
)
from intuphys_sim.plumbing import envs as environments
from intuphys_sim.plumbing.health import NodeHealth
from intuphys_sim.plumbing.node_utils import quiet_events, run_nodes
from intuphys_sim.plumbing.params import declare
from intuphys_sim.plumbing.qos import graph_topics
from intuphys_sim.spec import OneOf, Range, Spec

GRAPH_TOPICS = ["scene_state", "force_command", "transition", "prediction_loss", "intrinsic_reward",
                "agent_status", "markers", "/clock"]


PARAMETERS = {
    "output": Spec("", "rosbag2 directory to create (holds <name>_0.mcap and metadata.yaml), or the bag a killed "
                       "recorder left, to continue in its next file; empty: a new runs/recording-<date>-<time>[-<n>]"),
    "append": Spec(False, "also continue a finished bag (one a recorder closed cleanly) in a new file of it; "
                          "false: refuse it, so that two recordings are never mixed by accident"),
    "topics": Spec(GRAPH_TOPICS, "topics to record, relative ones resolved in the node's namespace"),
    "chunk_size": Spec(256 * 1024, "bytes of messages per MCAP chunk; a full chunk is written and flushed",
                       Range(1, integer=True)),
    "flush_period": Spec(1.0, "also write the chunk in progress every this many seconds (0: only when full) [s]",
                         Range(0.0)),
    "discovery_period": Spec(0.5, "look for listed topics not yet recorded every this many seconds [s]",
                             Range(0.0, low_open=True)),
    "compression": Spec("zstd", "chunk compression: zstd, lz4 or none", OneOf(("zstd", "lz4", "none"))),
    "envs": environments.ENVS,
}


def _ns(duration) -> int:
    return int(duration.nanoseconds)


class RecorderNode(Node):
    def __init__(self):
        super().__init__("recorder")
        p = declare(self, PARAMETERS)
        if not p["topics"]:
            raise ValueError("topics must name at least one topic")
        E = p["envs"]
        self.wanted = [self.resolve_topic_name(x) for t in p["topics"] for x in environments.expand(E, t)]
        out = pathlib.Path(p["output"]) if p["output"] else new_bag_directory("runs")
        self.writer = McapWriter.create_bag(out, append=p["append"], chunk_size=p["chunk_size"],
                                            compression=p["compression"])
        if self.writer.previous:
            before = transition_summary(self.writer.previous)
            self.get_logger().warning(
                f"continuing the bag {out} in {self.writer.path.name}: "
                + "; ".join(self.writer.recovered or [f"{len(self.writer.previous)} finished file(s) kept"])
                + f"; transition ids recorded so far {before[CUSTOM_IDS] or 'none'}")
        self.subs = {}
        # It records what comes, as it comes (a rogue message too: the recording is the evidence), so
        # it refuses nothing; /diagnostics says what it wrote.
        # The interaction each environment's latest scene_state names, as the learners say theirs: the actor
        # waits for it too before it brings a simulator started again by hand up to date (nodes.actor), so
        # the recording misses none of the new simulator's first transitions.
        self.num_envs = E
        self.state_topics = {self.resolve_topic_name(environments.topic(E, k, "scene_state")): k for k in range(E)}
        self.state_ids: dict[int, int] = {}
        self.health = NodeHealth(self, lambda: ("OK", f"recording to {self.writer.path}", {
            **{f"recorded {t} [count]": n for t, n in self.writer.counts.items()},
            **{environments.state_key(E, k): i for k, i in sorted(self.state_ids.items())}}))
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # timers run even when /clock stands still
        self.create_timer(p["discovery_period"], self.discover, clock=steady)
        if p["flush_period"] > 0:
            self.create_timer(p["flush_period"], self.writer.flush, clock=steady)
        self.get_logger().info(f"recording {', '.join(self.wanted)} to {self.writer.path}")
        # The graph's own topics are subscribed at start, before any publisher exists, so not even the
        # first message of a node that starts right after the recorder is missed (waiting for
        # discovery would race the actor's first command).
        known = {self.resolve_topic_name(x): v for t, v in graph_topics().items() for x in environments.expand(E, t)}
        for topic in self.wanted:
            if topic in known:
                name, offer = known[topic]
                # Same reliability and durability as the offer, but keep all (as every input of the
                # graph, intuphys_sim.plumbing.qos.INBOX): a latched depth-1 reader would drop samples whenever
                # a burst (a flood of rogue messages on a topic, say) outruns this callback.
                qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=offer.reliability,
                                 durability=offer.durability)
                self.subscribe(topic, name, qos, [offer], type_hash=type_hash(name))
        self.discover()

    def discover(self) -> None:
        types = dict(self.get_topic_names_and_types())
        for topic in self.wanted:
            if topic in self.subs or topic not in types:
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue  # wait for a publisher: its offer decides the QoS
            offers = [i.qos_profile for i in pubs]
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=max([100] + [q.depth for q in offers]),
                reliability=(ReliabilityPolicy.RELIABLE if all(q.reliability == ReliabilityPolicy.RELIABLE
                             for q in offers) else ReliabilityPolicy.BEST_EFFORT),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if all(
                    q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers) else DurabilityPolicy.VOLATILE))
            self.subscribe(topic, types[topic][0], qos, offers, type_hash=str(pubs[0].topic_type_hash))

    def subscribe(self, topic, type_name, qos, offers, type_hash) -> None:
        pkg, _, name = type_name.split("/")
        msg_class = getattr(importlib.import_module(f"{pkg}.msg"), name)
        self.writer.add_topic(topic, type_name, [qos_profile(
            q.history.name.lower(), q.depth, q.reliability.name.lower(), q.durability.name.lower(),
            _ns(q.deadline), _ns(q.lifespan), q.liveliness.name.lower(), _ns(q.liveliness_lease_duration),
            q.avoid_ros_namespace_conventions) for q in offers], type_hash=type_hash)
        self.subs[topic] = self.create_subscription(
            msg_class, topic, lambda data, info, t=topic, n=type_name: self.on_message(t, n, data, info),
            qos, raw=True)
        quiet_events(self)  # created after start: out of the wait set too (node_utils.quiet_events)
        self.get_logger().info(f"recording {topic} ({type_name}, {qos.reliability.name.lower()}, "
                               f"{qos.durability.name.lower()})")

    def on_message(self, topic, type_name, data, info) -> None:
        self.health.rates.add("messages")
        now = self.get_clock().now().nanoseconds
        self.writer.write(topic, type_name, data, now, info.get("source_timestamp") or now)
        k = self.state_topics.get(topic)
        if k is not None:
            self.on_state_id(k, data)

    def on_state_id(self, k: int, data) -> None:
        try:
            state_id = interaction_id(data)
        except ValueError:
            return  # recorded all the same; it names no interaction
        restarted = state_id < self.state_ids.get(k, -1)
        self.state_ids[k] = state_id
        if restarted:
            self.health.publish_now()  # at once: the actor waits to hear it (see __init__)

    def destroy_node(self):
        w = self.writer
        w.close()
        counts = ", ".join(f"{t} {n}" for t, n in w.counts.items()) or "no messages"
        ids = transition_summary(w.bag())
        line = f"closed {w.path}: {counts}; transition ids {ids[CUSTOM_IDS] or 'none'}"
        if w.previous:
            line += (f" in the {len(w.previous) + 1} files of {w.path.parent}, missing "
                     f"{ids[CUSTOM_GAP] or 'none'} (metadata.yaml custom_data names them)")
        super().destroy_node()
        # After the node is gone: under SIGINT the context is already shut down, and a node's
        # logger would try its rosout publisher and fail; now the line goes to the console only.
        self.get_logger().info(line)


# The recorder is off the lockstep's path and its readers keep every sample: it takes what has arrived
# every POLL seconds instead of waking for each message (node_utils.run_nodes), the messages of several
# interactions at once.
POLL = 0.05


def main(args=None):
    run_nodes([RecorderNode], "recorder", args, errors=(FileExistsError,), poll=POLL)


if __name__ == "__main__":
    main()
