#!/usr/bin/env python3
"""What a predictor step beside it costs the DQN: one interaction's DQN steps (ActorRole.train) timed alone,
with the predictor's steps running in a thread of the same process (Agent train_overlap 'thread'), and with
them running in a forked process (train_overlap 'process'), the three interleaved call by call.

    python benchmarks/bench_overlap.py                      # 3 and 8 objects, 3 repeats (about 3 minutes)
    python benchmarks/bench_overlap.py --tiny --json ''     # seconds: the script runs

Both networks' steps are chains of small torch calls, each of which lets go of the GIL and takes it back; a
thread beside them competes for it on every call, a process does not. The predictor trains without pause
beside the timed steps (the worst case: in a run it trains only while the DQN's steps of its round run), on
a copy of the agent's state, so the DQN's batches and weights are the same in the three settings.
Medians in ms, one torch thread per process.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import signal
import statistics
import sys
import threading
import time

import bench_envs
from common import machine, write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

CASES = [("three_objects", "27"), ("eight_objects", "75")]


def one(scene: str, actions: str, warm: int, calls: int, overrides: dict) -> dict:
    import multiprocessing

    import torch

    from intuphys_agent.core import Agent, AgentConfig, run_loop_many
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    torch.set_num_threads(1)
    cfg = AgentConfig.from_dict({"scene": scene, "action_set": actions, "seed": 0, **overrides})
    world = World(load_scene(scene), WorldConfig(mode="stationary", max_force=cfg.max_force))
    agent = Agent(cfg, world.initial_position, world.radii, world.masses)
    run_loop_many([world], agent, warm, False, None)  # buffers and weights from a real run
    world.close()
    actor, pred = agent.actor_role, agent.predictor_role
    batches = pred.sample_batches(1)
    t0 = time.perf_counter()
    pred.train_batches(batches)
    pred_ms = (time.perf_counter() - t0) * 1e3

    stop = threading.Event()

    def train_forever():
        while not stop.is_set():
            pred.train_batches(batches)

    def timed() -> float:
        t = time.perf_counter()
        actor.train(None, 1)  # dqn.updates_per_step steps: one interaction's
        return (time.perf_counter() - t) * 1e3

    times = {"alone": [], "thread": [], "process": []}
    # The process: forked once (a fork per call would time the fork), training until killed, and stopped
    # (SIGSTOP) but while one timed call runs beside it, so the three settings interleave call by call.
    child = multiprocessing.get_context("fork").Process(
        target=lambda: [pred.train_batches(batches) for _ in iter(int, 1)], daemon=True)
    child.start()
    os.kill(child.pid, signal.SIGSTOP)
    try:
        for _ in range(calls):  # interleaved, so a drift of the machine falls on the three alike
            times["alone"].append(timed())
            stop.clear()
            th = threading.Thread(target=train_forever, daemon=True)
            th.start()
            time.sleep(0.002)  # the thread's first step under way
            times["thread"].append(timed())
            stop.set()
            th.join()
            os.kill(child.pid, signal.SIGCONT)
            time.sleep(0.002)
            times["process"].append(timed())
            os.kill(child.pid, signal.SIGSTOP)
    finally:
        child.kill()
        child.join()
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"  {scene} |A|={actions}: {agent.config.dqn.updates_per_step} DQN steps alone {med['alone']:.2f} ms, beside "
          f"a thread {med['thread']:.2f} ms, beside a process {med['process']:.2f} ms; one predictor step "
          f"{pred_ms:.1f} ms", flush=True)
    return {"scene": scene, "actions": actions, "dqn_steps": agent.config.dqn.updates_per_step, "calls": calls,
            **{f"{k}_ms": v for k, v in med.items()},
            **{f"{k}_quartiles_ms": statistics.quantiles(v, n=4) for k, v in times.items()},
            "thread_over_alone": med["thread"] / med["alone"], "process_over_alone": med["process"] / med["alone"],
            "predictor_step_ms": pred_ms}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=200, help="timed calls per setting and case")
    ap.add_argument("--repeats", type=int, default=3, help="the whole measurement, each case anew, this often")
    ap.add_argument("--tiny", action="store_true", help="seconds: tiny networks, 3 objects, 9 actions")
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "overlap.json"), help="'' for none")
    args = ap.parse_args(argv)
    cases, warm, overrides = CASES, 200, {}
    if args.tiny:
        cases, warm, args.calls, args.repeats, overrides = [("three_objects", "9")], 30, 10, 1, bench_envs.TINY
    print(f"machine: {machine()}; pid {os.getpid()}", flush=True)
    rows = []
    for k in range(args.repeats):  # each repeat a fresh agent per case, the cases in turn
        rows += [{**one(scene, actions, warm, args.calls, overrides), "repeat": k} for scene, actions in cases]
    summary = []
    for scene, actions in cases:
        rs = [r for r in rows if (r["scene"], r["actions"]) == (scene, actions)]
        summary.append({"scene": scene, "actions": actions, "repeats": len(rs), **{
            key: {"median": statistics.median(r[key] for r in rs), "min": min(r[key] for r in rs),
                  "max": max(r[key] for r in rs)}
            for key in ("alone_ms", "thread_ms", "process_ms", "thread_over_alone", "process_over_alone",
                        "predictor_step_ms")}})
        m = summary[-1]
        print(f"{scene} |A|={actions}, {len(rs)} repeats: beside a thread x{m['thread_over_alone']['median']:.2f} "
              f"({m['thread_over_alone']['min']:.2f}..{m['thread_over_alone']['max']:.2f}), beside a process "
              f"x{m['process_over_alone']['median']:.2f} ({m['process_over_alone']['min']:.2f}.."
              f"{m['process_over_alone']['max']:.2f})", flush=True)
    if args.json:
        write_json(args.json, "bench_overlap", args, {"setting": "tiny" if args.tiny else "full", "rows": rows,
                                                      "summary": summary})
    return 0


if __name__ == "__main__":
    sys.exit(main())
