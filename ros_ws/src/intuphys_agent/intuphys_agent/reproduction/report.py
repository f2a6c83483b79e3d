"""The report: the one formatting rule for numbers (`fmt`), the table cells and rows, REPORT.md, and
`render`, which re-derives every file of a report folder from its raw runs (aggregation, figures,
table1.csv, results.json, REPORT.md). `--render DIR` reruns it on a committed report.

Table 1 puts side by side what ran here, in one simulator: the paper's method (the `paper` preset), uniform
random and ours, with the ratios between them; the paper's published numbers are a reference column
(issue 41). The U of the paper's method, its silences and our deviations each get a table of their own."""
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
from .study import (
    ABLATION,
    CONFIGS,
    NS_ALL,
    PAPER_KIND,
    PAPER_NS,
    PAPER_OWN_KIND,
    PAPER_PRED,
    PAPER_SOURCE,
    PAPER_TABLE1,
    PAPER_U,
    SCENE_LABEL,
    SILENCES,
    THREE,
    U_KINDS,
    K_of,
)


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


def _counts(s: dict) -> list[int]:
    """Each seed's interactions to full coverage, or where it stopped without (a lower bound of it)."""
    failed = {f["seed"]: f["interactions"] for f in s["failed"]}
    reached = iter(s["full_at"])  # the seeds that reached it, in seed order
    return [failed[seed] if seed in failed else next(reached) for seed in s["seeds"]]


def ratio_cell(num: dict, den: dict) -> str:
    """num's mean interactions to full coverage over den's: 'x' where every seed of both reached it; '>= x'
    where some of num's did not (counted at their stop, a lower bound); '-' where den's did not or none ran."""
    if not num.get("n") or not den.get("n") or den["reached"] < den["n"] or not den["mean"]:
        return "-"
    r = float(np.mean(_counts(num))) / den["mean"]
    if num["reached"] == num["n"]:
        return f"{fmt(r, 2)}x"
    return f"≥ {fmt(r, 2)}x ({num['n'] - num['reached']} not reached)"


def coverage_at_stop(s: dict) -> str:
    if not s.get("n"):
        return "-"
    return f"{fmt(s['coverage_mean'], 3)} ± {fmt(s['coverage_sd'], 3)} at {fmt(int(np.mean(s['stopped_at'])))}"


TABLE1_COLUMNS = ["Scene", "|A|", "K = N(N-1)|A|", "The paper's method (preset `paper`), here", "Uniform random, here",
                  "Ours, here", "paper's method / ours", "random / ours", "paper's method / random",
                  "The paper's method: action coverage at stop (mean ± sd, at mean interactions)",
                  "Reference: published (Choi & Yoon 2019, Table 1; another environment)"]


def table1_rows(results: dict) -> list[list[str]]:
    rows = []
    for key in CONFIGS:
        t = results["table1"][f"{key[0]}/{key[1]}"]
        p, rnd, ours = t[PAPER_KIND], t["random"], t["agent"]
        rows.append([SCENE_LABEL[key[0]], key[1], str(t["K"]), cell(p), cell(rnd), cell(ours), ratio_cell(p, ours),
                     ratio_cell(rnd, ours), ratio_cell(p, rnd), coverage_at_stop(p), paper_cell(key)])
    return rows


OTHER_COLUMNS = ["Scene", "|A|", "Paper's method, DQN's own encoder (as in the graph)",
                 "Ours: action coverage at stop, mean ± sd over seeds", "epsilon-greedy",
                 "UCB1 / tabular sweep (= K by construction)"]


def other_rows(results: dict) -> list[list[str]]:
    rows = []
    for key in CONFIGS:
        t = results["table1"][f"{key[0]}/{key[1]}"]
        ucb, sweep = t["ucb1"], t["sweep"]
        rows.append([SCENE_LABEL[key[0]], key[1], cell(t[PAPER_OWN_KIND]),
                     f"{fmt(t['agent']['coverage_mean'], 3)} ± {fmt(t['agent']['coverage_sd'], 3)}"
                     if t["agent"]["n"] else "-", cell(t["epsilon_greedy"]),
                     f"{fmt(ucb['mean'])} / {fmt(sweep['mean'])}" if ucb["reached"] and sweep["reached"]
                     else f"{cell(ucb)} / {cell(sweep)}"])
    return rows


def reference_sentence(results: dict) -> str:
    """Why the published column is a reference and not a column of the comparison, with what this run shows."""
    beaten = []
    for key in CONFIGS:
        p = PAPER_TABLE1[key]
        rnd = results["table1"][f"{key[0]}/{key[1]}"]["random"]
        if p["sd"] is not None and rnd["n"] and rnd["reached"] == rnd["n"] and rnd["mean"] < p["interactions"]:
            beaten.append(f"{SCENE_LABEL[key[0]]} / {key[1]} ({fmt(rnd['mean'])} against {p['interactions']})")
    return ("The published numbers are not of this environment: the paper's scene layouts are not recoverable (its "
            "figure of them is empty), so this project's are its own, and the interactions a method needs depend on "
            "the layout and the simulator as much as on the method"
            + (f" - here uniform random, which ignores the physics, needs fewer interactions than the published agent "
               f"on {len(beaten)} of the 5 configurations the paper reports a count for: " + "; ".join(beaten)
               if beaten else "") + ". So the comparison is made between the columns run here.")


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
    for label, key in (("ours", "prediction_error"), ("the paper's method", "prediction_error_paper")):
        for scene, g in results.get(key, {}).items():
            for i, k in enumerate(g["k"]):
                rows.append([label, SCENE_LABEL[scene], str(k), fmt(g["pos_err_m"][i], 5), fmt(g["pos_err_sd_m"][i], 5),
                             fmt(g["vel_err_ms"][i], 4), fmt(g["vel_err_sd_ms"][i], 4),
                             fmt(g["pos_err_pushed_m"][i], 5), fmt(g["vel_err_pushed_ms"][i], 4),
                             str(g["n_predictors"])])
    return rows


GEN_COLUMNS = ["Predictor of", "Scene", "focus objects k", "position error [m]", "sd over predictors [m]",
               "velocity error [m/s]", "sd [m/s]", "pushed objects: position [m]", "pushed: velocity [m/s]",
               "predictors"]


def rollout_rows(ns: dict) -> list[list[str]]:
    r = ns["rollout"]
    return [[str(h), fmt(r["pos_err_m"][i], 4), fmt(r["pos_err_sd_m"][i], 4), fmt(r["pos_err_focus_m"][i], 4),
             fmt(r["vel_err_ms"][i], 3), fmt(r["interpenetration_pred"][i], 3), fmt(r["interpenetration_true"][i], 3)]
            for i, h in enumerate(r["horizons"])]


ROLLOUT_COLUMNS = ["frames", "position error [m]", "sd over cases [m]", "focus object [m]", "velocity error [m/s]",
                   "predicted frames interpenetrating", "ground truth interpenetrating"]


def ns_rows(results: dict) -> list[list[str]]:
    ns = results.get("ns_coverage", {})
    return [[NS_ALL[k][0], cell(s), ", ".join(f"{x}" for x in s["full_at"]) or "-"]
            for k, s in ns.items() if s["n"] and k in NS_ALL]




def _u_text(u: float) -> str:
    return f"{u:.3g}".replace("e+", "e")


def _u_of(results: dict, kind: str):
    v = results.get("variants", {}).get("u", {}).get(kind)
    return v["U"] if v else U_KINDS[kind][1]


def _per_seed(s: dict) -> str:
    if not s.get("n"):
        return "-"
    failed = {f["seed"]: f for f in s["failed"]}
    reached = iter(s["full_at"])

    def one(seed):
        if seed not in failed:
            return str(next(reached))
        return f"not by {failed[seed]['interactions']} (coverage {fmt(failed[seed]['coverage'], 3)})"
    return ", ".join(f"{seed}: {one(seed)}" for seed in s["seeds"])


U_COLUMNS = ["U", "3-object / 27", "3-object / 75", "3-object / 27, per seed", "3-object / 75, per seed"]


def u_rows(results: dict) -> list[list[str]]:
    """The paper's method with each U (issue 41's sensitivity table), ordered by U; the preset's own U is the
    paper's-method row; the running max last."""
    preset_u = results.get("variants", {}).get("paper_preset", {}).get("motivator.fixed_value", PAPER_U)
    rows = [(_u_of(results, k), U_KINDS[k][0] if k not in results.get("variants", {}).get("u", {})
             else results["variants"]["u"][k]["label"], k) for k in U_KINDS]
    rows.append((preset_u, f"U = {_u_text(preset_u)} (the rule; the preset)", PAPER_KIND))
    rows.sort(key=lambda x: math.inf if x[0] is None else x[0])
    out = []
    for _, label, kind in rows:
        row = [label]
        cells = [results["table1"][f"{k[0]}/{k[1]}"].get(kind, {"n": 0, "errors": []}) for k in THREE]
        if not any(c.get("n") for c in cells):
            continue
        out.append(row + [cell(c) for c in cells] + [_per_seed(c) for c in cells])
    return out


SILENCE_COLUMNS = ["Variant of the paper's method", "Changed from the preset", "3-object / 27", "/ preset",
                   "3-object / 75", "/ preset"]


def silence_rows(results: dict) -> list[list[str]]:
    """The paper's method with one silence filled the other way, against the preset (3-object configurations)."""
    variants = results.get("variants", {}).get("silences", {})
    rows = []
    for kind in [PAPER_KIND, *variants]:
        label = "The paper's method (preset `paper`)" if kind == PAPER_KIND else variants[kind]["label"]
        changed = "-" if kind == PAPER_KIND else ", ".join(
            f"`{f} = {x}`" for f, x in variants[kind]["overrides"]["3 objects"].items())
        row = [label, changed]
        for key in THREE:
            t = results["table1"][f"{key[0]}/{key[1]}"]
            s = t.get(kind, {"n": 0, "errors": []})
            row += [cell(s), "1x" if kind == PAPER_KIND else ratio_cell(s, t[PAPER_KIND])]
        if kind == PAPER_KIND or any(results["table1"][f"{k[0]}/{k[1]}"].get(kind, {}).get("n") for k in THREE):
            rows.append(row)
    return rows




def _cfg(results: dict) -> dict:
    """The predictor config of the run's agent ({} for reports older than the config in every run)."""
    for r in results.get("runs", []):
        if r.get("kind") == "agent" and "config" in r:
            return r["config"].get("predictor", {})
    return {}


def _has_prior(results):
    return _cfg(results).get("prior", "none") != "none"


def _has_contact(results):
    return _cfg(results).get("contact", "none") != "none"


def _has_margin(results):
    for r in results.get("runs", []):
        if r.get("kind") == "agent" and "config" in r:
            return bool(r["config"].get("dqn", {}).get("untried_margin", 0.0))
    return False


def _has_carried_spin(results):
    p = _cfg(results)
    return p.get("prior_spin") == "carried" and (p.get("prior", "none") != "none" or p.get("contact", "none") != "none")


# Every deviation of ours from the paper: (what the paper says, what we do, the ablation kind that measures
# it or None, what to say where it is not measured (None: 'not run'), whether the run's agent has it (None:
# always)). The measured effect is read from the run (deviation_rows); a row of a deviation the run's agent
# did not have is left out (a report from before it existed).
DEVIATIONS = [
    ("Normalized Q: a softmax over each (i, r)'s |A| actions, in [0, 1] (Eq. normQ)",
     "a softmax over all N(N-1)|A| choices, times n: an untried choice sits at 1", "abl_softmax", None, None),
    ("U = infinity (Experiment Setup), which makes every R zero; R in [0, 1] (Eq. normR)",
     "U = the running max of the loss, capped at 10x the second largest (`motivator.outlier_ratio`)",
     "abl_fixed_u", None, None),
    ("updates per interaction: not given", "5 DQN updates per interaction (1 for the predictor)", "abl_one_update",
     None, None),
    ("past experiences sampled uniformly (Replay Buffers)", "the newest sample in every batch of both networks "
     "(combined experience replay)", "abl_uniform", None, None),
    ("no activation named; no penalty", "SiLU units and a penalty 0.01 x the spread of the Q logits",
     ABLATION, None, None),
    ("initialisation: not given", "the Q head's last layer at zero (every choice starts equal; ties go to the "
     "first index)", "abl_init", None, None),
    ("the DQN takes R_obj_i and s_obj_i from the relation encoder (Deep Q Network)",
     "the DQN has its own relation encoder (32-d), trained by the DQN loss", "abl_encoder", None, None),
    ("the predictor is trained on the loss formula, in physical units (the text says 'MSE')",
     "trained on ||dpos error|| / 0.05 m + ||dvel error|| / 3 m/s (position weighted 60:1 against the "
     "physical loss); the reward uses the paper's loss", "abl_train_loss", None, None),
    ("non-stationary target min(1, R + gamma max Q') (Eq. dqn)",
     "1 - (1 - R)(1 - gamma min(1, max Q')): never 1 while R < 1", "ns", None, None),
    ("gradient clipping: not mentioned", "the predictor's gradient norm clipped at 10", "abl_grad_clip",
     "not measured by this report", None),
    ("decoder input: s_i and r_ij (the action input is left implicit)",
     "also the force on i and on the partner j; the encoder also gets the displacement p_j - p_i", None,
     "architecture: without them the relation object's motion cannot be predicted (README)", None),
    ("floor friction and restitution: not given", "friction 0.5, restitution 0 (intuphys_sim scenes)", None,
     "not measured (every method here runs the same simulator)", None),
    ("the decoders predict the whole change of position and velocity (Position & Velocity Decoders)",
     "they predict the residual over an analytic free-flight model (`predictor.prior: free_flight`: impulse / "
     "mass, gravity, floor friction, no contacts)", "abl_prior",
     "docs/bench/transfer_prior.json (the transfer sets) and docs/bench/default_prior.json (Table 1 with and "
     "without it); not an ablation of this report", _has_prior),
    ("the decoders take s_i and r_ij (Position & Velocity Decoders)",
     "also, per pair, where a contact falls in the frame: both spheres swept along their free-flight motion, the "
     "smallest gap, when it falls, the gap at the end, the closing speed (`predictor.contact: sweep`)",
     "abl_contact", "docs/bench/default_contact.json; not an ablation of this report", _has_contact),
    ("the object state has no spin (Eq. 1)", "the free-flight prior carries a spin state from frame to frame "
     "(`predictor.prior_spin: carried`); stationary transitions start at rest, where it is the same as rolling",
     "abl_spin", "docs/bench/transfer_ns_carried.json (rollouts); not an ablation of this report", _has_carried_spin),
    ("the greedy choice is the argmax of the normalized Q (Eq. argmaxa)", "an untried triple is taken before a "
     "tried one whose normalized Q leads by less than `dqn.untried_margin` (0.2)", None,
     "docs/bench/table1_margin.json against docs/bench/table1_tail.json (Table 1's seeds with and without it); "
     "not an ablation of this report", _has_margin),
]


def _effect(results: dict, kind: str | None, fallback: str | None) -> str:
    if kind == "ns":
        ns = results.get("ns_coverage", {})
        a, b = ns.get("ns_saturating"), ns.get("ns_clipped")
        return (f"non-stationary, 3 objects / 9 actions: the paper's target {cell(b)} vs ours {cell(a)}"
                if a and b and a["n"] and b["n"] else fallback or "not run")
    if kind is None:
        return fallback
    parts = []
    for key in THREE:
        t = results["table1"][f"{key[0]}/{key[1]}"]
        if t.get(kind, {}).get("n"):
            parts.append(f"{SCENE_LABEL[key[0]]} / {key[1]}: {_vs_ours(t[kind], t['agent'])}")
    if parts:
        return "undoing it: " + "; ".join(parts) + " (interactions to full coverage, relative to ours)"
    return fallback or "not run"


def deviation_rows(results: dict) -> list[list[str]]:
    rows = []
    for paper, ours, kind, fallback, present in DEVIATIONS:
        if present is not None and not present(results):
            continue
        rows.append([paper, ours, _effect(results, kind, fallback)])
    return rows


DEVIATION_COLUMNS = ["The paper", "Ours", "Measured effect (this run)"]

# The paper's silences (and its U), each as the preset fills it, with what this run measures of it: the
# paper's method with the silence filled the other way (SILENCES), gamma in the non-stationary problem, the
# U-sensitivity table. The preset's basis of each field (core/presets.py) is its text.
SILENCE_MEASURES = {"dqn.batch_size": "paper_batch_per_object", "buffers.prediction_capacity": "paper_buffer_2p5e6",
                    "dqn.lr": "paper_dqn_lr", "dqn.gamma": "ns_paper_gamma", "motivator.fixed_value": "u",
                    "motivator.upper_bound": "u"}


def paper_silence_rows(results: dict) -> list[list[str]]:
    from intuphys_agent.core.presets import PAPER

    preset = results.get("variants", {}).get("paper_preset", {})
    rows = []
    for field, setting in PAPER.items():
        if not setting.basis.startswith(("silence", "contradiction")) and field not in SILENCE_MEASURES:
            continue
        value = preset.get(field, setting.value)
        value = _u_text(value) if field == "motivator.fixed_value" else value
        if field == "buffers.prediction_capacity":
            value = "200000 as run (2.5e6 the paper's)"
        kind = SILENCE_MEASURES.get(field)
        if kind == "u":
            u = [r for r in u_rows(results)]
            effect = (f"the U-sensitivity table ({len(u)} values of U)" if u else "not run")
        elif kind == "ns_paper_gamma":
            ns = results.get("ns_coverage", {})
            a, b = ns.get("ns_paper"), ns.get("ns_paper_gamma")
            effect = (f"non-stationary, 3 objects / 9 actions, the paper's method: gamma 0.99 {cell(b)} vs 0.9 "
                      f"{cell(a)}" if a and b and a["n"] and b["n"] else "not run")
        elif kind:
            parts = []
            for key in THREE:
                t = results["table1"][f"{key[0]}/{key[1]}"]
                if t.get(kind, {}).get("n"):
                    parts.append(f"{SCENE_LABEL[key[0]]} / {key[1]}: {cell(t[kind])}, "
                                 f"{ratio_cell(t[kind], t[PAPER_KIND])} of the preset")
            effect = (SILENCES[kind][0] + ": " + "; ".join(parts)) if parts else "not run"
        else:
            effect = "not measured by this run"
        rows.append([f"`{field}`", str(value), setting.basis, effect])
    return rows


PAPER_SILENCE_COLUMNS = ["Field", "The preset", "Basis (core/presets.py)", "Measured effect (this run)"]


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


def _parts_text(results: dict) -> str:
    parts = results.get("parts") or []
    if len(parts) < 2:
        return ""
    def one(i, p):
        wall = p.get("wall_s", p.get("wall_s_so_far"))
        return (f"part {i + 1} from {p['started'].replace('T', ' ')}, {fmt((wall or 0) / 60, 1)} min"
                f"{'' if 'wall_s' in p else ' so far'}, git {p['git']['commit']} (core {p['git']['core_commit']}), "
                f"{p.get('runs', '?')} runs")
    return " Run in parts (`--resume`): " + "; ".join(one(i, p) for i, p in enumerate(parts)) + "."


def _missing_text(results: dict) -> list[str]:
    part = results.get("partial")
    if not part:
        return []
    groups: dict = {}
    for kind, scene, actions, seed, mode in part["missing"]:
        groups.setdefault((kind, scene, actions), []).append(seed)
    lines = [f"- {kind} {SCENE_LABEL.get(scene, scene)} / {actions}: seeds {seeds}"
             for (kind, scene, actions), seeds in groups.items()]
    return ["## Runs not finished yet", "",
            f"This report is partial: {part['done']} of {part['jobs']} runs of the sweep have finished; the cells "
            "above are over the seeds that have. The sweep goes on with `scripts/reproduce.py --resume <this folder>` "
            "(in the order of the issue's priorities). Still to run:", "", *lines, ""]


def write_report(results: dict, out: pathlib.Path, figs: list[str]) -> None:
    prof = results["settings"]
    m = results["machine"]
    partial = results.get("partial")
    cpu = results.get("cpu_s")
    L = [f"# Reproduction of Choi & Yoon (2019): {results['profile']} profile"
         + (f" (partial: {partial['done']} of {partial['jobs']} runs)" if partial else ""), "",
         f"Run {results['started']} to {results['finished']}, wall time {fmt(results['wall_s'] / 60, 1)} min"
         + (f" ({fmt(cpu / 3600, 2)} CPU hours in the runs, the sum of each run's process CPU time)" if cpu else "")
         + f", on {m['cpu']} ({m['nproc']} CPUs, shared with other work: wall times are not speeds), {m['platform']}; "
         f"torch {m['torch']}, pybullet {m['pybullet']}; "
         f"git {results['git']['commit']} (core {results['git']['core_commit']}"
         f"{', working tree differs in core/' if results['git']['core_dirty'] else ''}) at the start"
         + _core_changes(results) + "." + _parts_text(results),
         f"Command: `{results['command']}`. Every number below was produced by this run (results.json); "
         "the paper's numbers are labelled as such, with their source.", "",
         "Method: the many-seed runs use the no-ROS loop (`core.agent.run_loop` driving the pybullet `World`), "
         "the same library the ROS nodes run; the graph check below runs the real ROS graph once. "
         "**The paper's method** is the `paper` preset (`core/presets.py`: every field as the paper writes it, "
         "each contradiction and silence named there, U by the rule of the U section below), run in two forms: "
         "with the DQN on the predictor's relation encoder, as the paper describes, and with the DQN's own encoder, "
         "which is what the ROS graph can run (`preset:=paper`). Uniform random, UCB1 and the tabular sweep run on "
         "the coverage matrix alone, with reward 0: their choices do not depend on the physics or the predictor "
         "before full coverage (UCB1 tries every untried triple first), so UCB1 and the sweep take exactly K by "
         "construction. Epsilon-greedy (raw Q, epsilon 0.1) runs the full DQN + predictor loop.", "",
         "## Table 1: interactions to full action coverage (stationary), in one simulator", "",
         f"Seeds: ours {prof['seeds']}; the paper's method {seed_text(prof['paper_seeds'])}; with its own "
         f"encoder {seed_text(prof['paper_own_seeds'])}; epsilon-greedy {prof['eps_seeds']}; "
         f"random/UCB1/sweep {prof['baseline_seeds']} (cap {prof['baseline_cap']}). "
         "Cells: mean ± sample sd of the interaction count at which action coverage first reached 1 (the paper's "
         "metric: an action counts once every (focus, relation) pair has done it), over the seeds that reached it, "
         "its ratio to K, and how many seeds reached it. Each seed that did not is listed on its own, as "
         "'seed s: action coverage / fraction of (focus, relation, action) triples tried, at the interaction "
         "count where it stopped'. The ratio columns divide mean interactions to full coverage (a seed that did not "
         "reach it counts at its stop, so the ratio is then a lower bound, '≥'). Interaction caps (the paper's "
         f"stopping rule is 75000): ours {caps_text(prof['agent_caps'])}; the paper's method "
         f"{caps_text(prof['paper_caps'])}; with its own encoder {caps_text(prof['paper_own_caps'])}; epsilon-greedy "
         f"{caps_text(prof['eps_caps'])}. "
         + (f"Every run also stops after {prof['run_budget_s']} s of wall time ('wall budget')."
            if prof.get("run_budget_s") else "No wall-time guard: every run goes to full coverage or its cap."), "",
         markdown_table(TABLE1_COLUMNS, table1_rows(results)), "",
         f"Reference column: {PAPER_SOURCE}. " + reference_sentence(results), "",
         "Other methods run here:", "", markdown_table(OTHER_COLUMNS, other_rows(results)), ""]
    errs = [f"{r['kind']} {r['scene']}/{r['actions']} seed {r['seed']}: {r['error']}" for r in results["runs"]
            if "error" in r]
    if errs:
        L += ["Runs that failed: " + "; ".join(errs) + ".", ""]
    if results.get("retried_errors"):
        L += ["Runs that failed in an earlier part and were run again (`--resume`): " + "; ".join(
            f"{e['kind']} {e['scene']}/{e['actions']} seed {e['seed']}: {e['error']}"
            for e in results["retried_errors"]) + ".", ""]
    urows = u_rows(results)
    if urows:
        preset_u = results.get("variants", {}).get("paper_preset", {}).get("motivator.fixed_value", PAPER_U)
        L += ["## The paper's U, measured", "",
              "The paper sets U = infinity (Experiment Setup) and states R = phi(loss) / U in [0, 1] (Eq. normR). Any "
              "U at or above the largest loss keeps R in [0, 1]; what bounds U from above is the arithmetic the DQN "
              "trains in. The rule of the preset: U is the largest value for which no run's rewards are all read as 0 "
              "by the DQN. The actor buffer stores R in float32 and the DQN's steps flush denormals to zero, so any R "
              "below 2^-126 = 1.18e-38 is 0 there; the smallest largest loss of a run, over every configuration and "
              "seeds 0-4 (the first 200 interactions, where the untrained predictor's losses are largest; "
              "benchmarks/bench_paper_u.py, docs/bench/paper_u_rule.json), is 3.196, so U = 3.196 / 2^-126, rounded "
              f"down: {_u_text(preset_u)}. Each run's largest loss is kept in results.json (`largest_loss`). At this U "
              "every reward is below 1.2e-38, far below the float32 resolution of the normalized Q it is compared "
              "with (about 1/|A|, resolution ~1e-9), so the DQN sees the paper's U = infinity: its targets are 0 and "
              "the exploration is the normalization's alone. The rows below are the paper's method with U fixed at "
              "each value (every other field the preset's), and with U the plain running max of the loss, "
              f"to the paper's stopping rule; seeds {seed_text(prof.get('u_seeds', []))}, caps "
              f"{caps_text(prof.get('u_caps', {}))}.", "",
              markdown_table(U_COLUMNS, urows), ""]
        if "u_sensitivity.png" in figs:
            L += ["![U sensitivity](u_sensitivity.png)", ""]
    srows = silence_rows(results)
    if len(srows) > 1:
        L += ["## The paper's silences, filled the other way", "",
              "The paper's method with one silence (or one reading of the text) changed, every other field the "
              f"preset's; seeds {seed_text(prof.get('silence_seeds', []))}, caps "
              f"{caps_text(prof.get('silence_caps', {}))}. '/ preset': mean interactions to full coverage over the "
              "preset's.", "", markdown_table(SILENCE_COLUMNS, srows), ""]
    L += ["## What each change from the paper does (3-object scene)", "",
          f"Each row is our agent with one change (one idea; two fields where the idea needs both), seeds "
          f"{seed_text(prof['ablation_seeds'])}, caps {caps_text(prof['ablation_caps'])}; the last rows are the "
          "paper's method. '/ ours': the ratio of the mean interactions to full coverage to ours, where every seed "
          "of both reached it.", "", markdown_table(ABLATION_COLUMNS, ablation_rows(results)), "",
          "Every deviation of ours from the paper, with its measured effect where this run measures it:", "",
          markdown_table(DEVIATION_COLUMNS, deviation_rows(results)), "",
          "Every silence and contradiction of the paper, as the paper's method (the preset) fills it, with its "
          "measured effect where this run measures it:", "",
          markdown_table(PAPER_SILENCE_COLUMNS, paper_silence_rows(results)), ""]
    if ns_rows(results):
        L += ["### Non-stationary coverage: the paper's target against ours, and the paper's gamma", "",
              f"3-object scene, 9 xy actions (K = {K_of('three_objects', '9')}), non-stationary mode; ours seeds "
              f"{prof['ns_cov_seeds']}, cap {prof['ns_cov_cap']}; the paper's method seeds "
              f"{prof.get('ns_paper_seeds', [])}, cap {prof.get('ns_paper_cap', '-')}: interactions to full action "
              "coverage.", "",
              markdown_table(["Variant", "Interactions to full coverage", "per seed"], ns_rows(results)), ""]
    L += ["Coverage curves (coverage vs interactions, log axis; dotted: K; dashed: the paper's mean):", ""]
    L += [f"![{f}]({f})" for f in figs if f.startswith("coverage_")] + [""]
    L += ["## Prediction error vs focus objects pushed at once: ours and the paper's method", "",
          "What this measures: fit on the training pushes, not transfer. The set is generated by the simulator "
          "from the resting start state with the 27 actions of the action set: k random distinct focus objects, "
          f"each pushed with a random one of the 27 actions in the same frame, {prof['gen_count']} experiments per "
          f"k (seed {prof['gen_seed']}). The simulator is deterministic, so after full coverage every k = 1 push "
          "in it is one the agent trained on; k > 1 (several objects pushed at once) it never did. Error: L2 norm "
          "of predicted minus pybullet's position / velocity after one frame, mean over all objects (most of which "
          "were not pushed) and experiments, and separately over the pushed objects alone, then mean (sd) over the "
          "predictors trained with one focus object: the 27-action Table 1 runs of each scene, ours and the paper's "
          "method (the preset), each at its stopping point (full coverage or the cap; the paper's method's runs "
          "stop later, so its predictors trained on more interactions).", "", f"Paper: {PAPER_PRED}.", "",
          markdown_table(GEN_COLUMNS, generalization_rows(results)), ""]
    if "prediction_error.png" in figs:
        L += ["![prediction error](prediction_error.png)", ""]
    for key, who in (("nonstationary", "Our agent"), ("nonstationary_paper", "The paper's method (the preset)")):
        ns = results.get(key)
        if not (ns and "rollout" in ns):
            continue
        r = ns["rollout"]
        whose = "ours" if key == "nonstationary" else "the paper's method"
        L += [f"## Non-stationary problem: rollouts, {whose}", "",
              f"{who} trained in the non-stationary mode ({SCENE_LABEL[ns['scene']]} scene, 9 xy actions, 3 m x "
              f"3 m bounds, reset only when an object leaves them) for {ns['interactions']} interactions "
              f"(seed {ns['seed']}, {fmt(ns['seconds'])} s). Test: {r['cases']} simulator-generated cases (seed "
              f"{prof['ns_seed']}; {r['candidates']} candidate pushes tried) in which the push makes two spheres "
              "collide within its frame; the predictor rolls out from the case's state (push in frame 1) and is "
              "compared with pybullet. Interpenetration: a pair of spheres closer than r_i + r_j - "
              f"{fmt(r['tolerance_m'] * 1000, 0)} mm. Over all {max(r['horizons'])} predicted frames "
              f"{fmt(r['interpenetration_pred_all_frames'], 3)} of frames interpenetrate (ground truth "
              f"{fmt(r['interpenetration_true_all_frames'], 3)}); {fmt(r['cases_with_pred_interpenetration'], 3)} "
              "of cases interpenetrate at some frame.", "", f"Paper: {PAPER_NS}.", "",
              markdown_table(ROLLOUT_COLUMNS, rollout_rows(ns)), ""]
    if "nonstationary.png" in figs:
        L += ["![non-stationary](nonstationary.png)", ""]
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
    L += _missing_text(results)
    L += ["## Files", "", "results.json (every number, per-run configs `config` = AgentConfig.to_dict(), seeds, "
          "curves, each run's wall and CPU seconds; `python scripts/reproduce.py --render <this folder>` re-renders "
          "this report from it), table1.csv, " + ", ".join(figs) + ".", ""]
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
    (out / "results.json" if not results.get("partial") else out / "results.partial.json").write_text(
        json.dumps(results, indent=1, default=jsonable))
    write_report(results, out, figs)
