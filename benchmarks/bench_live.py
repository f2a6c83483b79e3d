#!/usr/bin/env python3
"""Does watching live slow the loop? Interactions/s of the experiment runner without the
foxglove node, with it and no client, and with it and a client subscribed to every topic,
interleaved (A B C A B C ...) so that drift of the machine hits all three alike.

    . scripts/env.sh && python benchmarks/bench_live.py [--repeats 3] [--interactions 300]

Each run is `experiment --max-interactions N --no-stop-at-full-coverage` (recorder on); the
figure is its summary.json interactions_per_second (first to last agent_status, startup
excluded). Prints median and spread (min..max) per case; writes docs/bench/live.json.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import pathlib
import platform
import socket
import statistics
import subprocess
import tempfile
import threading
import time

import yaml

ROOT = pathlib.Path(__file__).resolve().parent.parent
EXE = ROOT / "ros_ws" / "install" / "intuphys_agent" / "lib" / "intuphys_agent" / "experiment"
CASES = ["no foxglove", "foxglove, no client", "foxglove + client"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def client(port: int, stop: threading.Event, counts: dict) -> None:
    """A Foxglove WebSocket client on every channel, counting the frames it gets, until `stop`."""
    import websockets

    async def run():
        while not stop.is_set():
            try:
                ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                                              max_size=None)
                break
            except OSError:
                await asyncio.sleep(0.2)
        else:
            return
        async with ws:
            while not stop.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.5)
                except asyncio.TimeoutError:
                    continue
                except websockets.ConnectionClosed:
                    return
                if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c["id"], "channelId": c["id"]} for c in json.loads(frame)["channels"]]}))
                elif isinstance(frame, bytes):
                    counts["frames"] = counts.get("frames", 0) + 1

    asyncio.run(run())


def one_run(case: str, n: int, tmp: pathlib.Path) -> dict:
    port = free_port()
    params = tmp / f"params-{port}.yaml"
    params.write_text(yaml.safe_dump({"foxglove": {"ros__parameters": {"port": port}}}))
    cmd = [str(EXE), "--runs-dir", str(tmp / "runs"), "--quiet", "--max-interactions", str(n),
           "--no-stop-at-full-coverage", "--params", str(params), "--timeout", "600"]
    if case != "no foxglove":
        cmd.append("--foxglove")
    stop, counts = threading.Event(), {}
    watcher = threading.Thread(target=client, args=(port, stop, counts)) if case == "foxglove + client" else None
    if watcher:
        watcher.start()
    out = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ})
    stop.set()
    if watcher:
        watcher.join(10)
    if out.returncode != 0:
        raise RuntimeError(f"{case}: experiment failed\n{out.stdout}\n{out.stderr}")
    run_dir = max((tmp / "runs").iterdir(), key=lambda p: p.stat().st_mtime)
    summary = json.loads((run_dir / "summary.json").read_text())
    return {"interactions_per_s": summary["interactions_per_second"], "client_frames": counts.get("frames")}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--interactions", type=int, default=300)
    ap.add_argument("--json", type=pathlib.Path, default=ROOT / "docs" / "bench" / "live.json")
    args = ap.parse_args(argv)
    runs = {c: [] for c in CASES}
    with tempfile.TemporaryDirectory(prefix="bench_live-") as tmp:
        for r in range(args.repeats):
            for case in CASES:
                res = one_run(case, args.interactions, pathlib.Path(tmp))
                runs[case].append(res)
                print(f"repeat {r + 1} {case:22s} {res['interactions_per_s']:7.2f} interactions/s"
                      + (f" (client got {res['client_frames']} frames)" if res["client_frames"] else ""), flush=True)
    result = {"machine": f"{platform.node()}: {os.cpu_count()} CPUs, {platform.processor() or platform.machine()}, "
                         f"Python {platform.python_version()}",
              "interactions": args.interactions, "repeats": args.repeats, "when": time.strftime("%Y-%m-%d %H:%M"),
              "cases": {}}
    for case, rs in runs.items():
        v = [x["interactions_per_s"] for x in rs]
        result["cases"][case] = {"median": statistics.median(v), "min": min(v), "max": max(v), "runs": rs}
        print(f"{case:22s} median {statistics.median(v):7.2f} interactions/s (spread {min(v):.2f}..{max(v):.2f})")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=1) + "\n")
    return result


if __name__ == "__main__":
    main()
