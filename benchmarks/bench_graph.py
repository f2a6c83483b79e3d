"""The ROS graph against the no-ROS loop, per node and per message.

    make bench      # or: . scripts/env.sh && python benchmarks/bench_graph.py [--envs 1,2,4,8] [--repeats 3]

For each number of environments E, the graph (the installed `experiment`: simulators, predictor,
motivator, actor, recorder and the runner, each its own process; recorder on unless --no-record)
and the no-ROS loop (core.agent.run_loop_many over E pybullet Worlds, one process) run the same agent
(the defaults, the scene and action set given, exploring: --no-stop-at-full-coverage) for the same
number of interactions, interleaved, so drifts of the shared host hit both alike.

- interactions/s: of the steady part, from the interaction at 20 % of the run to the one at 90 %
  (start-up and the end excluded), watched on agent_status by this process;
- per node: its CPU over that same window (utime + stime from /proc), as % of one core and as
  milliseconds per interaction;
- per topic: the messages per interaction and their mean size in the recording.
Median (min..max) over the repeats, and every measurement in the artefact (docs/bench/graph_envs.json).
"""
import argparse
import json
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

from common import machine, summary, write_json

ROOT = pathlib.Path(__file__).resolve().parent.parent
WINDOW = (0.2, 0.9)  # the steady part of a run, as fractions of its interactions
HZ = os.sysconf("SC_CLK_TCK")


def children(pid: int) -> dict[int, str]:
    """{pid: node name} of the processes the runner started (its children), named by their command line."""
    out = {}
    for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmd = (stat.parent / "cmdline").read_bytes().decode(errors="replace").split("\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid != pid:
            continue
        exe = next((c.rsplit("/", 1)[-1] for c in cmd if "/lib/intuphys_" in c), None)
        ns = next((c.split(":=/")[1] for c in cmd if c.startswith("__ns:=/")), "")
        if exe:
            out[int(stat.parent.name)] = f"{ns}/{exe}" if ns else exe
    return out


def cpu_seconds(pid: int) -> float:
    try:
        fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / HZ


def snapshot(runner: int) -> dict[str, float]:
    procs = {runner: "runner", **children(runner)}
    return {name: cpu_seconds(pid) for pid, name in procs.items()}


def graph_run(args, envs: int, domain: int) -> dict:
    """One graph run; the steady rate, the CPU of each node over the window, the recording's topics."""
    import rclpy
    from rclpy.node import Node

    from intuphys_msgs.msg import AgentStatus
    from intuphys_sim.plumbing.qos import STREAM

    n = args.interactions
    marks = [int(f * n) for f in WINDOW]
    runs = pathlib.Path(tempfile.mkdtemp(dir=args.tmp))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    exe = ROOT / "ros_ws" / "install" / "intuphys_agent" / "lib" / "intuphys_agent" / "experiment"
    cmd = [str(exe), "--scene", args.scene, "--actions", args.actions, "--envs", str(envs), "--max-interactions",
           str(n), "--no-stop-at-full-coverage", "--runs-dir", str(runs), "--quiet"]
    cmd += ["--no-record"] if args.no_record else []
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    rclpy.init()
    node = Node("bench_graph_watch")
    seen = []  # (monotonic time, interactions, {node: cpu s}) at each mark
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)

    def on_status(m):
        if len(seen) < len(marks) and m.interactions >= marks[len(seen)]:
            seen.append((time.monotonic(), m.interactions, snapshot(proc.pid)))

    node.create_subscription(AgentStatus, "agent_status", on_status, STREAM)
    try:
        while proc.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.2)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    assert proc.returncode == 0 and len(seen) == 2, (proc.returncode, seen)
    (t0, i0, c0), (t1, i1, c1) = seen
    done = i1 - i0
    cpu = {name: {"core_percent": 100 * (c1[name] - c0[name]) / (t1 - t0),
                  "ms_per_interaction": 1e3 * (c1[name] - c0[name]) / done}
           for name in c1 if name in c0}
    (run_dir,) = runs.iterdir()
    out = {"interactions_per_s": done / (t1 - t0), "window": [i0, i1], "cpu": cpu,
           "summary_rate": json.loads((run_dir / "summary.json").read_text())["interactions_per_second"]}
    if not args.no_record:
        out["topics"] = topics(run_dir / "recording", n)
    return out


def topics(recording: pathlib.Path, n: int) -> dict:
    """{topic: {per_interaction, mean_bytes}} of a recording, the E environments' topics summed by name."""
    from intuphys_agent.recording import read_messages

    count, size = {}, {}
    for m in read_messages(recording):
        name = re.sub(r"^/env\d+/", "/env*/", m.topic)
        count[name] = count.get(name, 0) + 1
        size[name] = size.get(name, 0) + len(m.data)
    return {t: {"per_interaction": count[t] / n, "mean_bytes": size[t] / count[t]} for t in sorted(count)}


def loop_run(args, envs: int) -> dict:
    """The no-ROS loop in a child process (this one stays idle): its steady rate over the same window."""
    out = subprocess.run([sys.executable, __file__, "--loop-child", str(envs), "--scene", args.scene,
                          "--actions", args.actions, "--interactions", str(args.interactions)],
                         check=True, capture_output=True, text=True, timeout=3600).stdout
    return json.loads(out.strip().splitlines()[-1])


def loop_child(args, envs: int) -> None:
    from intuphys_agent.core.agent import Agent, run_loop_many
    from intuphys_agent.core.config import AgentConfig
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World

    worlds = [World(load_scene(args.scene)) for _ in range(envs)]
    w = worlds[0]
    agent = Agent(AgentConfig(action_set=args.actions), w.initial_position, w.radii, w.masses)
    n = args.interactions
    marks = [int(f * n) for f in WINDOW]
    run_loop_many(worlds, agent, marks[0], stop_at_full_coverage=False)
    t0, i0, c0 = time.perf_counter(), agent.interactions, time.process_time()
    run_loop_many(worlds, agent, marks[1], stop_at_full_coverage=False)
    t1, i1, c1 = time.perf_counter(), agent.interactions, time.process_time()
    print(json.dumps({"interactions_per_s": (i1 - i0) / (t1 - t0), "core_percent": 100 * (c1 - c0) / (t1 - t0),
                      "ms_per_interaction": 1e3 * (c1 - c0) / (i1 - i0)}))


def median(values):
    return statistics.median(values) if values else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="eight_objects")
    ap.add_argument("--actions", default="75")
    ap.add_argument("--envs", default="1,2,4,8", help="numbers of environments, comma-separated [1,2,4,8]")
    ap.add_argument("--interactions", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-record", action="store_true", help="the graph without its recorder")
    ap.add_argument("--loop-child", type=int, metavar="E", help=argparse.SUPPRESS)
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "graph_envs.json"),
                    help="raw measurements to this file [docs/bench/graph_envs.json]; '' for none")
    args = ap.parse_args()
    if args.loop_child:
        return loop_child(args, args.loop_child)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print(f"machine: {machine()}")
    print(f"{args.scene}, {args.actions} actions, {args.interactions} interactions (steady window "
          f"{WINDOW[0]:.0%}..{WINDOW[1]:.0%}), {'no recorder' if args.no_record else 'recorder on'}; "
          f"interactions/s, median (min..max) of {args.repeats}")
    data = {"envs": {}}
    domain = 150 + os.getpid() % 50
    with tempfile.TemporaryDirectory() as tmp:
        args.tmp = tmp
        for e in [int(x) for x in args.envs.split(",")]:
            g, loop = [], []
            for _ in range(args.repeats):  # interleaved
                g.append(graph_run(args, e, domain))
                loop.append(loop_run(args, e))
            data["envs"][str(e)] = {"graph": g, "loop": loop}
            gr, lr = [x["interactions_per_s"] for x in g], [x["interactions_per_s"] for x in loop]
            ratio = sorted(a / b for a, b in zip(gr, lr))
            print(f"E = {e}: graph {summary(gr)}   loop {summary(lr)}   graph/loop {ratio[len(ratio) // 2]:.2f} "
                  f"({ratio[0]:.2f}..{ratio[-1]:.2f})", flush=True)
            names = sorted({n for x in g for n in x["cpu"]})
            for n in names:
                pct = [x["cpu"][n]["core_percent"] for x in g if n in x["cpu"]]
                ms = [x["cpu"][n]["ms_per_interaction"] for x in g if n in x["cpu"]]
                print(f"    {n:18s} {median(pct):6.1f} % of a core   {median(ms):6.2f} ms/interaction")
            total = [sum(v["core_percent"] for v in x["cpu"].values()) for x in g]
            print(f"    {'all nodes':18s} {median(total):6.1f} %   "
                  f"(the loop: {median([x['core_percent'] for x in loop]):.1f} %,"
                  f" {median([x['ms_per_interaction'] for x in loop]):.2f} ms/interaction)")
            if not args.no_record:
                for t, v in g[0]["topics"].items():
                    print(f"    {t:26s} {v['per_interaction']:5.2f} messages/interaction, {v['mean_bytes']:7.0f} bytes")
    if args.json:
        write_json(args.json, "bench_graph", args, data)


if __name__ == "__main__":
    main()
