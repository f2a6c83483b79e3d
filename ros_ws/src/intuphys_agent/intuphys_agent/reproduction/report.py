"""The report: the one formatting rule for numbers (`fmt`), the table cells and rows, REPORT.md, and
`render`, which re-derives every file of a report folder from its raw runs (aggregation, figures,
table1.csv, results.json, REPORT.md). `--render DIR` reruns it on a committed report."""
from __future__ import annotations

import csv
import json
import math
import pathlib
import subprocess

import numpy as np

from .aggregation import aggregate
from .figures import figures
from .provenance import CORE, ROOT, jsonable
from .study import (ABLATION, CONFIGS, K_of, NS_KINDS, PAPER_KIND, PAPER_NS, PAPER_OWN_KIND, PAPER_PRED,
                    PAPER_SOURCE, PAPER_TABLE1, SCENE_LABEL, THREE)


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
    ("the decoders predict the whole change of position and velocity (Position & Velocity Decoders)",
     "they predict the residual over an analytic free-flight model (`predictor.prior: free_flight`: impulse / "
     "mass, gravity, floor friction, no contacts)", "prior",
     "docs/bench/transfer_prior.json (the transfer sets) and docs/bench/default_prior.json (Table 1 with and "
     "without it); not an ablation of this report"),
]


def _agent_prior(results: dict) -> str:
    """predictor.prior of the run's agent (reports before the field existed ran without one)."""
    for r in results.get("runs", []):
        if r.get("kind") == "agent" and "config" in r:
            return r["config"].get("predictor", {}).get("prior", "none")
    return "none"


def deviation_rows(results: dict) -> list[list[str]]:
    rows = []
    for paper, ours, kind, why in DEVIATIONS:
        if kind == "prior":  # a deviation only of runs that had it
            if _agent_prior(results) != "none":
                rows.append([paper, ours, why])
            continue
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
        names = subprocess.run(["git", "diff", "--name-only", a["core_commit"], b["core_commit"], "--", CORE],
                               cwd=ROOT, capture_output=True, text=True, timeout=20).stdout.split()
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
         f"Seeds: ours {prof['seeds']}; the paper's method {seed_text(prof['paper_seeds'])}; with its own "
         f"encoder {seed_text(prof['paper_own_seeds'])}; epsilon-greedy {prof['eps_seeds']}; "
         f"random/UCB1/sweep {prof['baseline_seeds']} (cap {prof['baseline_cap']}). "
         "Cells: mean ± sample sd of the interaction count at which action coverage first reached 1 (the paper's "
         "metric: an action counts once every (focus, relation) pair has done it), over the seeds that reached it, "
         "its ratio to K, and how many seeds reached it. Each seed that did not is listed on its own, as "
         "'seed s: action coverage / fraction of (focus, relation, action) triples tried, at the interaction "
         "count where it stopped'. Interaction caps (the paper's is 75000; lower caps are this profile's CPU "
         f"budget): ours {caps_text(prof['agent_caps'])}; the paper's method {caps_text(prof['paper_caps'])}; with its "
         f"own encoder {caps_text(prof['paper_own_caps'])}; epsilon-greedy {caps_text(prof['eps_caps'])}. Every run also "
         f"stops after {prof['run_budget_s']} s of wall time ('wall budget').", "",
         f"Paper column: {PAPER_SOURCE}.", "",
         markdown_table(TABLE1_COLUMNS, table1_rows(results)), ""]
    errs = [f"{r['kind']} {r['scene']}/{r['actions']} seed {r['seed']}: {r['error']}" for r in results["runs"]
            if "error" in r]
    if errs:
        L += ["Runs that failed: " + "; ".join(errs) + ".", ""]
    L += ["## What each change from the paper does (3-object scene)", "",
          f"Each row is our agent with one change (one idea; two fields where the idea needs both), seeds "
          f"{seed_text(prof['ablation_seeds'])}, caps {caps_text(prof['ablation_caps'])}; the last rows are the paper's "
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


def seed_text(spec) -> str:
    if isinstance(spec, dict):
        groups: dict = {}
        for key, seeds in spec.items():
            groups.setdefault(tuple(seeds), []).append(key)
        return "; ".join(f"{list(seeds)} on " + ", ".join(k.replace("_objects", "") for k in keys)
                         for seeds, keys in groups.items())
    return str(list(spec))


def caps_text(caps: dict) -> str:
    return ", ".join(f"{SCENE_LABEL[s]}/{a}: {caps[f'{s}/{a}']}" for s, a in CONFIGS if f"{s}/{a}" in caps)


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
    (out / "results.json").write_text(json.dumps(results, indent=1, default=jsonable))
    write_report(results, out, figs)

