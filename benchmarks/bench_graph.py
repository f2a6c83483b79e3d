"""End-to-end speed of the closed loop: the process graph, the composed graph, and no ROS at all.

    make bench      # or: . scripts/env.sh && python benchmarks/bench_graph.py [--repeats 3] [--interactions 300]

For each scene, the same agent (default AgentConfig, 27 actions, stationary,
seed 0) runs a fixed number of interactions three ways:
- process graph: `experiment` with simulator, predictor, motivator, actor and
  recorder as five processes (what `make run` and the launch file start);
- composed: the same node classes in one process on one executor (`--composed`);
- no ROS: core.agent.run_loop with the pybullet World, in this process.
Interactions per second are measured from the first to the last interaction
(start-up excluded). Variants run interleaved, so drifts of the shared host hit
all of them alike; median (min..max) of the repeats.
"""
import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "ros_ws" / "src" / "intuphys_sim"), str(ROOT / "ros_ws" / "src" / "intuphys_agent"),
                str(ROOT / "benchmarks"), str(ROOT / "tests")]
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from common import machine, summary, write_json  # noqa: E402

SCENES = ["three_objects", "six_objects", "eight_objects"]


def graph_rate(scene, n, composed, tmp):
    from rosutil import executable

    runs = pathlib.Path(tempfile.mkdtemp(dir=tmp))
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 50))
    cmd = [str(executable("intuphys_agent", "experiment")), "--scene", scene, "--max-interactions", str(n),
           "--no-stop-at-full-coverage", "--runs-dir", str(runs), "--quiet"] + (["--composed"] if composed else [])
    subprocess.run(cmd, check=True, capture_output=True, env=env, timeout=1800)
    (run_dir,) = runs.iterdir()
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["interactions"] == n, s
    return s["interactions_per_second"]


def noros_rate(scene, n):
    """The no-ROS loop in its own process, like the graph variants (this process stays idle, so
    nothing of it competes with the variant being measured)."""
    out = subprocess.run([sys.executable, __file__, "--noros-child", scene, str(n)], check=True,
                         capture_output=True, text=True, timeout=1800).stdout
    return float(out.strip().splitlines()[-1])


def noros_child(scene, n):
    from intuphys_agent.core.agent import Agent, run_loop
    from intuphys_agent.core.config import AgentConfig
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World

    world = World(load_scene(scene))
    agent = Agent(AgentConfig(scene=scene), world.initial_position, world.radii, world.masses)
    run_loop(world, agent, 1, stop_at_full_coverage=False)  # first step (lazy allocations) excluded
    t = time.perf_counter()
    run_loop(world, agent, n, stop_at_full_coverage=False)
    rate = (n - 1) / (time.perf_counter() - t)
    world.close()
    return rate


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--interactions", type=int, default=300)
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--noros-child", nargs=2, metavar=("SCENE", "N"), help=argparse.SUPPRESS)
    ap.add_argument("--json", default=str(pathlib.Path(__file__).resolve().parents[1] / "docs" / "bench" / "graph.json"),
                    help="raw measurements to this file [docs/bench/graph.json]; '' for none")
    args, _ = ap.parse_known_args()
    if args.noros_child:
        print(noros_child(args.noros_child[0], int(args.noros_child[1])))
        return
    print(f"machine: {machine()}")
    print(f"closed loop, {args.interactions} interactions, interactions/s median (min..max) of {args.repeats}")
    print(f"  {'scene':14s} {'process graph':>26s} {'composed':>26s} {'no ROS':>26s}   graph/noROS")
    data = {"interactions_per_s": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for scene in args.scenes.split(","):
            g, c, r = [], [], []
            for _ in range(args.repeats):  # interleaved
                g.append(graph_rate(scene, args.interactions, False, tmp))
                c.append(graph_rate(scene, args.interactions, True, tmp))
                r.append(noros_rate(scene, args.interactions))
            data["interactions_per_s"][scene] = {"process_graph": g, "composed": c, "no_ros": r}
            ratio = sorted(x / y for x, y in zip(g, r))
            print(f"  {scene:14s} {summary(g):>26s} {summary(c):>26s} {summary(r):>26s}   "
                  f"{ratio[len(ratio) // 2]:.2f} ({ratio[0]:.2f}..{ratio[-1]:.2f})", flush=True)
    if args.json:
        write_json(args.json, "bench_graph", args, data)


if __name__ == "__main__":
    main()
