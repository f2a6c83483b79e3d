#!/usr/bin/env python3
"""Reproduce every table and figure of Choi & Yoon (2019) in one command.

    make reproduce                 # full profile (prints its expected run time first)
    make reproduce ARGS=--quick    # a few minutes
    python scripts/reproduce.py --tiny --out /tmp/rep   # test profile (< 1 min)

Writes reports/<date>/ (or --out): REPORT.md, results.json (every number, seeds,
configs, machine, wall time), table1.csv and the PNG figures:

- Table 1: interactions to full action coverage, stationary problem, 3/6/8 objects x
  27/75 actions, several seeds, beside the paper's Table 1 and the baselines
  (uniform random, epsilon-greedy, UCB1, tabular sweep), each also as a ratio to the
  lower bound K = N (N-1) |A|;
- coverage curves per scene (agent and baselines);
- the prediction-error figure: mean 1-frame position/velocity error vs the number of
  focus objects pushed at once (simulator-generated evaluation set, 100 experiments
  per k; the agent trained with one focus object);
- the non-stationary test: 9 xy actions, 51 generated colliding cases, rollout error at
  1, 2, 4, 10, 15, 30, 45 frames and the interpenetration rate of predicted spheres.

The many-seed runs use the no-ROS loop (core.agent.run_loop driving the pybullet
World): the same library the ROS nodes run. The quick and full profiles also run the
real ROS graph once (the installed `experiment` executable) and train_offline on its
recording, to show the graph behaves the same way.
"""
from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import multiprocessing as mp
import os
import pathlib
import platform
import shutil
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
for _pkg in ("intuphys_sim", "intuphys_agent"):
    sys.path.insert(0, str(ROOT / "ros_ws" / "src" / _pkg))
sys.path.insert(0, str(ROOT / "benchmarks"))  # common.cpu_model

import numpy as np  # noqa: E402

SCENES = {"three_objects": 3, "six_objects": 6, "eight_objects": 8}
CONFIGS = [(s, a) for s in SCENES for a in ("27", "75")]
NUM_ACTIONS = {"27": 27, "75": 75, "9": 9}
SCENE_LABEL = {"three_objects": "3-object", "six_objects": "6-object", "eight_objects": "8-object"}

# The paper's Table 1 (Choi & Yoon 2019, "Stationary state Action Coverage"): interactions to full
# coverage, mean +- sd over "two or more trials", training stopped at 75000 interactions.
PAPER_SOURCE = "Choi & Yoon (2019), Table 1 (stationary state action coverage)"
PAPER_TABLE1 = {
    ("three_objects", "27"): {"interactions": 770.38, "sd": 187.914, "coverage": "1.0"},
    ("three_objects", "75"): {"interactions": 2505.6, "sd": 401.968, "coverage": "1.0"},
    ("six_objects", "27"): {"interactions": 7311.0, "sd": 2181.74, "coverage": "1.0"},
    ("six_objects", "75"): {"interactions": 25958.67, "sd": 3609.25, "coverage": "1.0"},
    ("eight_objects", "27"): {"interactions": 22836.0, "sd": 2225.0, "coverage": "1.0"},
    ("eight_objects", "75"): {"interactions": 75000.0, "sd": None, "coverage": "0.8 +- 0.107"},
}
PAPER_PRED = ("Choi & Yoon (2019), Sec. Experiments, Prediction Error: 1-frame position errors within 0.002 m "
              "and velocity errors within 0.15 m/s in all scenes (figure 'losses', no values tabulated)")
PAPER_NS = ("Choi & Yoon (2019), Sec. Non-stationary State: errors negligibly small at 1, 2, 4 frames, large from "
            "10 frames on; predicted spheres pass through one another (Limitation); no values tabulated")

def K_of(scene: str, actions: str) -> int:
    n = SCENES[scene]
    return n * (n - 1) * NUM_ACTIONS[actions]


# Profiles. *_caps: interaction cap per (scene, actions) (never above 75000, the paper's); *_seeds: seeds
# per (scene, actions) (a list: the same for every configuration); run_budget_s: wall-clock guard of one
# run (a run it stops is reported as such, with the coverage it had). The full profile runs our agent and
# the paper's method to the paper's cap where a 2-vCPU machine allows; the other loop runs get caps sized
# for it, and their cells say so.
THREE = [("three_objects", "27"), ("three_objects", "75")]
PROFILES = {
    "tiny": dict(
        seeds=[0], agent_caps={c: 12 for c in CONFIGS}, eps_seeds=[0], eps_caps={c: 8 for c in CONFIGS},
        paper_seeds=[0], paper_caps={c: 8 for c in CONFIGS}, paper_own_seeds=[0], paper_own_caps={c: 8 for c in THREE},
        ablation_seeds=[0], ablation_caps={c: 8 for c in THREE[:1]},
        baseline_seeds=[0, 1], baseline_cap=75000, run_budget_s=60, gen_count=10, gen_seed=1234,
        ns_interactions=20, ns_cases=4, ns_seed=4321, ns_scene="three_objects", ns_cov_seeds=[0], ns_cov_cap=10,
        graph=0, offline_epochs=2, workers=2, expected_min=1),
    "quick": dict(
        seeds=[0, 1, 2],
        agent_caps={("three_objects", "27"): 75000, ("three_objects", "75"): 400, ("six_objects", "27"): 400,
                    ("six_objects", "75"): 300, ("eight_objects", "27"): 200, ("eight_objects", "75"): 150},
        quick_single_seed=True, eps_seeds=[0],
        eps_caps={("three_objects", "27"): 600, ("three_objects", "75"): 200, ("six_objects", "27"): 150,
                  ("six_objects", "75"): 100, ("eight_objects", "27"): 80, ("eight_objects", "75"): 60},
        paper_seeds=[0], paper_caps={**{c: 300 for c in CONFIGS}, ("three_objects", "27"): 3000},
        paper_own_seeds=[0], paper_own_caps={("three_objects", "27"): 3000},
        ablation_seeds=[0], ablation_caps={("three_objects", "27"): 600},
        baseline_seeds=[0, 1, 2, 3, 4], baseline_cap=75000, run_budget_s=150, gen_count=100, gen_seed=1234,
        ns_interactions=400, ns_cases=51, ns_seed=4321, ns_scene="three_objects", ns_cov_seeds=[0, 1], ns_cov_cap=1000,
        graph=300, offline_epochs=20, workers=2, expected_min=8),
    "full": dict(
        seeds=[0, 1, 2, 3, 4],
        agent_caps={c: 75000 for c in CONFIGS},
        eps_seeds=[0],
        eps_caps={("three_objects", "27"): 1500, ("three_objects", "75"): 1500, ("six_objects", "27"): 1000,
                  ("six_objects", "75"): 1000, ("eight_objects", "27"): 600, ("eight_objects", "75"): 600},
        # The paper's method: 5 seeds to the paper's cap on 3 objects; 3 seeds, capped, on 6 and 8
        # (it runs faster per interaction than ours, but needs many times the interactions).
        paper_seeds={**{c: [0, 1, 2, 3, 4] for c in THREE}, **{c: [0, 1, 2] for c in CONFIGS if c not in THREE}},
        paper_caps={**{c: 75000 for c in THREE}, ("six_objects", "27"): 10000, ("six_objects", "75"): 10000,
                    ("eight_objects", "27"): 6000, ("eight_objects", "75"): 6000},
        paper_own_seeds=[0, 1, 2, 3, 4], paper_own_caps={c: 75000 for c in THREE},
        ablation_seeds=[0, 1, 2, 3, 4], ablation_caps={("three_objects", "27"): 2500, ("three_objects", "75"): 4000},
        baseline_seeds=[0, 1, 2, 3, 4], baseline_cap=75000, run_budget_s=1800, gen_count=100, gen_seed=1234,
        ns_interactions=1500, ns_cases=51, ns_seed=4321, ns_scene="three_objects", ns_cov_seeds=[0, 1, 2, 3, 4],
        ns_cov_cap=1500, graph=300, offline_epochs=3000, workers=2, expected_min=90),  # 87 min, 2026-12-15b
}
# Interactions per second measured here (2 vCPUs, two runs side by side: 2026-12-14, AMD EPYC, 3-object
# 27-action 65/s, 6-object 35/s, 8-object 75-action 17/s; 2026-12-15, Intel Xeon, the paper's method
# ~125/s on 3 objects and ~43/s on 6 and 8), for the run-time estimate.
SPEED = {"three_objects": 50.0, "six_objects": 25.0, "eight_objects": 16.0}
PAPER_SPEEDUP = 2.5  # the paper's method: one DQN update per interaction instead of five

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
    t0 = time.perf_counter()
    budget = job["budget_s"]
    stopped = None

    def callback(info):
        c = agent.coverage
        if c.interactions % every == 0 or info.new_triple and c.full:
            curve.append([c.interactions, c.action_coverage(), c.triple_fraction()])
        if time.perf_counter() - t0 > budget:
            raise _Stop()

    try:
        run_loop(world, agent, cap, job.get("stop_at_full", True), callback)
    except _Stop:
        stopped = "wall budget"
    seconds = time.perf_counter() - t0
    c = agent.coverage
    if curve[-1][0] != c.interactions:
        curve.append([c.interactions, c.action_coverage(), c.triple_fraction()])
    if stopped is None:
        stopped = "full coverage" if c.full and job.get("stop_at_full", True) else "interaction cap"
    out = {"kind": job.get("kind", job["selector"]), "scene": scene, "actions": actions, "seed": seed, "mode": cfg.mode,
           "K": c.K, "cap": cap, "budget_s": budget, "interactions": agent.interactions, "full_at": c.full_at,
           "coverage": c.action_coverage(), "triple_fraction": c.triple_fraction(), "stopped": stopped,
           "seconds": seconds, "interactions_per_s": agent.interactions / max(seconds, 1e-9), "curve": curve,
           "config": cfg.to_dict()}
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

        return {**{k: job[k] for k in ("selector", "scene", "actions", "seed")}, "kind": job.get("kind", job["selector"]),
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


# ----------------------------------------------------------------------------- aggregation and report
def fmt(x, digits=None) -> str:
    """One formatting rule for every number of the report (the tests re-render with it)."""
    if x is None:
        return "-"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if not math.isfinite(x):
        return "nan"
    if digits is not None:
        return f"{x:.{digits}f}"
    if abs(x) >= 100:
        return f"{x:.0f}"
    if abs(x) >= 1:
        return f"{x:.2f}"
    return f"{x:.3g}"


def summarize(runs: list[dict], K: int) -> dict:
    """Interactions to full coverage over the runs that reached it (mean +- sample sd), and, on the
    paper's metric, where each run that did not reach it stopped. Aggregates of the failures are
    over the failed seeds only."""
    ok = sorted((r for r in runs if "error" not in r), key=lambda r: r["seed"])
    reached = [r["full_at"] for r in ok if r["full_at"] is not None]
    failed = [r for r in ok if r["full_at"] is None]
    s = {"seeds": [r["seed"] for r in ok], "n": len(ok), "reached": len(reached), "full_at": reached,
         "coverage": [r["coverage"] for r in ok], "triple_fraction": [r["triple_fraction"] for r in ok],
         "stopped_at": [r["interactions"] for r in ok], "stopped": [r["stopped"] for r in ok],
         "failed": [{"seed": r["seed"], "interactions": r["interactions"], "coverage": r["coverage"],
                     "triple_fraction": r["triple_fraction"], "stopped": r["stopped"]} for r in failed],
         "errors": [r["error"] for r in runs if "error" in r]}
    s["mean"] = float(np.mean(reached)) if reached else None
    s["sd"] = float(np.std(reached, ddof=1)) if len(reached) > 1 else (0.0 if reached else None)
    s["ratio"] = s["mean"] / K if reached else None
    s["coverage_mean"] = float(np.mean(s["coverage"])) if ok else None
    s["coverage_sd"] = float(np.std(s["coverage"], ddof=1)) if len(ok) > 1 else (0.0 if ok else None)
    s["triples_mean"] = float(np.mean(s["triple_fraction"])) if ok else None
    s["failed_coverage_mean"] = float(np.mean([f["coverage"] for f in s["failed"]])) if failed else None
    s["failed_triples_mean"] = float(np.mean([f["triple_fraction"] for f in s["failed"]])) if failed else None
    return s


def _failure(f: dict) -> str:
    why = " (wall budget)" if f["stopped"] == "wall budget" else ""
    return f"seed {f['seed']}: {fmt(f['coverage'], 3)} / {fmt(f['triple_fraction'], 3)} at {f['interactions']}{why}"


def cell(s: dict) -> str:
    """Table cell of a summary, every number from s: the runs that reached full coverage (mean +- sd,
    ratio to K, count), then each run that did not, on the paper's metric: 'seed s: action coverage /
    triples tried at <interactions>'."""
    if s["n"] == 0:
        return "error" if s["errors"] else "-"
    if s["reached"] == s["n"]:
        sd = f" ± {fmt(s['sd'])}" if s["n"] > 1 else ""
        return f"{fmt(s['mean'])}{sd} ({fmt(s['ratio'], 2)} K; {s['n']}/{s['n']})"
    fails = "; ".join(_failure(f) for f in s["failed"])
    if s["reached"]:
        sd = f" ± {fmt(s['sd'])}" if s["reached"] > 1 else ""
        return f"{fmt(s['mean'])}{sd} ({fmt(s['ratio'], 2)} K) in {s['reached']}/{s['n']}; not reached: {fails}"
    return f"0/{s['n']}: {fails}"


def paper_cell(key) -> str:
    p = PAPER_TABLE1[key]
    if p["sd"] is None:
        return f"not reached by {fmt(p['interactions'])} (the cap): coverage {p['coverage'].replace('+-', '±')}"
    return f"{p['interactions']} ± {p['sd']} ({fmt(p['interactions'] / K_of(*key), 2)} K)"


TABLE1_COLUMNS = ["Scene", "|A|", "K = N(N-1)|A|", "Paper (Table 1)", "Paper's method (preset `paper`)",
                  "Paper's method, DQN's own encoder (as in the graph)", "Agent (ours)",
                  "Agent: action coverage at stop, mean ± sd over seeds", "epsilon-greedy", "Uniform random",
                  "UCB1 / tabular sweep (= K by construction)"]


def table1_rows(results: dict) -> list[list[str]]:
    rows = []
    for key in CONFIGS:
        t = results["table1"][f"{key[0]}/{key[1]}"]
        ucb, sweep = t["ucb1"], t["sweep"]
        rows.append([SCENE_LABEL[key[0]], key[1], str(t["K"]), paper_cell(key), cell(t[PAPER_KIND]),
                     cell(t[PAPER_OWN_KIND]), cell(t["agent"]),
                     f"{fmt(t['agent']['coverage_mean'], 3)} ± {fmt(t['agent']['coverage_sd'], 3)}",
                     cell(t["epsilon_greedy"]), cell(t["random"]),
                     f"{fmt(ucb['mean'])} / {fmt(sweep['mean'])}" if ucb["reached"] and sweep["reached"]
                     else f"{cell(ucb)} / {cell(sweep)}"])
    return rows


ABLATION_COLUMNS = ["Variant", "Changed from ours", "3-object / 27", "/ ours", "3-object / 75", "/ ours"]


def _vs_ours(s: dict, ours: dict) -> str:
    if not s["n"] or not ours["n"]:
        return "-"
    if s["reached"] < s["n"]:
        return f"{s['n'] - s['reached']}/{s['n']} failed"
    if ours["reached"] < ours["n"]:
        return f"ours failed in {ours['n'] - ours['reached']}/{ours['n']}"
    return f"{fmt(s['mean'] / ours['mean'], 2)}x"


def ablation_rows(results: dict) -> list[list[str]]:
    """Each one-change ablation, and the paper's method, against ours on the 3-object configurations
    (interactions to full coverage, and the ratio of the means to ours where every seed reached it)."""
    variants = [("agent", "Agent (ours)", "-")]
    variants += [(k, v["label"], ", ".join(f"`{f} = {x}`" for f, x in v["overrides"].items()))
                 for k, v in results.get("variants", {}).get("ablations", {}).items()]
    variants += [(PAPER_KIND, "The paper's method (preset `paper`)", "every field of the preset"),
                 (PAPER_OWN_KIND, "The paper's method with the DQN's own encoder", "the preset, `dqn.encoder = own`")]
    rows = []
    for kind, label, changed in variants:
        row = [label, changed]
        for key in THREE:
            t = results["table1"][f"{key[0]}/{key[1]}"]
            if kind not in t:
                row += ["-", "-"]
                continue
            row += [cell(t[kind]), _vs_ours(t[kind], t["agent"]) if kind != "agent" else "1x"]
        rows.append(row)
    return rows


def markdown_table(header, rows) -> str:
    """A markdown table; a '|' inside a cell (|A|, ||x||) is escaped so it does not split the cell."""
    def line(cells):
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"
    out = [line(header), "|" + "---|" * len(header)]
    out += [line(r) for r in rows]
    return "\n".join(out)


def generalization_rows(results: dict) -> list[list[str]]:
    rows = []
    for scene, g in results["prediction_error"].items():
        for i, k in enumerate(g["k"]):
            rows.append([SCENE_LABEL[scene], str(k), fmt(g["pos_err_m"][i], 5), fmt(g["pos_err_sd_m"][i], 5),
                         fmt(g["vel_err_ms"][i], 4), fmt(g["vel_err_sd_ms"][i], 4), fmt(g["pos_err_pushed_m"][i], 5),
                         fmt(g["vel_err_pushed_ms"][i], 4), str(g["n_predictors"])])
    return rows


GEN_COLUMNS = ["Scene", "focus objects k", "position error [m]", "sd over predictors [m]", "velocity error [m/s]",
               "sd [m/s]", "pushed objects: position [m]", "pushed: velocity [m/s]", "predictors"]


def rollout_rows(ns: dict) -> list[list[str]]:
    r = ns["rollout"]
    return [[str(h), fmt(r["pos_err_m"][i], 4), fmt(r["pos_err_sd_m"][i], 4), fmt(r["pos_err_focus_m"][i], 4),
             fmt(r["vel_err_ms"][i], 3), fmt(r["interpenetration_pred"][i], 3), fmt(r["interpenetration_true"][i], 3)]
            for i, h in enumerate(r["horizons"])]


ROLLOUT_COLUMNS = ["frames", "position error [m]", "sd over cases [m]", "focus object [m]", "velocity error [m/s]",
                   "predicted frames interpenetrating", "ground truth interpenetrating"]


# What runs beside our agent. The paper's method is the `paper` preset (core/presets.py); the graph can
# only run it with the DQN's own encoder, which is the second paper column. Each ablation is our agent
# with exactly one change (one idea: two fields where one idea needs both), named by its label.
PAPER_KIND = "paper_method"
PAPER_OWN_KIND = "paper_method_own_encoder"
ABLATION = "agent_relu_no_penalty"  # the name older reports used for the same ablation
ABLATIONS = {
    "abl_softmax": ("the paper's softmax: over each (i, r)'s |A| actions, no factor n",
                    {"dqn.normalize": "action", "dqn.scale_by_count": False}),
    "abl_fixed_u": ("U fixed at 100 instead of the running max", {"motivator.upper_bound": "fixed",
                                                                  "motivator.fixed_value": 100.0}),
    "abl_one_update": ("1 DQN update per interaction instead of 5", {"dqn.updates_per_step": 1}),
    "abl_uniform": ("uniform batches: no newest sample in every batch",
                    {"dqn.include_latest": False, "predictor.include_latest": False}),
    ABLATION: ("ReLU and no logit penalty (the two guards against a stuck softmax off)",
               {"dqn.logit_penalty": 0.0, "dqn.activation": "relu"}),
    "abl_init": ("Q head initialised at PyTorch's default (std 1 x) instead of zero", {"dqn.init_logit_std": 1.0}),
    "abl_encoder": ("the DQN on the predictor's relation encoder (the paper's)", {"dqn.encoder": "predictor"}),
    "abl_train_loss": ("predictor trained on the paper's loss in physical units", {"predictor.train_loss": "paper"}),
}
NS_KINDS = {"ns_saturating": ("ours: saturating target", {}),
            "ns_clipped": ("the paper's clipped target min(1, R + gamma max Q')", {"dqn.ns_target": "clipped"})}
TABLE_KINDS = ("agent", PAPER_KIND, PAPER_OWN_KIND, "epsilon_greedy", "random", "ucb1", "sweep", *ABLATIONS)
LOOP_KINDS = ("agent", PAPER_KIND, PAPER_OWN_KIND, "epsilon_greedy", *ABLATIONS, *NS_KINDS)  # full learning loop


def paper_overrides(graph: bool = False) -> dict:
    from intuphys_agent.core.presets import preset_overrides

    out = preset_overrides("paper", graph=graph)
    out.pop("buffers.prediction_capacity")  # the runs' buffer size below (memory), never reached
    return out


def aggregate(results: dict) -> None:
    runs = results["runs"]
    table = {}
    for key in CONFIGS:
        K = K_of(*key)
        sel = lambda kind: [r for r in runs if r.get("kind") == kind and (r["scene"], r["actions"]) == key]  # noqa: E731
        table[f"{key[0]}/{key[1]}"] = {"K": K, "paper": PAPER_TABLE1[key],
                                       **{kind: summarize(sel(kind), K)
                                          for kind in TABLE_KINDS}}
    results["table1"] = table
    results["ns_coverage"] = {kind: summarize([r for r in runs if r.get("kind") == kind], K_of("three_objects", "9"))
                              for kind in NS_KINDS}
    pe = {}
    for scene in SCENES:
        gens = [r["generalization"] for r in runs if r.get("kind") == "agent" and r["scene"] == scene
                and r["actions"] == "27" and "generalization" in r]
        if not gens:
            continue
        ks = [g["k"] for g in gens[0]]
        arr = lambda name: np.array([[g[i][name] for i in range(len(ks))] for g in gens])  # noqa: E731
        pe[scene] = {"k": ks, "n_predictors": len(gens), "seeds": [r["seed"] for r in runs if r.get("kind") == "agent"
                                                                   and r["scene"] == scene and r["actions"] == "27"
                                                                   and "generalization" in r]}
        for name in ("pos_err_m", "vel_err_ms", "pos_err_pushed_m", "vel_err_pushed_ms"):
            pe[scene][name] = arr(name).mean(0).tolist()
        pe[scene]["pos_err_sd_m"] = arr("pos_err_m").std(0).tolist()
        pe[scene]["vel_err_sd_ms"] = arr("vel_err_ms").std(0).tolist()
    results["prediction_error"] = pe


def figures(results: dict, out: pathlib.Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    colors = {"agent": "C0", PAPER_KIND: "C5", PAPER_OWN_KIND: "C6", "epsilon_greedy": "C1", "random": "C2",
              "ucb1": "C3", "sweep": "C4"}
    labels = {"agent": "agent (ours)", PAPER_KIND: "the paper's method", PAPER_OWN_KIND: "paper's method, own encoder",
              "epsilon_greedy": "epsilon-greedy DQN", "random": "uniform random", "ucb1": "UCB1",
              "sweep": "tabular sweep"}
    for scene in SCENES:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for ax, actions in zip(axes, ("27", "75")):
            K = K_of(scene, actions)
            for kind in colors:
                rs = [r for r in results["runs"] if r.get("kind") == kind and r["scene"] == scene
                      and r["actions"] == actions and "curve" in r]
                for j, r in enumerate(rs):
                    c = np.array(r["curve"])
                    ax.plot(c[:, 0], c[:, 1], color=colors[kind], alpha=0.8, lw=1.2,
                            label=f"{labels[kind]} ({len(rs)} seeds)" if j == 0 else None)
            ax.axvline(K, color="k", ls=":", lw=1, label=f"K = {K}")
            p = PAPER_TABLE1[(scene, actions)]
            ax.axvline(p["interactions"], color="grey", ls="--", lw=1, label="paper (Table 1)")
            ax.set_xscale("log")
            ax.set_xlabel("interactions")
            ax.set_ylabel("action coverage")
            ax.set_ylim(-0.02, 1.02)
            ax.set_title(f"{SCENE_LABEL[scene]} scene, {actions} actions")
            ax.legend(fontsize=7, loc="upper left")
        fig.tight_layout()
        name = f"coverage_{scene}.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)
    pe = results["prediction_error"]
    if pe:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for scene, g in pe.items():
            axes[0].errorbar(g["k"], g["pos_err_m"], yerr=g["pos_err_sd_m"], marker="o", capsize=3,
                             label=SCENE_LABEL[scene])
            axes[1].errorbar(g["k"], g["vel_err_ms"], yerr=g["vel_err_sd_ms"], marker="o", capsize=3,
                             label=SCENE_LABEL[scene])
        axes[0].set_ylabel("mean 1-frame position error [m]")
        axes[1].set_ylabel("mean 1-frame velocity error [m/s]")
        for ax in axes:
            ax.set_xlabel("focus objects pushed at once")
            ax.legend()
            ax.grid(alpha=0.3)
        fig.suptitle("Generalization: predictor trained by the agent with one focus object (27 actions)")
        fig.tight_layout()
        fig.savefig(out / "prediction_error.png", dpi=110)
        plt.close(fig)
        names.append("prediction_error.png")
    ns = results.get("nonstationary")
    if ns and "rollout" in ns:
        r = ns["rollout"]
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        axes[0].errorbar(r["horizons"], r["pos_err_m"], yerr=r["pos_err_sd_m"], marker="o", capsize=3,
                         label="all objects")
        axes[0].plot(r["horizons"], r["pos_err_focus_m"], marker="s", label="focus object")
        axes[0].set_xlabel("frames predicted")
        axes[0].set_ylabel("mean position error [m]")
        axes[0].legend()
        axes[0].grid(alpha=0.3)
        axes[1].plot(r["horizons"], r["interpenetration_pred"], marker="o", label="predicted")
        axes[1].plot(r["horizons"], r["interpenetration_true"], marker="s", label="ground truth (pybullet)")
        axes[1].set_xlabel("frames predicted")
        axes[1].set_ylabel(f"fraction of cases interpenetrating (> {r['tolerance_m'] * 1000:.0f} mm)")
        axes[1].set_ylim(-0.02, 1.02)
        axes[1].legend()
        axes[1].grid(alpha=0.3)
        fig.suptitle(f"Non-stationary test: {r['cases']} colliding cases, 9 xy actions, {SCENE_LABEL[ns['scene']]} scene")
        fig.tight_layout()
        fig.savefig(out / "nonstationary.png", dpi=110)
        plt.close(fig)
        names.append("nonstationary.png")
    return names


# Every deviation of ours from the paper: (what the paper says, what we do, the ablation kind that
# measures it or None, why not measured). The measured effect is read from the run (deviation_rows).
DEVIATIONS = [
    ("Normalized Q: a softmax over each (i, r)'s |A| actions, in [0, 1] (Eq. normQ)",
     "a softmax over all N(N-1)|A| choices, times n: an untried choice sits at 1", "abl_softmax", None),
    ("U = infinity (Experiment Setup), which makes every R zero; R in [0, 1] (Eq. normR)",
     "U = the running max of the loss, capped at 10x the second largest (`motivator.outlier_ratio`)",
     "abl_fixed_u", None),
    ("updates per interaction: not given", "5 DQN updates per interaction (1 for the predictor)", "abl_one_update",
     None),
    ("past experiences sampled uniformly (Replay Buffers)", "the newest sample in every batch of both networks "
     "(combined experience replay)", "abl_uniform", None),
    ("no activation named; no penalty", "SiLU units and a penalty 0.01 x the spread of the Q logits",
     ABLATION, None),
    ("initialisation: not given", "the Q head's last layer at zero (every choice starts equal; ties go to the "
     "first index)", "abl_init", None),
    ("the DQN takes R_obj_i and s_obj_i from the relation encoder (Deep Q Network)",
     "the DQN has its own relation encoder (32-d), trained by the DQN loss", "abl_encoder", None),
    ("the predictor is trained on the loss formula, in physical units (the text says 'MSE')",
     "trained on ||dpos error|| / 0.05 m + ||dvel error|| / 3 m/s (position weighted 60:1 against the "
     "physical loss); the reward uses the paper's loss", "abl_train_loss", None),
    ("non-stationary target min(1, R + gamma max Q') (Eq. dqn)",
     "1 - (1 - R)(1 - gamma min(1, max Q')): never 1 while R < 1", "ns", None),
    ("gradient clipping: not mentioned", "the predictor's gradient norm clipped at 10", None,
     "not measured by this report"),
    ("decoder input: s_i and r_ij (the action input is left implicit)",
     "also the force on i and on the partner j; the encoder also gets the displacement p_j - p_i", None,
     "architecture: without them the relation object's motion cannot be predicted (README)"),
    ("floor friction and restitution: not given", "friction 0.5, restitution 0 (intuphys_sim scenes)", None,
     "not measured (every method here runs the same simulator)"),
]


def deviation_rows(results: dict) -> list[list[str]]:
    rows = []
    for paper, ours, kind, why in DEVIATIONS:
        if kind == "ns":
            ns = results.get("ns_coverage", {})
            a, b = ns.get("ns_saturating"), ns.get("ns_clipped")
            effect = (f"non-stationary, 3 objects / 9 actions: the paper's target {cell(b)} vs ours {cell(a)}"
                      if a and b and a["n"] and b["n"] else "not run")
        elif kind:
            parts = []
            for key in THREE:
                t = results["table1"][f"{key[0]}/{key[1]}"]
                if t.get(kind, {}).get("n"):
                    parts.append(f"{SCENE_LABEL[key[0]]} / {key[1]}: {_vs_ours(t[kind], t['agent'])}")
            effect = ("undoing it: " + "; ".join(parts) + " (interactions to full coverage, relative to ours)"
                      if parts else "not run")
        else:
            effect = why
        rows.append([paper, ours, effect])
    return rows


DEVIATION_COLUMNS = ["The paper", "Ours", "Measured effect (this run)"]


def ns_rows(results: dict) -> list[list[str]]:
    ns = results.get("ns_coverage", {})
    return [[NS_KINDS[k][0], cell(s), ", ".join(f"{x}" for x in s["full_at"]) or "-"]
            for k, s in ns.items() if s["n"]]


def _core_changes(results: dict) -> str:
    a, b = results["git"], results["git_end"]
    if a["core_commit"] == b["core_commit"] and a["core_dirty"] == b["core_dirty"]:
        return ""
    changed = ""
    try:
        names = subprocess.run(["git", "diff", "--name-only", a["core_commit"], b["core_commit"], "--",
                                "ros_ws/src/intuphys_agent/intuphys_agent/core"], cwd=ROOT, capture_output=True,
                               text=True, timeout=20).stdout.split()
        if names:
            changed = " (changed: " + ", ".join(pathlib.Path(n).name for n in names) + ")"
    except Exception:  # noqa: BLE001
        pass
    return (f"; the core changed during the run, core {b['core_commit']} at the end{changed}: the workers had "
            "imported it at the start, and the graph check ran the executables installed before the run")


def write_report(results: dict, out: pathlib.Path, figs: list[str]) -> None:
    prof = results["settings"]
    m = results["machine"]
    L = [f"# Reproduction of Choi & Yoon (2019): {results['profile']} profile", "",
         f"Run {results['started']} to {results['finished']}, wall time {fmt(results['wall_s'] / 60, 1)} min, on "
         f"{m['cpu']} ({m['nproc']} CPUs), {m['platform']}; torch {m['torch']}, pybullet {m['pybullet']}; "
         f"git {results['git']['commit']} (core {results['git']['core_commit']}"
         f"{', working tree differs in core/' if results['git']['core_dirty'] else ''}) at the start"
         + _core_changes(results) + ".",
         f"Command: `{results['command']}`. Every number below was produced by this run (results.json); "
         "the paper's numbers are labelled as such, with their source.", "",
         "Method: the many-seed runs use the no-ROS loop (`core.agent.run_loop` driving the pybullet `World`), "
         "the same library the ROS nodes run; the graph check below runs the real ROS graph once. "
         "**The paper's method** is the `paper` preset (`core/presets.py`: every field as the paper writes it, "
         "each contradiction and silence named there), run in two forms: with the DQN on the predictor's relation "
         "encoder, as the paper describes, and with the DQN's own encoder, which is what the ROS graph can run "
         "(`preset:=paper`). Uniform random, UCB1 and the tabular sweep run on the coverage matrix alone, with "
         "reward 0: their choices do not depend on the physics or the predictor before full coverage (UCB1 tries "
         "every untried triple first), so UCB1 and the sweep take exactly K by construction. Epsilon-greedy (raw "
         "Q, epsilon 0.1) runs the full DQN + predictor loop.", "",
         "## Table 1: interactions to full action coverage (stationary)", "",
         f"Seeds: ours {prof['seeds']}; the paper's method {_seed_text(prof['paper_seeds'])}; with its own "
         f"encoder {_seed_text(prof['paper_own_seeds'])}; epsilon-greedy {prof['eps_seeds']}; "
         f"random/UCB1/sweep {prof['baseline_seeds']} (cap {prof['baseline_cap']}). "
         "Cells: mean ± sample sd of the interaction count at which action coverage first reached 1 (the paper's "
         "metric: an action counts once every (focus, relation) pair has done it), over the seeds that reached it, "
         "its ratio to K, and how many seeds reached it. Each seed that did not is listed on its own, as "
         "'seed s: action coverage / fraction of (focus, relation, action) triples tried, at the interaction "
         "count where it stopped'. Interaction caps (the paper's is 75000; lower caps are this profile's CPU "
         f"budget): ours {_caps(prof['agent_caps'])}; the paper's method {_caps(prof['paper_caps'])}; with its "
         f"own encoder {_caps(prof['paper_own_caps'])}; epsilon-greedy {_caps(prof['eps_caps'])}. Every run also "
         f"stops after {prof['run_budget_s']} s of wall time ('wall budget').", "",
         f"Paper column: {PAPER_SOURCE}.", "",
         markdown_table(TABLE1_COLUMNS, table1_rows(results)), ""]
    errs = [f"{r['kind']} {r['scene']}/{r['actions']} seed {r['seed']}: {r['error']}" for r in results["runs"]
            if "error" in r]
    if errs:
        L += ["Runs that failed: " + "; ".join(errs) + ".", ""]
    L += ["## What each change from the paper does (3-object scene)", "",
          f"Each row is our agent with one change (one idea; two fields where the idea needs both), seeds "
          f"{_seed_text(prof['ablation_seeds'])}, caps {_caps(prof['ablation_caps'])}; the last rows are the paper's "
          "method. '/ ours': the ratio of the mean interactions to full coverage to ours, where every seed of both "
          "reached it.", "", markdown_table(ABLATION_COLUMNS, ablation_rows(results)), "",
          "Every deviation from the paper, with its measured effect where this run measures it:", "",
          markdown_table(DEVIATION_COLUMNS, deviation_rows(results)), ""]
    if ns_rows(results):
        L += ["### Non-stationary coverage: the paper's target against ours", "",
              f"3-object scene, 9 xy actions (K = {K_of('three_objects', '9')}), non-stationary mode, seeds "
              f"{prof['ns_cov_seeds']}, cap {prof['ns_cov_cap']}: interactions to full action coverage.", "",
              markdown_table(["Target", "Interactions to full coverage", "per seed"], ns_rows(results)), ""]
    L += ["Coverage curves (coverage vs interactions, log axis; dotted: K; dashed: the paper's mean):", ""]
    L += [f"![{f}]({f})" for f in figs if f.startswith("coverage_")] + [""]
    L += ["## Prediction error vs focus objects pushed at once", "",
          "What this measures: fit on the training pushes, not transfer. The set is generated by the simulator "
          "from the resting start state with the 27 actions of the action set: k random distinct focus objects, "
          f"each pushed with a random one of the 27 actions in the same frame, {prof['gen_count']} experiments per "
          f"k (seed {prof['gen_seed']}). The simulator is deterministic, so after full coverage every k = 1 push "
          "in it is one the agent trained on; k > 1 (several objects pushed at once) it never did. Error: L2 norm "
          "of predicted minus pybullet's position / velocity after one frame, mean over all objects (most of which "
          "were not pushed) and experiments, and separately over the pushed objects alone, then mean (sd) over the "
          "predictors our agent trained with one focus object (the 27-action Table 1 runs of each scene, at their "
          "stopping point).", "", f"Paper: {PAPER_PRED}.", "",
          markdown_table(GEN_COLUMNS, generalization_rows(results)), ""]
    if "prediction_error.png" in figs:
        L += ["![prediction error](prediction_error.png)", ""]
    ns = results.get("nonstationary")
    if ns and "rollout" in ns:
        r = ns["rollout"]
        L += ["## Non-stationary problem: rollouts", "",
              f"Our agent trained in the non-stationary mode ({SCENE_LABEL[ns['scene']]} scene, 9 xy actions, 3 m x "
              f"3 m bounds, reset only when an object leaves them) for {ns['interactions']} interactions "
              f"(seed {ns['seed']}, {fmt(ns['seconds'])} s). Test: {r['cases']} simulator-generated cases (seed "
              f"{prof['ns_seed']}; {r['candidates']} candidate pushes tried) in which the push makes two spheres "
              "collide within its frame; the predictor rolls out from the case's state (push in frame 1) and is "
              "compared with pybullet. Interpenetration: a pair of spheres closer than r_i + r_j - "
              f"{fmt(r['tolerance_m'] * 1000, 0)} mm. Over all {max(r['horizons'])} predicted frames "
              f"{fmt(r['interpenetration_pred_all_frames'], 3)} of frames interpenetrate (ground truth "
              f"{fmt(r['interpenetration_true_all_frames'], 3)}); {fmt(r['cases_with_pred_interpenetration'], 3)} "
              "of cases interpenetrate at some frame.", "", f"Paper: {PAPER_NS}.", "",
              markdown_table(ROLLOUT_COLUMNS, rollout_rows(ns)), "", "![non-stationary](nonstationary.png)", ""]
    g = results.get("graph")
    if g:
        L += ["## The real ROS graph (one short run) and offline training", ""]
        if "error" in g:
            L += [f"Graph check failed: {g['error']}", ""]
        else:
            s, c = g["summary"], g["core"]
            L += [f"`experiment --max-interactions {results['settings']['graph']} --seed 0` (three_objects, 27 "
                  f"actions, the five node processes): {fmt(s.get('interactions'))} interactions, coverage "
                  f"{fmt(s.get('action_coverage'), 3)}, triples tried {fmt(s.get('triples_tried'), 3)}, full coverage "
                  f"at {fmt(s.get('full_coverage_at') or None)}, outcome '{s.get('outcome')}', {fmt(g['wall_s'])} s "
                  "wall (including start-up). The no-ROS "
                  f"loop with the same seed and cap: {c['interactions']} interactions, coverage {fmt(c['coverage'], 3)}"
                  f", triples tried {fmt(c['triple_fraction'], 3)}, full coverage at {fmt(c['full_at'])} "
                  "(the nodes draw their random numbers in separate processes, so the two agree in behaviour, not "
                  "choice by choice).", ""]
            o = g["offline"]
            if "error" in o:
                L += [f"train_offline failed: {o['error']}", ""]
            else:
                L += [f"`train_offline --bag {g['run_dir']} --epochs {o['epochs']}` on that recording: "
                      f"{o['train']} train / {o['val']} validation transitions; validation 1-frame error (focus and "
                      f"relation objects) untrained {fmt(o['before']['pos_err_m'], 5)} m / "
                      f"{fmt(o['before']['vel_err_ms'], 4)} m/s, trained {fmt(o['after']['pos_err_m'], 5)} m / "
                      f"{fmt(o['after']['vel_err_ms'], 4)} m/s.", ""]
    L += ["## Files", "", "results.json (every number, per-run configs `config` = AgentConfig.to_dict(), seeds, curves; "
          "`python scripts/reproduce.py --render <this folder>` re-renders this report from it), "
          "table1.csv, " + ", ".join(figs) + ".", ""]
    (out / "REPORT.md").write_text("\n".join(L))


def _seed_text(spec) -> str:
    if isinstance(spec, dict):
        groups: dict = {}
        for key, seeds in spec.items():
            groups.setdefault(tuple(seeds), []).append(key)
        return "; ".join(f"{list(seeds)} on " + ", ".join(k.replace("_objects", "") for k in keys)
                         for seeds, keys in groups.items())
    return str(list(spec))


def _caps(caps: dict) -> str:
    return ", ".join(f"{SCENE_LABEL[s]}/{a}: {caps[f'{s}/{a}']}" for s, a in CONFIGS if f"{s}/{a}" in caps)


def machine() -> dict:
    from common import machine_info

    return machine_info()


def git_info() -> dict:
    from common import git

    def g(*a):
        return git(*a, cwd=ROOT)
    core = "ros_ws/src/intuphys_agent/intuphys_agent/core"
    dirty = g("status", "--porcelain", "--", core)
    return {"commit": g("rev-parse", "--short", "HEAD"), "core_commit": g("log", "-1", "--format=%h", "--", core),
            "core_dirty": bool(dirty), "core_status": dirty}


def _seeds(spec, key) -> list:
    return spec[key] if isinstance(spec, dict) else spec


def jobs_of(prof: dict) -> list[dict]:
    jobs = []
    budget = prof["run_budget_s"]

    def loop(kind, key, seed, cap, overrides=None, **extra):
        jobs.append({"selector": "agent", "kind": kind, "overrides": overrides or {}, "scene": key[0],
                     "actions": key[1], "seed": seed, "cap": min(75000, cap), "budget_s": budget, **extra})

    for key in CONFIGS:
        seeds = prof["seeds"][:1] if prof.get("quick_single_seed") and key != ("three_objects", "27") else prof["seeds"]
        for seed in seeds:
            loop("agent", key, seed, prof["agent_caps"][key], evaluate=key[1] == "27", gen_count=prof["gen_count"],
                 gen_seed=prof["gen_seed"])
        if key in prof["paper_caps"]:
            for seed in _seeds(prof["paper_seeds"], key):
                loop(PAPER_KIND, key, seed, prof["paper_caps"][key], paper_overrides())
        if key in prof["paper_own_caps"]:
            for seed in _seeds(prof["paper_own_seeds"], key):
                loop(PAPER_OWN_KIND, key, seed, prof["paper_own_caps"][key], paper_overrides(graph=True))
        if key in prof["ablation_caps"]:
            for kind, (_, overrides) in ABLATIONS.items():
                for seed in _seeds(prof["ablation_seeds"], key):
                    loop(kind, key, seed, prof["ablation_caps"][key], overrides)
        for seed in prof["eps_seeds"]:
            jobs.append({"selector": "epsilon_greedy", "scene": key[0], "actions": key[1], "seed": seed,
                         "cap": min(75000, prof["eps_caps"][key]), "budget_s": budget})
        for sel in ("random", "ucb1", "sweep"):
            for seed in prof["baseline_seeds"]:
                jobs.append({"selector": sel, "scene": key[0], "actions": key[1], "seed": seed,
                             "cap": prof["baseline_cap"], "budget_s": budget})
    jobs.append({"selector": "agent", "kind": "nonstationary", "scene": prof["ns_scene"], "actions": "9", "seed": 0,
                 "mode": "non_stationary", "cap": prof["ns_interactions"], "budget_s": max(budget, 60),
                 "stop_at_full": False, "nonstationary": True, "ns_cases": prof["ns_cases"], "ns_seed": prof["ns_seed"]})
    # Coverage in the non-stationary problem, our target against the paper's (DQNConfig.ns_target).
    for kind, (_, overrides) in NS_KINDS.items():
        for seed in prof["ns_cov_seeds"]:
            jobs.append({"selector": "agent", "kind": kind, "overrides": overrides, "scene": prof["ns_scene"],
                         "actions": "9", "seed": seed, "mode": "non_stationary", "cap": prof["ns_cov_cap"],
                         "budget_s": budget})
    return jobs


def job_seconds(j: dict) -> float:
    """Guessed wall time of one job: our agent covers in about 1.2-1.5 K; the other loop runs mostly
    run to their caps (the paper's method faster per interaction); the count-based ones take no time."""
    if j["selector"] not in ("agent", "epsilon_greedy"):
        return 0.0
    kind = j.get("kind", j["selector"])
    if j.get("mode", "stationary") != "stationary":
        return min(j["budget_s"], j["cap"] / 40) + 5
    # Coverage stops a run: ours at about 1.5 K, the paper's method at 5-11 K (3 objects, 2026-12-15).
    k = K_of(j["scene"], j["actions"])
    n = min(j["cap"], 1.5 * k if kind == "agent" else 12 * k if kind.startswith("paper") else j["cap"])
    speed = SPEED[j["scene"]] * (PAPER_SPEEDUP if kind.startswith("paper") else 1)
    return min(j["budget_s"], n / speed) + 5


def expected_seconds(prof: dict, jobs: list[dict]) -> float:
    work = sum(job_seconds(j) for j in jobs)
    return work / prof["workers"] + (60 if prof["graph"] else 0) + 20


def render(results: dict, out: pathlib.Path) -> None:
    """Aggregate the raw runs of results and write every derived file: table1.csv, the figures,
    results.json (with the aggregates) and REPORT.md. `--render DIR` reruns it on a committed report."""
    aggregate(results)
    figs = figures(results, out)
    results["figures"] = figs
    with open(out / "table1.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(TABLE1_COLUMNS)
        w.writerows(table1_rows(results))
    (out / "results.json").write_text(json.dumps(results, indent=1, default=_jsonable))
    write_report(results, out, figs)


def _settings(prof: dict) -> dict:
    def keyed(v):
        return {f"{s}/{a}": x for (s, a), x in v.items()} if isinstance(v, dict) else v
    return {k: keyed(v) for k, v in prof.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="the quick profile (minutes)")
    g.add_argument("--tiny", action="store_true", help="the test profile (under a minute, numbers meaningless)")
    g.add_argument("--render", type=pathlib.Path, metavar="DIR",
                   help="rerun no experiment: re-aggregate DIR/results.json and rewrite DIR's report and figures")
    ap.add_argument("--out", type=pathlib.Path, help="output folder [reports/<date>]")
    ap.add_argument("--workers", type=int, help="parallel processes [2]")
    ap.add_argument("--no-graph", action="store_true", help="skip the real ROS graph check")
    args = ap.parse_args(argv)
    if args.render:
        results = json.loads((args.render / "results.json").read_text())
        render(results, args.render)
        print(f"reproduce: rendered {args.render / 'REPORT.md'} from its results.json", flush=True)
        return 0
    name = "tiny" if args.tiny else "quick" if args.quick else "full"
    prof = dict(PROFILES[name])
    if args.workers:
        prof["workers"] = args.workers
    if args.no_graph:
        prof["graph"] = 0
    started = datetime.datetime.now()
    out = args.out or ROOT / "reports" / started.strftime("%Y-%m-%d")
    out.mkdir(parents=True, exist_ok=True)
    jobs = jobs_of(prof)
    git_start = git_info()  # the workers import the core now: this is the code the tables ran
    est = expected_seconds(prof, jobs)
    print(f"reproduce: {name} profile, {len(jobs)} jobs on {prof['workers']} processes; expected run time about "
          f"{est / 60:.0f} min on a 2-vCPU machine (profile budget ~{prof['expected_min']} min); output {out}",
          flush=True)
    t0 = time.perf_counter()
    # Longest first, so the two processes finish together.
    order = sorted(jobs, key=lambda j: -job_seconds(j))
    runs = []
    ctx = mp.get_context("spawn")
    # Each run as it ends: a run that breaks the pipeline later loses nothing already computed.
    partial = open(out / "runs.partial.jsonl", "w")
    with ctx.Pool(prof["workers"]) as pool:
        for r in pool.imap_unordered(run_job, order):
            runs.append(r)
            partial.write(json.dumps(r, default=_jsonable) + "\n")
            partial.flush()
            if r["kind"] in LOOP_KINDS or "error" in r:
                what = r.get("error") or (f"{r['stopped']} at {r['interactions']} interactions, coverage "
                                          f"{r['coverage']:.3f}, {r['seconds']:.0f} s")
                print(f"  [{time.perf_counter() - t0:6.0f} s] {r['kind']} {r['scene']}/{r['actions']} "
                      f"seed {r['seed']}: {what}", flush=True)
    partial.close()
    runs.sort(key=lambda r: (r["kind"], r["scene"], r["actions"], r["seed"], r.get("mode", "")))
    ns_runs = [r for r in runs if r["kind"] == "nonstationary"]
    table_runs = [r for r in runs if r["kind"] != "nonstationary"]
    results = {"profile": name, "command": " ".join(["scripts/reproduce.py", *(argv if argv is not None
                                                                               else sys.argv[1:])]),
               "started": started.isoformat(timespec="seconds"), "machine": machine(), "git": git_start,
               "git_end": git_info(), "settings": _settings(prof),
               "variants": {"paper_preset": paper_overrides(), "paper_preset_graph": paper_overrides(graph=True),
                            "ablations": {k: {"label": v[0], "overrides": v[1]} for k, v in ABLATIONS.items()},
                            "ns": {k: {"label": v[0], "overrides": v[1]} for k, v in NS_KINDS.items()}},
               "paper": {"source": PAPER_SOURCE, "table1": {f"{s}/{a}": v for (s, a), v in PAPER_TABLE1.items()},
                         "prediction_error": PAPER_PRED, "nonstationary": PAPER_NS},
               "runs": table_runs}
    if ns_runs:
        r = ns_runs[0]
        results["nonstationary"] = {"scene": r["scene"], "seed": r["seed"], "interactions": r.get("interactions"),
                                    "seconds": r.get("seconds"), "config": r.get("config"),
                                    **({"rollout": r["rollout"]} if "rollout" in r else {"error": r.get("error")})}
    if prof["graph"]:
        print("  graph check: the real ROS graph and train_offline", flush=True)
        results["graph"] = graph_check(prof["graph"], out, prof["offline_epochs"])
    results["finished"] = datetime.datetime.now().isoformat(timespec="seconds")
    results["wall_s"] = time.perf_counter() - t0
    (out / "results.json").write_text(json.dumps(results, indent=1, default=_jsonable))  # raw, before rendering
    (out / "runs.partial.jsonl").unlink()
    render(results, out)
    print(f"reproduce: done in {results['wall_s'] / 60:.1f} min; report {out / 'REPORT.md'}", flush=True)
    print(markdown_table(TABLE1_COLUMNS, table1_rows(results)), flush=True)
    return 0


def _jsonable(o):
    from common import jsonable

    return jsonable(o)


if __name__ == "__main__":
    sys.exit(main())
