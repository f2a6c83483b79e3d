"""Issue 14, the ROS graph: parameter files that apply in any namespace, E environments (one
simulator process per namespace /env0 .. /env{E-1}) for one learner, a dead simulator that does
not stop the others, and discovery through Fast DDS's Discovery Server on localhost only.

Everything runs on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on this test process's
ROS_DOMAIN_ID (conftest.py); the Discovery Server listens on 127.0.0.1.
"""
import json
import os
import pathlib
import signal
import socket
import subprocess
import sys
import time

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from intuphys_agent.recording import read_messages, topic_counts  # noqa: E402

from rosutil import ROOT, Proc, executable, publish_times, recorded, spin_until  # noqa: E402

ENV_TOPICS = ["scene_state", "force_command", "transition", "prediction_loss", "intrinsic_reward", "markers"]
# The topics of one environment as the graph has always named them (E = 1, no namespace).
E1_TOPICS = {
    "simulator": ({"/scene_state", "/transition", "/markers", "/clock", "/diagnostics", "/parameter_events"},
                  {"/force_command"}),
    "predictor": ({"/prediction_loss", "/diagnostics", "/parameter_events"}, {"/scene_state", "/transition"}),
    "motivator": ({"/intrinsic_reward", "/diagnostics", "/parameter_events"},
                  {"/scene_state", "/transition", "/prediction_loss"}),
    "actor": ({"/force_command", "/agent_status", "/diagnostics", "/parameter_events"},
              {"/scene_state", "/intrinsic_reward", "/diagnostics"}),
}


@pytest.fixture
def ros_here():
    """rclpy for one test (other tests of this module construct nodes with their own arguments)."""
    rclpy.init()
    yield
    rclpy.shutdown()


def node_class(name):
    from intuphys_agent.nodes.actor import ActorNode
    from intuphys_agent.nodes.motivator import MotivatorNode
    from intuphys_agent.nodes.predictor import PredictorNode
    from intuphys_agent.nodes.recorder import RecorderNode
    from intuphys_sim.nodes.simulator import SimulatorNode

    return {"simulator": SimulatorNode, "predictor": PredictorNode, "motivator": MotivatorNode, "actor": ActorNode,
            "recorder": RecorderNode}[name]


def construct(name, args):
    rclpy.init(args=["--ros-args", *args])
    try:
        return node_class(name)()
    except BaseException:
        rclpy.shutdown()
        raise


def destroy(node):
    node.destroy_node()
    rclpy.shutdown()


def topics_of(node):
    return {p.topic_name for p in node.publishers}, {s.topic_name for s in node.subscriptions}


# -- parameters under a namespace ------------------------------------------------------------
def test_a_wildcard_section_applies_under_a_namespace_and_a_bare_one_only_without(tmp_path):
    """rcl matches `simulator:` only for /simulator; `/**/simulator:` for /env0/simulator too."""
    wild, bare = tmp_path / "wild.yaml", tmp_path / "bare.yaml"
    wild.write_text(yaml.safe_dump({"/**/simulator": {"ros__parameters": {"scene": "six_objects"}}}))
    bare.write_text(yaml.safe_dump({"simulator": {"ros__parameters": {"scene": "six_objects"}}}))
    for ns, f, want in (("/env0", wild, "six_objects"), ("/env0", bare, "three_objects"), ("/", bare, "six_objects")):
        n = construct("simulator", ["-r", f"__ns:={ns}", "--params-file", str(f)])
        try:
            assert n.get_parameter("scene").value == want, (ns, f.name)
        finally:
            destroy(n)


def test_a_simulator_process_in_a_namespace_takes_its_section(ros_here, tmp_path):
    """The executable, started as the launch file and experiment start it: the shipped params file's
    /**/simulator section and a non-default scene reach /env0/simulator, in its own frame."""
    from rclpy.node import Node

    from intuphys_msgs.msg import SceneState
    from intuphys_sim.plumbing.qos import LATCHED

    shipped = ROOT / "ros_ws" / "src" / "intuphys_agent" / "config" / "intuphys.yaml"
    mine = tmp_path / "mine.yaml"
    mine.write_text(yaml.safe_dump({"/**/simulator": {"ros__parameters": {"scene": "six_objects",
                                                                           "max_force": 300.0}}}))
    sim = Proc("intuphys_sim", "simulator", "-r", "__ns:=/env0", "--params-file", str(shipped),
               "--params-file", str(mine), log_dir=tmp_path)
    node = Node("ns_probe")
    got = []
    node.create_subscription(SceneState, "/env0/scene_state", got.append, LATCHED)
    try:
        spin_until(node, lambda: got, 20, "/env0/scene_state")
    finally:
        node.destroy_node()
        sim.stop()
    assert (got[0].scene, len(got[0].objects), got[0].max_force) == ("six_objects", 6, 300.0)
    assert got[0].header.frame_id == "env0/world"


def test_the_experiments_per_environment_sections(tmp_path):
    """params.yaml of --envs 2: /** sections for all, then /env<k>/simulator (later wins): one /clock."""
    from intuphys_agent.experiment import node_params, parse_args

    params = node_params(parse_args(["--envs", "2", "--scene", "six_objects"]), tmp_path, tmp_path / "rec")
    assert all(k.startswith("/") for k in params)
    assert list(params)[-2:] == ["/env0/simulator", "/env1/simulator"]
    f = tmp_path / "params.yaml"
    f.write_text(yaml.safe_dump(params, sort_keys=False))
    for k, clock in ((0, True), (1, False)):
        n = construct("simulator", ["-r", f"__ns:=/env{k}", "--params-file", str(f)])
        try:
            assert n.get_parameter("scene").value == "six_objects"
            assert n.get_parameter("publish_clock").value is clock
            assert n.frame_id == f"env{k}/world" and (n.clock_pub is not None) is clock
            assert n.get_parameter("id_file").value == str(tmp_path / "state" / f"env{k}_simulator.id")  # its own
        finally:
            destroy(n)
    for name in ("actor", "predictor", "motivator"):
        assert params[f"/**/{name}"]["ros__parameters"]["envs"] == 2
    one = node_params(parse_args([]), tmp_path, tmp_path / "rec")
    assert "envs" not in one["/**/actor"]["ros__parameters"] and not any(k.startswith("/env") for k in one)


# -- topic names -----------------------------------------------------------------------------
def test_with_one_environment_the_topic_names_are_unchanged(tmp_path):
    for name, (pubs, subs) in E1_TOPICS.items():
        n = construct(name, [] if name != "actor" else ["-p", "envs:=1"])
        try:
            assert topics_of(n) == (pubs, subs), name
            if name == "simulator":
                assert n.frame_id == "world"
        finally:
            destroy(n)


@pytest.mark.parametrize("typed", ["2", "2.0"])
def test_with_two_environments_each_learner_serves_both_namespaces(typed):
    """`envs:=2` as a user types it (YAML: an int, or 2.0): one subscription per environment topic."""
    for name, (pubs, subs) in E1_TOPICS.items():
        if name == "simulator":
            continue
        n = construct(name, ["-p", f"envs:={typed}"])
        try:
            assert n.get_parameter("envs").value == 2
            per_env = lambda topics: {t for t in topics if t[1:] in ENV_TOPICS}  # noqa: E731
            want_pubs = {f"/env{k}{t}" for t in per_env(pubs) for k in (0, 1)} | (pubs - per_env(pubs))
            want_subs = {f"/env{k}{t}" for t in per_env(subs) for k in (0, 1)} | (subs - per_env(subs))
            assert topics_of(n) == (want_pubs, want_subs), name
        finally:
            destroy(n)


@pytest.mark.parametrize("bad", ["0", "65", "two", "true", "1.5"])
def test_a_bad_envs_value_is_refused_at_start(bad):
    """What `envs:=<bad>` gives the node (YAML) is refused by the check every node's declare() runs.
    (Not a node construction: a node whose __init__ raised stays alive in this process and would be
    seen by the discovery probes below.)"""
    from intuphys_sim.plumbing.envs import ENVS
    from intuphys_sim.spec import validate

    with pytest.raises(ValueError, match="envs"):
        validate("envs", yaml.safe_load(bad), ENVS)


def test_the_launch_file_with_envs():
    import launchshim

    launch_file = ROOT / "ros_ws" / "src" / "intuphys_agent" / "launch" / "intuphys.launch.py"
    one = launchshim.evaluate(launch_file)
    assert not any("__ns:=" in " ".join(p.cmd) for p in one.processes), "E = 1: no namespace"
    two = launchshim.evaluate(launch_file, ["envs:=2"])
    sims = [p for p in two.processes if p.executable == "simulator"]
    assert [p.node_name for p in sims] == ["/env0/simulator", "/env1/simulator"]
    for k, p in enumerate(sims):
        own = yaml.safe_load(pathlib.Path(p.params_files[-1]).read_text())[f"/env{k}/simulator"]["ros__parameters"]
        assert own["publish_clock"] is (k == 0)
    for p in two.processes:
        if p.executable != "simulator":
            assert p.node_name.count("/") == 1, "the learners stay in the root namespace"
            own = yaml.safe_load(pathlib.Path(p.params_files[-1]).read_text())["/**"]["ros__parameters"]
            assert own["envs"] == 2, p.executable
    with pytest.raises(RuntimeError, match="envs"):
        launchshim.evaluate(launch_file, ["envs:=two"])


# -- the graph with two environments ---------------------------------------------------------
def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


PROBE = """
import sys, time, rclpy
from rclpy.node import Node
rclpy.init()
node = Node(sys.argv[1])
expect = set(sys.argv[3:])  # stop early once all of these are seen (a slow start is no failure)
seen = lambda: {ns.rstrip('/') + '/' + n for n, ns in node.get_node_names_and_namespaces()}
end = time.monotonic() + float(sys.argv[2])
while time.monotonic() < end and not (expect and expect <= seen()):
    rclpy.spin_once(node, timeout_sec=0.1)
for _ in range(20):  # 2 s more: a peer that stops early must still be seen by the other
    rclpy.spin_once(node, timeout_sec=0.1)
print(sorted(seen()))
"""


def probe(name, env, seconds=5.0, expect=()):
    """A separate process that lists the nodes it discovers (started; .communicate() for the list)."""
    return subprocess.Popen([sys.executable, "-c", PROBE, name, str(seconds), *expect], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def nodes_seen(popen):
    out, _ = popen.communicate(timeout=60)
    return set(eval(out.strip().splitlines()[-1]))  # noqa: S307 - our own probe's printed list


def status_count(run_dir) -> int:
    """agent_status messages in the recording so far."""
    return recorded(run_dir).get("/agent_status", 0)

GRAPH_NODES = {"/actor", "/predictor", "/motivator", "/recorder", "/env0/simulator", "/env1/simulator"}
# Past full coverage with room: in the live graph the count depends on when rewards arrive (190 to 290
# on the Intel machine; 336 and once over 500 on the AMD one, 2026-12-22), and this file tests counting.
# `experiment --envs 2` without the kill, seeds 0-9 on the AMD machine: 174..397 (median 284), and with
# the DQN on autograd's gradient 180..419 (median 280): the written gradient did not make it slower.
CAP = 800
KILL_AFTER = 120  # interactions of both environments before env1's simulator is killed


@pytest.fixture(scope="module")
def run2(tmp_path_factory):
    """One 2-environment run (three objects) that tests it all, to keep the time down: every process
    joins through a Discovery Server on 127.0.0.1 (and only through it; separate probe processes look
    while it runs); then env1's simulator is killed (SIGKILL), and env0 alone makes the rest of the
    CAP interactions."""
    tmp = tmp_path_factory.mktemp("envs2")
    port = free_udp_port()
    server_log = open(tmp / "server.log", "wb")
    server = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "discovery_server.py"), "-i", "0",
                               "-l", "127.0.0.1", "-p", str(port)], stdout=server_log, stderr=subprocess.STDOUT,
                              start_new_session=True)
    client = {**os.environ, "ROS_DISCOVERY_SERVER": f"127.0.0.1:{port}"}
    plain = {k: v for k, v in os.environ.items() if k != "ROS_DISCOVERY_SERVER"}
    nowhere = {**os.environ, "ROS_DISCOVERY_SERVER": f"127.0.0.1:{free_udp_port()}"}  # no server there
    assert client["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    extra = tmp / "extra.yaml"
    extra.write_text(yaml.safe_dump({"/**/actor": {"ros__parameters": {"reward_timeout": 1.0}}}))
    cmd = [str(executable("intuphys_agent", "experiment")), "--runs-dir", str(tmp / "runs"), "--quiet",
           "--envs", "2", "--max-interactions", str(CAP), "--no-stop-at-full-coverage", "--params", str(extra)]
    run = subprocess.Popen(cmd, env=client, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    tag = str(os.getpid())  # unique names: other test processes on this host may share the domain id
    names = {k: f"probe_{k}_{tag}" for k in ("client", "plain_a", "plain_b", "nowhere_a", "nowhere_b")}
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and run.poll() is None:
            logs = list(tmp.glob("runs/*/logs/actor.log"))
            if logs and "actor for" in logs[0].read_text():
                break
            time.sleep(0.3)
        envs = {"client": client, "plain_a": plain, "plain_b": plain, "nowhere_a": nowhere, "nowhere_b": nowhere}
        expect = {"client": GRAPH_NODES, "plain_a": ["/" + names["plain_b"]], "plain_b": ["/" + names["plain_a"]]}
        probes = {k: probe(names[k], envs[k], 15.0 if k in expect else 4.0, expect.get(k, ())) for k in names}
        seen = {k: nodes_seen(p) for k, p in probes.items()}
        (run_dir,) = list((tmp / "runs").iterdir())
        # Enough rounds of two first (the recorder flushes every second): then kill env1.
        deadline = time.monotonic() + 60
        while status_count(run_dir) < KILL_AFTER and time.monotonic() < deadline and run.poll() is None:
            time.sleep(0.3)
        killed_at = status_count(run_dir)
        pids = subprocess.run(["pgrep", "-f", f"__ns:=/env1 --params-file {run_dir}"], capture_output=True,
                              text=True).stdout.split()
        assert len(pids) == 1, pids
        os.kill(int(pids[0]), signal.SIGKILL)
        out, _ = run.communicate(timeout=180)
    finally:
        if run.poll() is None:
            run.kill()
        os.killpg(server.pid, signal.SIGINT)
        server.wait(10)
        server_log.close()
    assert run.returncode == 0, out
    return run_dir, seen, names, killed_at, (tmp / "server.log").read_text()


@pytest.mark.slow
def test_two_environments_reach_full_coverage_counted_once(run2):
    from rclpy.serialization import deserialize_message

    from intuphys_msgs.msg import AgentStatus, ForceCommand

    run_dir, _, _, _, _ = run2
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["outcome"] == "interaction cap" and summary["envs"] == 2, summary
    counts = topic_counts(run_dir / "recording")
    for k in (0, 1):
        for t in ENV_TOPICS:
            assert counts.get(f"/env{k}/{t}", 0) > 20, (k, t, counts)
    assert not any(t in counts for t in ("/scene_state", "/transition", "/force_command")), "no root env topics"
    # One /clock: env0's, one per state it publishes (the first may come before the recorder
    # matched: /clock is volatile, scene_state latched); two sources would double it.
    assert counts["/env0/scene_state"] - 1 <= counts["/clock"] <= counts["/env0/scene_state"], counts
    status = [deserialize_message(m.data, AgentStatus) for m in read_messages(run_dir / "recording",
                                                                               topics=["/agent_status"])]
    commands = {k: [deserialize_message(m.data, ForceCommand) for m in read_messages(
        run_dir / "recording", topics=[f"/env{k}/force_command"])] for k in (0, 1)}
    # Coverage is the agent's: one count over both environments' interactions, each counted once.
    n = summary["interactions"]
    assert [s.interactions for s in status] == list(range(1, n + 1))
    learned = counts["/env0/intrinsic_reward"] + counts["/env1/intrinsic_reward"]
    lost = (run_dir / "logs" / "actor.log").read_text().count("going on without it")
    assert learned - lost <= n <= learned
    full_at = status[-1].full_coverage_at
    assert n == CAP and 3 * 2 * 27 <= full_at < CAP and status[-1].action_coverage == 1.0
    assert len({(c.focus, c.relation, c.action) for k in (0, 1) for c in commands[k]}) == 3 * 2 * 27
    # One act_many per round: the two commands of a round differ. A round's two commands are published
    # back to back (one callback), rounds tens of ms apart; their ids need not match (one environment
    # may have acted alone once, at the start), so rounds are found by the publish time. Only each
    # id's first command: the actor resends the one the killed simulator never took (after
    # command_timeout, then ever more rarely), from the watchdog whose step then acts for env0 (a CI
    # run paired such a resend of interaction 116 with env0's new command 149, 2 ms later, and it
    # happened to be the same push).
    sent = {k: publish_times(run_dir, f"/env{k}/force_command") for k in (0, 1)}
    first = {k: {} for k in (0, 1)}  # interaction id -> (publish time, command) of its first send
    for k in (0, 1):
        for t, c in zip(sent[k], commands[k]):
            first[k].setdefault(c.interaction_id, (t, c))
    # A round is an env0 and an env1 command next to each other in publish order (the actor publishes
    # them back to back in one call), well under a round's period apart: on a loaded machine that gap
    # grew from under 1 ms to several, so a fixed 5 ms window lost rounds that were there.
    sends = sorted((t, k, c) for k in (0, 1) for t, c in first[k].values())
    pairs, i = [], 0
    while i + 1 < len(sends):
        (t0, k0, c0), (t1, k1, c1) = sends[i], sends[i + 1]
        if k0 != k1 and t1 - t0 < 25e6:
            pairs.append(((c0.focus, c0.relation, c0.action), (c1.focus, c1.relation, c1.action)))
            i += 2
        else:
            i += 1
    assert len(pairs) >= 40, f"only {len(pairs)} rounds of two found"
    same = [a for a, b in pairs if a == b]
    assert not same, f"both environments got the same push in one round: {same[:5]}"
    frames = {k: {c.header.frame_id for c in commands[k]} for k in (0, 1)}
    assert frames == {0: {"env0/world"}, 1: {"env1/world"}}
    # Each simulator counts its own ids: the bag's metadata.yaml sums them up per namespace.
    import yaml

    from intuphys_agent.recording import IdSet, interaction_id
    meta = yaml.safe_load((run_dir / "recording" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for k in (0, 1):
        ids = IdSet()
        for m in read_messages(run_dir / "recording", topics=[f"/env{k}/transition"]):
            ids.add(interaction_id(m.data))
        assert len(ids) > 20 and meta["custom_data"][f"intuphys.transition_ids.env{k}"] == str(ids), meta["custom_data"]


@pytest.mark.slow
def test_train_offline_reads_every_environments_transitions(run2, capsys):
    """A recording of E = 2 has /env0/transition and /env1/transition, no /transition: train_offline
    (and experiment --fit-offline) trains on both, and says how many came from each."""
    from intuphys_agent import offline as tr

    run_dir = run2[0]
    counts = {t: sum(1 for _ in read_messages(run_dir / "recording", topics=[t]))
              for t in ("/env0/transition", "/env1/transition", "/transition")}
    assert counts["/transition"] == 0 and counts["/env0/transition"] > 20 and counts["/env1/transition"] > 20
    batch, scene, infos = tr.load_transitions([run_dir])
    assert len(batch.focus) == counts["/env0/transition"] + counts["/env1/transition"]
    assert infos[0]["topics"] == {t: n for t, n in counts.items() if n}
    assert len(scene["radii"]) == 3


@pytest.mark.slow
def test_the_graph_found_itself_through_the_server_only(run2):
    """Every process of the run was a client of the Discovery Server: a probe that joins the server
    sees the whole graph; two probes on the same domain and host without the server variable (simple
    discovery, LOCALHOST) see each other but neither the graph nor the client probe; and two clients
    of a port where no server runs never find each other, so what the clients found came through
    the server."""
    _, seen, names, _, server_log = run2
    n = {k: "/" + v for k, v in names.items()}
    assert GRAPH_NODES | {n["client"], "/experiment_monitor"} <= seen["client"], seen["client"]
    # Only names no other process can have: other tests on this host may share the domain id (and
    # a node of another test whose construction failed lives on in this pytest process: /actor).
    ours = {n["client"], "/env0/simulator", "/env1/simulator", "/experiment_monitor"}
    assert n["plain_b"] in seen["plain_a"] or n["plain_a"] in seen["plain_b"], seen  # simple discovery works ...
    for a in ("plain_a", "plain_b"):
        assert not (seen[a] & ours), (a, seen[a])  # ... and reaches no client of the server
    assert n["nowhere_b"] not in seen["nowhere_a"] and n["nowhere_a"] not in seen["nowhere_b"], seen
    assert "Server is running" in server_log and "127.0.0.1" in server_log


@pytest.mark.slow
def test_a_dead_simulator_does_not_stop_the_other(run2):
    """env1's simulator was SIGKILLed mid-run: the actor went on with env0 (after reward_timeout),
    the runner recorded the loss and ran on to the cap."""
    run_dir, _, _, killed_at, _ = run2
    summary = json.loads((run_dir / "summary.json").read_text())
    assert [x["node"] for x in summary["environments_lost"]] == ["env1/simulator"], summary
    assert summary["environments_lost"][0]["interactions"] >= killed_at >= KILL_AFTER
    assert "the other environments go on without it" in (run_dir / "logs" / "actor.log").read_text()
    counts = topic_counts(run_dir / "recording")
    assert counts["/env0/transition"] >= counts["/env1/transition"] + 30, counts
    assert summary["outcome"] == "interaction cap" and summary["interactions"] == CAP > killed_at + 30
    # The command the dead simulator never took is resent, each time after twice the wait before (the
    # publishers' own times; command_timeout 2 s, up to 16 x): not every 2 s for the rest of the run.
    # A simulator killed after publishing its transition has no command in flight, and nothing is resent.
    from rclpy.serialization import deserialize_message

    from intuphys_msgs.msg import ForceCommand

    ids = [deserialize_message(m.data, ForceCommand).interaction_id
           for m in read_messages(run_dir / "recording", topics=["/env1/force_command"])]
    times = publish_times(run_dir, "/env1/force_command")
    sends = [t / 1e9 for t, i in zip(times, ids) if i == ids[-1]]  # [s] the last id's first send, then resends
    gaps = [b - a for a, b in zip(sends, sends[1:])]
    assert all(gap > 2.0 * 2 ** min(k, 4) - 0.5 for k, gap in enumerate(gaps)), gaps
    waits = f"env1: the simulator still waits on interaction {ids[-1]}"
    resent = (run_dir / "logs" / "actor.log").read_text().count(waits)
    assert resent == len(gaps), (resent, gaps)
