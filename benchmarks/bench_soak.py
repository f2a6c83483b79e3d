"""Soak: one long graph run with the memory of every node sampled; memory and rate must stay flat.

    make soak                                             # 20,000 interactions on eight_objects
    . scripts/env.sh && python benchmarks/bench_soak.py --max-interactions 300 --interval 1 --out /tmp/soak.json

It starts the installed `experiment` (--scene eight_objects --no-stop-at-full-coverage
--max-interactions N, with the recorder unless --no-record) on its own ROS_DOMAIN_ID with
localhost-only discovery. Every --interval seconds it reads VmRSS from /proc/<pid>/status
of each node process (the runner's children, named by the executable in their command
line, so a restarted node is followed to its new pid) and of the runner itself; the
interaction count comes from agent_status. It prints, per process, the RSS at 10, 50, 90
and 100 % of the run (100 %: the last sample before the cap, when the runner starts to stop
the graph) and the slope in MB per 1000 interactions (least squares over the samples from
10 % on: start-up excluded), and the interaction rate of each 10 % segment;
it writes the raw samples and that summary as JSON to --out.

What growth to expect: the replay buffers are allocated once (np.zeros) but the OS
commits their pages as they fill, about 4 (12 N + 3) + 4 bytes per transition in the
predictor (0.4 MB per 1000 interactions for 8 objects) and a little in the actor; the
runner keeps every agent_status and prediction_loss for its metrics.csv / losses.csv.
"""
import argparse
import datetime
import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

from common import commit_fields, machine

ROOT = pathlib.Path(__file__).resolve().parent.parent
# Before rclpy is imported: this process listens on the run's own domain, on this host only.
os.environ["ROS_DOMAIN_ID"] = str(200 + os.getpid() % 30)
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

FRACTIONS = (0.1, 0.5, 0.9, 1.0)


def node_processes(runner_pid: int) -> dict:
    """{name: pid} of the runner's children (the node executables lib/<pkg>/<name>)."""
    out = {}
    for d in pathlib.Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid != runner_pid:
                continue
            args = (d / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue  # gone meanwhile
        for a in args:
            parts = a.decode(errors="replace").split("/")
            if len(parts) >= 3 and parts[-3] == "lib":
                out[parts[-1]] = int(d.name)
                break
    return out


def rss_mb(pid: int):
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def at_fraction(samples, name, fraction, total):
    """RSS of `name` in the first sample at >= fraction of the run (100 %: the last one)."""
    alive = [s for s in samples if name in s["rss_mb"]]
    if not alive:
        return None
    if fraction >= 1.0:
        return alive[-1]["rss_mb"][name]
    return next((s["rss_mb"][name] for s in alive if s["interactions"] >= fraction * total), alive[-1]["rss_mb"][name])


def slope(samples, name, total):
    """MB per 1000 interactions, least squares over the samples from 10 % of the run on."""
    pts = [(s["interactions"], s["rss_mb"][name]) for s in samples
           if name in s["rss_mb"] and s["interactions"] >= 0.1 * total]
    if len(pts) < 2 or pts[-1][0] == pts[0][0]:
        return None
    mx = sum(x for x, _ in pts) / len(pts)
    my = sum(y for _, y in pts) / len(pts)
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    return 1000.0 * sum((x - mx) * (y - my) for x, y in pts) / sxx if sxx else None


def segment_rates(progress, total, segments=10):
    """Interactions per second of each 1/segments of the run, from (time, interactions) pairs."""
    def crossing(target):
        for (t0, n0), (t1, n1) in zip(progress, progress[1:]):
            if n0 < target <= n1:
                return t0 + (t1 - t0) * (target - n0) / max(1, n1 - n0)
        return None

    marks = [crossing(max(1, round(total * k / segments))) for k in range(segments + 1)]
    marks[0] = marks[0] if marks[0] is not None else (progress[0][0] if progress else None)
    rates = []
    for k in range(segments):
        a, b = marks[k], marks[k + 1]
        n = round(total * (k + 1) / segments) - max(1, round(total * k / segments))
        rates.append(round(n / (b - a), 2) if a is not None and b is not None and b > a else None)
    return rates


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-interactions", type=int, default=20000)
    ap.add_argument("--scene", default="eight_objects")
    ap.add_argument("--actions", default="27")
    ap.add_argument("--no-record", action="store_true", help="run without the recorder")
    ap.add_argument("--interval", type=float, default=5.0, help="seconds between samples [5]")
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "docs" / "bench" / "soak.json")
    ap.add_argument("--runs-dir", type=pathlib.Path, help="keep the run folder here (default: a temporary one)")
    ap.add_argument("--timeout", type=float, default=6 * 3600.0, help="give up after this many seconds")
    args = ap.parse_args()

    import rclpy

    from intuphys_msgs.msg import AgentStatus

    from common import executable

    with tempfile.TemporaryDirectory() as tmp:
        runs = args.runs_dir or pathlib.Path(tmp)
        runs.mkdir(parents=True, exist_ok=True)
        cmd = [str(executable("intuphys_agent", "experiment")), "--scene", args.scene, "--actions", args.actions,
               "--no-stop-at-full-coverage", "--max-interactions", str(args.max_interactions),
               "--runs-dir", str(runs), "--quiet"] + (["--no-record"] if args.no_record else [])
        rclpy.init()
        node = rclpy.create_node("soak_monitor")
        progress = []  # (seconds since start, interactions) of every agent_status
        t_start = time.monotonic()
        node.create_subscription(AgentStatus, "agent_status",
                                 lambda m: progress.append((time.monotonic() - t_start, m.interactions)), 100)
        runner = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        print(f"machine: {machine()}")
        print(f"soak: {args.scene}, {args.actions} actions, {args.max_interactions} interactions, "
              f"recorder {'off' if args.no_record else 'on'}; sampling every {args.interval} s", flush=True)
        samples = []
        try:
            while runner.poll() is None:
                end = time.monotonic() + args.interval
                while time.monotonic() < end and runner.poll() is None:
                    rclpy.spin_once(node, timeout_sec=min(0.2, max(0.0, end - time.monotonic())))
                procs = {"experiment": runner.pid, **node_processes(runner.pid)}
                rss = {name: r for name, pid in procs.items() if (r := rss_mb(pid)) is not None}
                n = progress[-1][1] if progress else 0
                samples.append({"t": round(time.monotonic() - t_start, 2), "interactions": n,
                                "rss_mb": {k: round(v, 2) for k, v in rss.items()}, "pids": procs})
                if rss:
                    print(f"  {samples[-1]['t']:8.1f} s  {n:6d} interactions  "
                          + "  ".join(f"{k} {v:.0f}" for k, v in sorted(rss.items())) + " MB", flush=True)
                if time.monotonic() - t_start > args.timeout:
                    runner.send_signal(signal.SIGINT)
                    break
        except KeyboardInterrupt:
            runner.send_signal(signal.SIGINT)
        out, _ = runner.communicate(timeout=120)
        node.destroy_node()
        rclpy.shutdown()
        run_dirs = [p for p in runs.iterdir() if p.is_dir()]
        experiment = json.loads((run_dirs[-1] / "summary.json").read_text()) if run_dirs else {}
    if runner.returncode != 0:
        print(out)
        sys.exit(f"bench_soak: the experiment exited with {runner.returncode}")

    total = max((n for _, n in progress), default=0)
    # The run's samples end with the last one before the cap: at the cap the runner stops the
    # nodes (they checkpoint, close and exit) and draws its plots, not what a soak measures.
    end = max((i for i, s in enumerate(samples) if s["interactions"] < total), default=len(samples) - 1)
    for i, s in enumerate(samples):
        s["phase"] = "run" if i <= end else "stop"
    run = samples[:end + 1]
    names = sorted({k for s in run for k in s["rss_mb"]}, key=lambda k: (k == "experiment", k))
    table = {name: {f"{int(f * 100)}%": at_fraction(run, name, f, total) for f in FRACTIONS} for name in names}
    slopes = {name: slope(run, name, total) for name in names}
    rates = segment_rates(progress, total)
    wall = progress[-1][0] - progress[0][0] if len(progress) > 1 else None
    print(f"\n{total} interactions in {wall:.0f} s of the loop ({(total - progress[0][1]) / wall:.1f} interactions/s); "
          f"outcome: {experiment.get('outcome')}" if wall else f"\n{total} interactions")
    print("RSS [MB] at 10/50/90/100 % of the run; slope [MB per 1000 interactions], from 10 % on")
    print(f"  {'process':12s}" + "".join(f"{k:>9s}" for k in ("10%", "50%", "90%", "100%")) + f"{'slope':>10s}")
    for name in names:
        row = "".join(f"{v:9.1f}" if v is not None else f"{'-':>9s}" for v in table[name].values())
        s = slopes[name]
        print(f"  {name:12s}{row}" + (f"{s:10.3f}" if s is not None else f"{'-':>10s}"))
    print("interactions/s per 10 % segment of the run:")
    print("  " + " ".join(f"{f'{10 * k}-{10 * k + 10}%':>8s}" for k in range(10)))
    print("  " + " ".join(f"{r:8.1f}" if r is not None else f"{'-':>8s}" for r in rates))

    result = {
        "benchmark": "bench_soak", "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "machine": machine(), **commit_fields(),
        "args": {k: str(v) if isinstance(v, pathlib.Path) else v for k, v in vars(args).items()},
        "interactions": total, "loop_seconds": round(wall, 1) if wall else None,
        "experiment_summary": experiment,
        "summary": {"rss_mb": table, "slope_mb_per_1000_interactions": slopes, "rate_per_10pct_segment": rates},
        "samples": samples,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
