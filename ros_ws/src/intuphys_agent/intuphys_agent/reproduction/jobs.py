"""The jobs: one independent run each (a seed of one configuration of one kind), run in a worker
process by `run_job`, and the job list of a profile (`jobs_of`), with a guess of each job's wall time
for the order and the run-time estimate. Also the one short run of the real ROS graph (`graph_check`),
which runs in the main process after the sweep.

Workers import this module by name (a spawn-context pool, or Ray): nothing here imports rclpy, torch or
the simulator at module level."""
from __future__ import annotations

import csv
import json
import math
import os
import pathlib
import shutil
import subprocess
import time

import numpy as np

from .study import (
    ABLATIONS,
    CONFIGS,
    CPU_S,
    NS_KINDS,
    NS_PAPER_KINDS,
    NUM_ACTIONS,
    PAPER_CPU_S,
    PAPER_KIND,
    PAPER_OWN_KIND,
    SCENES,
    SILENCES,
    U_KINDS,
    K_of,
    paper_overrides,
    silence_overrides,
    u_overrides,
)


# ----------------------------------------------------------------------------- workers (separate processes)
class _Stop(Exception):
    pass


def _curve_every(cap: int) -> int:
    return max(1, min(cap, 75000) // 500)


def agent_job(job: dict) -> dict:
    """One stationary run of the agent (or the epsilon-greedy baseline) with the World in the loop."""
    import torch

    from intuphys_agent import evaluation as ev
    from intuphys_agent.core import Agent, AgentConfig, run_loop
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    torch.set_num_threads(1)
    scene, actions, seed, cap = job["scene"], job["actions"], job["seed"], job["cap"]
    data = {"scene": scene, "action_set": actions, "seed": seed, "selector": job["selector"],
            "mode": job.get("mode", "stationary"), "buffers.prediction_capacity": 200_000, **job.get("overrides", {})}
    cfg = AgentConfig.from_dict(data)
    world = World(load_scene(scene), WorldConfig(mode=cfg.mode, max_force=cfg.max_force))
    agent = Agent(cfg, world.initial_position, world.radii, world.masses)
    every = _curve_every(cap)
    curve = [[0, 0.0, 0.0]]
    t0, c0 = time.perf_counter(), time.process_time()
    budget = job.get("budget_s") or math.inf  # None: no wall guard
    stopped = None
    # Opt-in (benchmarks/bench_table1.py): the interaction at which each given share of the K triples had
    # been tried, to see where a run's interactions go (the tail); None where the run stopped before it.
    shares = sorted(float(s) for s in job.get("milestones") or ())
    need = [max(1, math.ceil(s * agent.coverage.K - 1e-9)) for s in shares]
    milestones, tried = [], [0]
    largest = [0.0]  # the run's largest loss: the loss scale of issue 41's U rule (benchmarks/bench_paper_u.py)

    def callback(info):
        c = agent.coverage
        largest[0] = max(largest[0], float(info.loss))
        if c.interactions % every == 0 or info.new_triple and c.full:
            curve.append([c.interactions, c.action_coverage(), c.triple_fraction()])
        if info.new_triple:
            tried[0] += 1
            while len(milestones) < len(need) and tried[0] >= need[len(milestones)]:
                milestones.append(c.interactions)
        if time.perf_counter() - t0 > budget:
            raise _Stop()

    try:
        run_loop(world, agent, cap, job.get("stop_at_full", True), callback)
    except _Stop:
        stopped = "wall budget"
    seconds, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    c = agent.coverage
    if curve[-1][0] != c.interactions:
        curve.append([c.interactions, c.action_coverage(), c.triple_fraction()])
    if stopped is None:
        stopped = "full coverage" if c.full and job.get("stop_at_full", True) else "interaction cap"
    out = {"kind": job.get("kind", job["selector"]), "scene": scene, "actions": actions, "seed": seed, "mode": cfg.mode,
           "K": c.K, "cap": cap, "budget_s": budget, "interactions": agent.interactions, "full_at": c.full_at,
           "coverage": c.action_coverage(), "triple_fraction": c.triple_fraction(), "stopped": stopped,
           "seconds": seconds, "cpu_s": cpu_s, "interactions_per_s": agent.interactions / max(seconds, 1e-9),
           "curve": curve, "config": cfg.to_dict(), "largest_loss": largest[0]}
    if shares:
        out["milestones"] = {f"{s:g}": (milestones[k] if k < len(milestones) else None) for k, s in enumerate(shares)}
    if job.get("evaluate"):
        gen = []
        for s in ev.generalization_sets(scene, job["gen_count"], job["gen_seed"], "27", cfg.max_force):
            gen.append({"k": s.k, **ev.one_frame_errors(agent.predictor, s)})
        out["generalization"] = gen
    if job.get("nonstationary"):
        cases = ev.nonstationary_cases(scene, job["ns_cases"], job["ns_seed"], "9", max_force=cfg.max_force)
        out["rollout"] = ev.rollout_errors(agent.predictor, cases)
        out["rollout"]["candidates"] = cases.candidates
        out["rollout"]["scene"] = scene
    world.close()
    return out


def baseline_job(job: dict) -> dict:
    """A reward-free count-based selector (random, sweep, UCB1 before full coverage) run on the coverage
    matrix alone: its choices do not depend on the physics or the predictor (UCB1 tries every untried
    triple first, so R never matters before full coverage), so no World or predictor is needed."""
    from intuphys_agent.core import Coverage, RandomSelector, SweepSelector, UCB1Selector

    scene, actions, seed, cap = job["scene"], job["actions"], job["seed"], job["cap"]
    n, a = SCENES[scene], NUM_ACTIONS[actions]
    rng = np.random.default_rng(seed)
    sel = {"random": RandomSelector, "sweep": SweepSelector, "ucb1": UCB1Selector}[job["selector"]](n, a, rng)
    cov = Coverage(n, a)
    every = _curve_every(cap)
    curve = [[0, 0.0, 0.0]]
    t0 = time.perf_counter()
    while cov.interactions < cap and not cov.full:
        ch = sel.select()
        sel.update(ch, 0.0)
        cov.record(*ch)
        if cov.interactions % every == 0 or cov.full:
            curve.append([cov.interactions, cov.action_coverage(), cov.triple_fraction()])
    return {"kind": job["selector"], "scene": scene, "actions": actions, "seed": seed, "K": cov.K, "cap": cap,
            "interactions": cov.interactions, "full_at": cov.full_at, "coverage": cov.action_coverage(),
            "triple_fraction": cov.triple_fraction(),
            "stopped": "full coverage" if cov.full else "interaction cap", "seconds": time.perf_counter() - t0,
            "curve": curve}


def run_job(job):
    try:
        return (baseline_job if job["selector"] in ("random", "sweep", "ucb1") else agent_job)(job)
    except Exception as err:  # noqa: BLE001 - reported, never hidden
        import traceback

        return {**{k: job[k] for k in ("selector", "scene", "actions", "seed")},
                "kind": job.get("kind", job["selector"]),
                "error": f"{type(err).__name__}: {err}", "traceback": traceback.format_exc()}


# ----------------------------------------------------------------------------- the ROS graph (optional)
def graph_check(interactions: int, out_dir: pathlib.Path, epochs: int) -> dict:
    """One short run of the real graph (installed `experiment`), the same seed in the no-ROS loop, and
    train_offline on the graph's recording."""
    try:
        from ament_index_python.packages import get_package_prefix

        lib = pathlib.Path(get_package_prefix("intuphys_agent")) / "lib" / "intuphys_agent"
    except Exception as err:  # noqa: BLE001
        return {"error": f"ROS workspace not available ({err})"}
    runs = out_dir / "graph_run"
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["ROS_DOMAIN_ID"] = str(101 + os.getpid() % 100)
    t0 = time.perf_counter()
    p = subprocess.run([str(lib / "experiment"), "--max-interactions", str(interactions), "--seed", "0",
                        "--runs-dir", str(runs), "--quiet", "--timeout", "300"], capture_output=True, text=True,
                       env=env, timeout=420)
    if p.returncode != 0:
        return {"error": f"experiment exited {p.returncode}: {p.stderr[-2000:]}"}
    run_dir = sorted(d for d in runs.iterdir() if d.is_dir())[-1]
    summary = json.loads((run_dir / "summary.json").read_text())
    wall = time.perf_counter() - t0
    core = agent_job({"selector": "agent", "scene": "three_objects", "actions": "27", "seed": 0,
                      "cap": interactions, "budget_s": 600, "stop_at_full": True})
    off_json = out_dir / "offline_training.json"
    q = subprocess.run([str(lib / "train_offline"), "--bag", str(run_dir), "--epochs", str(epochs),
                        "--out", str(out_dir / "models" / "predictor_offline.pt"), "--json", str(off_json),
                        "--no-progress"], capture_output=True, text=True, env=env, timeout=600)
    offline = json.loads(off_json.read_text()) if q.returncode == 0 else {"error": q.stderr[-2000:]}
    # The core saves whole replay-buffer arrays (0.4 GB per predictor checkpoint): keep the report
    # folder small; the recording stays, so the offline training can be rerun from it.
    shutil.rmtree(run_dir / "checkpoints", ignore_errors=True)
    shutil.rmtree(out_dir / "models", ignore_errors=True)
    graph_metrics = _graph_metrics(run_dir)
    return {"run_dir": str(run_dir.relative_to(out_dir)), "summary": summary, "wall_s": wall,
            "graph_curve": graph_metrics, "core": {k: core[k] for k in ("interactions", "full_at", "coverage",
                                                                         "triple_fraction", "seconds", "curve")},
            "offline": offline}


def _graph_metrics(run_dir: pathlib.Path) -> list:
    rows = []
    path = run_dir / "metrics.csv"
    if path.is_file():
        for r in csv.DictReader(open(path)):
            try:
                rows.append([int(float(r.get("interactions", r.get("interaction", 0)))),
                             float(r.get("action_coverage", "nan")), float(r.get("triples_tried", "nan"))])
            except (TypeError, ValueError):
                continue
    return rows



def _seeds(spec, key) -> list:
    return spec[key] if isinstance(spec, dict) else spec


# The order the sweep runs in (issue 41's priorities), so that a sweep cut short has the most wanted runs:
# 0 the reward-free baselines (uniform random, UCB1, the sweep: no physics, milliseconds each); 1 the U
# sensitivity of the paper's method (and the preset's own U) on 3 objects; 2 the paper's method to
# the paper's stopping rule on 6 and 8 objects; 3 the paper's silences both ways; 4 the one-change
# ablations of ours (and ours on 3 objects, their reference); 5 the rest of Table 1 (ours, the baselines,
# the paper's method with its own encoder); 6 the non-stationary runs (rollouts and coverage).
PRIORITY = {"free": 0, "u": 1, "paper": 2, "silence": 3, "ablation": 4, "table": 5, "nonstationary": 6}
# Within priority 1: the preset's own U first, then the other U from the largest down. The small ones and the
# running max (U_LATE) may run to the 75,000 cap on 3 objects (U = 100 did, issue 41); they run after the paper's
# method on 6 and 8 objects, so a sweep cut short has the stopping-rule cells first.
U_ORDER = ["paper_u_inf", "paper_u1e5", "paper_u1e4", "paper_u1e3", "paper_u100", "paper_u10", "paper_u_running_max"]
U_LATE = {"paper_u100", "paper_u10", "paper_u_running_max"}


def job_key(j: dict) -> tuple:
    """What identifies a run of a sweep (a job and its result alike), for resuming from runs.partial.jsonl."""
    kind = j["kind"] if "kind" in j else j["selector"]
    return (kind, j["scene"], str(j["actions"]), int(j["seed"]), j.get("mode", "stationary"))


def jobs_of(prof: dict) -> list[dict]:
    jobs = []
    budget = prof["run_budget_s"]

    def loop(kind, key, seed, cap, overrides=None, priority="table", sub=None, **extra):
        jobs.append({"selector": "agent", "kind": kind, "overrides": overrides or {}, "scene": key[0],
                     "actions": key[1], "seed": seed, "cap": min(75000, cap), "budget_s": budget,
                     "priority": PRIORITY[priority] + (sub + 1) / 100 if sub is not None else PRIORITY[priority],
                     **extra})

    gen = {"gen_count": prof["gen_count"], "gen_seed": prof["gen_seed"]}
    for key in CONFIGS:
        three = key[0] == "three_objects"
        seeds = prof["seeds"][:1] if prof.get("quick_single_seed") and key != ("three_objects", "27") else prof["seeds"]
        for seed in seeds:
            loop("agent", key, seed, prof["agent_caps"][key], priority="ablation" if three else "table",
                 evaluate=key[1] == "27", **gen)
        if key in prof["paper_caps"]:
            for seed in _seeds(prof["paper_seeds"], key):
                # The paper's predictor is evaluated too (its figures beside ours, issue 41).
                loop(PAPER_KIND, key, seed, prof["paper_caps"][key], paper_overrides(),
                     priority="u" if three else "paper", evaluate=key[1] == "27", **gen)
        if key in prof.get("u_caps", {}):
            for kind in U_KINDS:
                for seed in _seeds(prof["u_seeds"], key):
                    loop(kind, key, seed, prof["u_caps"][key], {**paper_overrides(), **u_overrides(kind)},
                         priority="paper" if kind in U_LATE else "u", sub=U_ORDER.index(kind))
        if key in prof.get("silence_caps", {}):
            for kind in SILENCES:
                for seed in _seeds(prof["silence_seeds"], key):
                    loop(kind, key, seed, prof["silence_caps"][key],
                         {**paper_overrides(), **silence_overrides(kind, SCENES[key[0]])}, priority="silence")
        if key in prof["paper_own_caps"]:
            for seed in _seeds(prof["paper_own_seeds"], key):
                loop(PAPER_OWN_KIND, key, seed, prof["paper_own_caps"][key], paper_overrides(graph=True))
        if key in prof["ablation_caps"]:
            for kind, (_, overrides) in ABLATIONS.items():
                for seed in _seeds(prof["ablation_seeds"], key):
                    loop(kind, key, seed, prof["ablation_caps"][key], overrides, priority="ablation")
        for seed in prof["eps_seeds"]:
            jobs.append({"selector": "epsilon_greedy", "scene": key[0], "actions": key[1], "seed": seed,
                         "cap": min(75000, prof["eps_caps"][key]), "budget_s": budget, "priority": PRIORITY["table"]})
        for sel in ("random", "ucb1", "sweep"):
            for seed in prof["baseline_seeds"]:
                jobs.append({"selector": sel, "scene": key[0], "actions": key[1], "seed": seed,
                             "cap": prof["baseline_cap"], "budget_s": budget, "priority": PRIORITY["free"]})
    ns = {"selector": "agent", "scene": prof["ns_scene"], "actions": "9", "mode": "non_stationary",
          "priority": PRIORITY["nonstationary"]}
    # The rollout test, our agent and the paper's method (its figure for its own predictor, issue 41).
    for kind, overrides in (("nonstationary", {}), ("nonstationary_paper", paper_overrides())):
        jobs.append({**ns, "kind": kind, "overrides": overrides, "seed": 0, "cap": prof["ns_interactions"],
                     "budget_s": max(budget, 60) if budget else None, "stop_at_full": False, "nonstationary": True,
                     "ns_cases": prof["ns_cases"], "ns_seed": prof["ns_seed"]})
    # Coverage in the non-stationary problem, our target against the paper's (DQNConfig.ns_target), and the
    # paper's method with gamma both ways (a silence of the paper that acts only here).
    for kind, (_, overrides) in NS_KINDS.items():
        for seed in prof["ns_cov_seeds"]:
            jobs.append({**ns, "kind": kind, "overrides": overrides, "seed": seed, "cap": prof["ns_cov_cap"],
                         "budget_s": budget})
    for kind, (_, overrides) in NS_PAPER_KINDS.items():
        for seed in prof.get("ns_paper_seeds", []):
            jobs.append({**ns, "kind": kind, "overrides": {**paper_overrides(), **overrides}, "seed": seed,
                         "cap": prof["ns_paper_cap"], "budget_s": budget, "priority": PRIORITY["silence"]})
    return jobs


def job_seconds(j: dict) -> float:
    """Guessed CPU time of one job (study.CPU_S, PAPER_CPU_S): our agent covers in about 1.2-1.5 K; the
    paper's method in about 6-25 K on 3 objects (reports/2026-12-15b) and is assumed to run to its cap
    elsewhere; the other loop runs mostly run to their caps; the count-based ones take no time."""
    if j["selector"] not in ("agent", "epsilon_greedy"):
        return 0.0
    kind = j.get("kind", j["selector"])
    paper = kind.startswith("paper") or kind.startswith("ns_paper") or kind == "nonstationary_paper"
    per = (PAPER_CPU_S if paper else CPU_S)[j["scene"]]
    if j.get("mode", "stationary") != "stationary":
        return j["cap"] * per + 5
    k = K_of(j["scene"], j["actions"])
    n = min(j["cap"], 1.5 * k if kind == "agent" else 15 * k if paper and j["scene"] == "three_objects" else j["cap"])
    return n * per + 5


def expected_seconds(prof: dict, jobs: list[dict], workers: int | None = None) -> float:
    """On `workers` parallel workers (the profile's pool by default), each with a core to itself."""
    work = sum(job_seconds(j) for j in jobs)
    return work / (workers or prof["workers"]) + (60 if prof["graph"] else 0) + 20
