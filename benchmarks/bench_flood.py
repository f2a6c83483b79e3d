"""A flood of bad force_commands into a running graph: does the loop go on, is every refusal counted?

    . scripts/env.sh && python benchmarks/bench_flood.py [--repeats 3] [--flood 10000] [--out docs/bench/flood.json]

The five nodes run as processes (three_objects, 27 actions); this process floods
force_command with commands that are wrong whatever the interaction id (no
object 9), as fast as one rclpy publisher sends (about 10,000 in 0.3-0.5 s here),
then waits. It reports the loop's interactions per second in the 5 s before, in
the 5 s from the flood's start, the refusals the simulator counted (its
/diagnostics) against the number sent, and the simulator's log lines. The issue
that asked for this measured, before the fix: 2 interactions during the flood,
1,116 of 10,000 refusals counted, one WARN line and one full state republished
per refusal.
"""
import argparse
import json
import os
import pathlib
import subprocess
import tempfile
import time

from common import machine

ROOT = pathlib.Path(__file__).resolve().parent.parent
# Before rclpy is imported (in main): this process listens on its own domain, on this host only.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ["ROS_DOMAIN_ID"] = str(101 + os.getpid() % 40)


def spin_for(rclpy, node, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)


def one_run(flood_n: int, tmp: pathlib.Path) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from intuphys_msgs.msg import AgentStatus, ForceCommand

    from common import executable

    runs = pathlib.Path(tempfile.mkdtemp(dir=tmp))
    exp = subprocess.Popen([str(executable("intuphys_agent", "experiment")), "--max-interactions", "100000",
                            "--no-stop-at-full-coverage", "--no-record", "--runs-dir", str(runs), "--quiet"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    node = rclpy.create_node("flooder")
    status, diag = [], {}
    node.create_subscription(AgentStatus, "agent_status", lambda m: status.append((time.monotonic(), m)), 100)
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: diag.update({s.name.split("/")[-1]: s for s in m.status}), 100)
    pub = node.create_publisher(ForceCommand, "force_command",
                                QoSProfile(depth=flood_n, reliability=ReliabilityPolicy.RELIABLE))
    try:
        deadline = time.monotonic() + 120
        while not (status and status[-1][1].interactions >= 30):
            if time.monotonic() > deadline or exp.poll() is not None:
                raise RuntimeError("the graph did not start")
            rclpy.spin_once(node, timeout_sec=0.05)
        spin_for(rclpy, node, 5.0)

        def count_between(t0, t1):
            inside = [m.interactions for t, m in status if t0 <= t < t1]
            return (max(inside) - min(inside)) if len(inside) > 1 else 0

        t_flood = time.monotonic()
        for k in range(flood_n):
            pub.publish(ForceCommand(interaction_id=k, focus=9, relation=1))
        sent_s = time.monotonic() - t_flood
        spin_for(rclpy, node, 5.0 - (time.monotonic() - t_flood))
        spin_for(rclpy, node, 3.0)  # the simulator works off its queue; diagnostics come each second
        sim = {kv.key: kv.value for kv in diag["simulator"].values}
        (run_dir,) = runs.iterdir()
        warn_lines = (run_dir / "logs" / "simulator.log").read_text().count("rejected force_command message")
        return {"flood": flood_n, "sent_seconds": sent_s,
                "rate_before": count_between(t_flood - 5.0, t_flood) / 5.0,
                "rate_during": count_between(t_flood, t_flood + 5.0) / 5.0,
                "counted": int(sim.get("rejected force_command [count]", 0)), "warn_lines": warn_lines}
    finally:
        node.destroy_node()
        exp.send_signal(2)
        exp.wait(60)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--flood", type=int, default=10_000)
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "docs" / "bench" / "flood.json")
    args = ap.parse_args()
    import rclpy

    rclpy.init()
    print(f"machine: {machine()}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            r = one_run(args.flood, pathlib.Path(tmp))
            rows.append(r)
            print(f"  {r['flood']} bad commands sent in {r['sent_seconds']:.2f} s: interactions/s "
                  f"{r['rate_before']:.1f} in the 5 s before, {r['rate_during']:.1f} in the 5 s from the flood; "
                  f"{r['counted']} refusals counted, {r['warn_lines']} log lines", flush=True)
    rclpy.shutdown()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"machine": machine(), "runs": rows}, indent=1))
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
