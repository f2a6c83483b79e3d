#!/usr/bin/env python3
"""Does what the predictor learns transfer? The generalization benchmark of issue 10.

    . scripts/env.sh && python benchmarks/bench_transfer.py            # full setting (~25 min, 2 workers)
    python benchmarks/bench_transfer.py --quick                        # a few minutes
    python benchmarks/bench_transfer.py --tiny --out /tmp/t.json       # seconds (tests; numbers meaningless)

Predictors are trained by the agent in the no-ROS loop (core.Agent + run_loop with the pybullet World, as
scripts/reproduce.py's agent_job does), for fixed interaction budgets (stop_at_full_coverage off, so the
budget is the variable; one run per seed, evaluated when it passes each budget: the same predictor a run
stopped there would have). Each is evaluated on sets that intuphys_agent.evaluation generates with pybullet,
never drawn from any training buffer:

- forces on the scene file's layout: the action set itself (every action on every sphere), uniform inside
  the action box but off the set, downward, any direction with magnitudes 20-400 N, and the whole cube;
- new layouts pushed with the action set: xy jitter of 1, 3 and 5 cm, rotated and mirrored scenes (the
  pushes turned with them), the paper's masses and radii redrawn at the same places;
- other object counts: predictors of 3, 6 and 8 objects on the other scenes (zero-shot; the network's
  weights do not depend on the count);
- multi-step rollouts: the paper's 51 non-stationary collision cases (1..45 frames, interpenetration),
  from a non-stationary-trained and from the stationary-trained predictors;
- reference rows: "no change" and an analytic free-flight model (evaluation.FreeFlight), without and
  with pybullet's velocity damping ("free flight, damped": a lone sphere exact, so its error is the contacts);
- the exploration policy as the variable: the agent's curiosity (selector 'agent'), uniform random
  choices ('random') and the count sweep ('sweep'), same budgets, same predictor.

Figures: the pushed sphere and all spheres, position [mm] and velocity [m/s] errors, absolute and relative to
the true motion (sum of errors / sum of true changes), median and spread (min..max) over seeds. Everything,
with each trained predictor's configuration, the machine and the git commit, goes to the JSON (--out).
"""
from __future__ import annotations

import argparse
import datetime
import json
import multiprocessing as mp
import pathlib
import statistics
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
for _pkg in ("intuphys_sim", "intuphys_agent"):
    sys.path.insert(0, str(ROOT / "ros_ws" / "src" / _pkg))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402

COUNTS = {"three_objects": 3, "six_objects": 6, "eight_objects": 8}
SELECTORS = ("agent", "random", "sweep")
FORCE_GROUPS = ("action_set", "box", "down", "magnitude", "cube")
LAYOUT_GROUPS = ("jitter_1cm", "jitter_3cm", "jitter_5cm", "rotated", "mirrored", "masses_radii")
COUNT_FORCES = ("action_set", "box")  # the sets every object count gets
# The transfer sets of the curiosity-against-random target: every 3-object set but the action set itself
TRANSFER_SETS = [f"three_objects/{g}" for g in FORCE_GROUPS + LAYOUT_GROUPS if g != "action_set"]

PROFILES = {
    # budgets: interactions at which every 3-object stationary run is evaluated (it runs to the largest),
    # agent_budgets: further ones for the agent's runs only;
    # count_budget / ns_budgets: the 6- and 8-object agents, the non-stationary agent (3 objects, 9 actions).
    "tiny": dict(budgets=[8, 16], seeds=[0], count_scenes=["six_objects"], count_budget=8, count_seeds=[0],
                 ns_budgets=[8], ns_seeds=[0], push_count=6, layouts=1, jitters=[0.01], angles=[90.0],
                 mirrors=[[True, 0.0]], ns_cases=2, workers=0, offline_epochs=40,
                 overrides={"predictor.batch_size": 16, "dqn.batch_size": 16}),
    "quick": dict(budgets=[300, 1000, 3000], seeds=[0], count_scenes=["six_objects", "eight_objects"],
                  count_budget=1000, count_seeds=[0], ns_budgets=[1000], ns_seeds=[0], push_count=100, layouts=2,
                  jitters=[0.01, 0.03, 0.05], angles=[30.0, 90.0, 135.0], mirrors=[[True, 0.0]], ns_cases=51,
                  workers=2, overrides={}),
    "full": dict(budgets=[1000, 3000], agent_budgets=[10000], seeds=[0, 1, 2],
                 count_scenes=["six_objects", "eight_objects"], count_budget=3000, count_seeds=[0, 1, 2],
                 ns_budgets=[1500], ns_seeds=[0, 1], push_count=300,
                 layouts=6, jitters=[0.01, 0.03, 0.05], angles=[30.0, 90.0, 135.0, 180.0, 225.0, 300.0],
                 mirrors=[[True, 0.0], [True, 90.0]], ns_cases=51, workers=2, overrides={}),
}
SET_SEED, NS_SEED = 1234, 4321  # the sets' own seeds (never a training seed's stream)

_SETS: dict = {}  # set in each worker by _init (the parent's generated sets)


# ----------------------------------------------------------------------------- the sets
def make_sets(prof: dict) -> dict:
    """{'groups': {'<scene>/<group>': [TransferSet]}, 'cases': RolloutCases}: everything generated by pybullet."""
    from intuphys_agent import evaluation as ev

    groups = {}
    for scene in ["three_objects", *prof["count_scenes"]]:
        kinds = FORCE_GROUPS if scene == "three_objects" else COUNT_FORCES
        groups.update(ev.force_sets(scene, prof["push_count"], SET_SEED, kinds, prefix=f"{scene}/"))
    lay = ev.layout_sets("three_objects", prof["layouts"], SET_SEED, prof["jitters"], prof["angles"],
                         [tuple(m) for m in prof["mirrors"]])
    groups.update({f"three_objects/{k}": v for k, v in lay.items()})
    cases = ev.nonstationary_cases("three_objects", prof["ns_cases"], NS_SEED, "9")
    return {"groups": groups, "cases": cases}


def describe_sets(sets: dict) -> dict:
    out = {}
    for name, group in sets["groups"].items():
        out[name] = {"layouts": len(group), "pushes": int(sum(len(s) for s in group)),
                     "objects": int(len(group[0].radii)), "transforms": [s.transform for s in group],
                     "positions_xy": [s.initial_position[:, :2].round(4).tolist() for s in group]}
    c = sets["cases"]
    out["rollout_cases"] = {"cases": len(c), "seed": c.seed, "candidates": c.candidates, "actions": "9",
                            "horizons": [int(h) for h in __import__("intuphys_agent.evaluation",
                                                                     fromlist=["HORIZONS"]).HORIZONS]}
    return out


def evaluate(model, sets: dict, num_objects: int) -> dict:
    """Every set group (origin 'scene'), the same-count layouts also with the trained origin, and the
    rollouts for 3-object models. Calls only model.predict (evaluation.transfer_errors / rollout_errors)."""
    from intuphys_agent import evaluation as ev
    from intuphys_sim.scenes import load_scene

    out = {"scene": {}, "trained": {}}
    for name, group in sets["groups"].items():
        out["scene"][name] = ev.transfer_errors(model, group, "scene")
        fz = getattr(model, "featurizer", None)
        if fz is not None and len(group[0].radii) == num_objects and all(
                np.array_equal(s.radii, fz.radii) and np.array_equal(s.masses, fz.masses) for s in group):
            out["trained"][name] = ev.transfer_errors(model, group, "trained")
    if num_objects == 3:
        cases = sets["cases"]
        m = model
        if hasattr(model, "for_scene"):
            scene = load_scene(cases.scene)
            m = model.for_scene(None, cases.radii, np.array([o.mass for o in scene.objects]))
        out["rollout"] = ev.rollout_errors(m, cases)
        if hasattr(m, "rollout"):  # a trained predictor: how much of its error the push's frame makes
            out["rollout"].update(ev.rollout_parts(m, cases))
    return out


# ----------------------------------------------------------------------------- training jobs (workers)
def _init(sets):
    global _SETS
    _SETS = sets


def train_job(job: dict) -> dict:
    """One agent run of job['scene'] to max(job['budgets']), evaluated when it passes each budget."""
    import torch

    from intuphys_agent.core import Agent, AgentConfig
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    torch.set_num_threads(1)
    data = {"scene": job["scene"], "action_set": job["actions"], "seed": job["seed"], "selector": job["selector"],
            "mode": job["mode"], "buffers.prediction_capacity": 200_000, **job.get("overrides", {})}
    cfg = AgentConfig.from_dict(data)
    # reset_jitter (--reset-jitter): a new layout at each reset, drawn from the run's seed; the sets' layouts
    # come from SET_SEED, so a jittered run never trains on a layout it is evaluated on
    world = World(load_scene(job["scene"]), WorldConfig(mode=cfg.mode, max_force=cfg.max_force,
                                                        reset_jitter=job.get("reset_jitter", 0.0),
                                                        reset_seed=job["seed"]))
    agent = Agent(cfg, world.initial_position, world.radii, world.masses)
    budgets = sorted(job["budgets"])
    evals, train_s, eval_s = [], 0.0, 0.0
    t0 = time.perf_counter()

    def at_budget(info):
        nonlocal train_s, eval_s
        if agent.interactions not in budgets:
            return
        t1 = time.perf_counter()
        train_s = t1 - t0 - eval_s
        with torch.random.fork_rng():  # evaluation builds networks: keep the run's torch stream untouched
            if job.get("offline") is None:
                e = evaluate(agent.predictor, _SETS, agent.num_objects)
            else:
                e = evaluate_offline(job, data, world, agent)
        eval_s += time.perf_counter() - t1
        evals.append({"budget": agent.interactions, "coverage": agent.coverage.action_coverage(),
                      "triple_fraction": agent.coverage.triple_fraction(), "full_at": agent.coverage.full_at,
                      "train_s": train_s, **e})

    run_loop(world, agent, budgets[-1], False, at_budget)
    world.close()
    return {"key": job_key(job), **{k: job[k] for k in ("scene", "actions", "mode", "selector", "seed")},
            "interactions": agent.interactions, "train_s": train_s, "eval_s": eval_s,
            "interactions_per_s": agent.interactions / max(train_s, 1e-9), "config": cfg.to_dict(), "evals": evals}


def evaluate_offline(job: dict, data: dict, world, agent) -> dict:
    """--offline-set: a new predictor (the run's config with job['offline'] on top) trained by
    train_offline.fit, with its defaults (early stopping on a 20 % validation split), on every
    transition the run has stored so far, in order; evaluated in place of the run's own predictor,
    which goes on driving the agent's rewards untouched. Its exploration is the run's own: the
    offline options cannot change what the agent did."""
    from intuphys_agent.core import AgentConfig
    from intuphys_agent.core.roles import PredictorRole
    from intuphys_agent.offline import fit, split_recording

    buf = agent.prediction_buffer
    batch = buf.get(np.arange(buf.size))._replace(before_roll=None)  # [T, ...] oldest first (no wrap below capacity)
    role = PredictorRole(AgentConfig.from_dict({**data, **job["offline"]}), world.initial_position, world.radii,
                         world.masses)
    t = time.perf_counter()
    result = fit(role, *split_recording(role, batch, seed=job["seed"]), seed=job["seed"],
                 epochs=job.get("offline_epochs", 3000))
    e = evaluate(role.predictor, _SETS, agent.num_objects)
    e["offline"] = {"transitions": int(buf.size), "kept_epoch": result.kept_epoch, "epochs_run": result.epochs_run,
                    "stopped": result.stopped, "fit_s": time.perf_counter() - t,
                    "config": role.config.predictor.to_dict()}
    return e


def run_loop(world, agent, cap, stop_at_full_coverage, callback):
    """core.agent.run_loop (a module-level name, so a test can wrap it)."""
    from intuphys_agent.core import run_loop as loop

    return loop(world, agent, cap, stop_at_full_coverage, callback)


def run_job(job: dict) -> dict:
    try:
        return train_job(job)
    except Exception as err:  # noqa: BLE001 - reported, never hidden
        import traceback

        return {"key": job_key(job), **{k: job[k] for k in ("scene", "selector", "seed")},
                "error": f"{type(err).__name__}: {err}", "traceback": traceback.format_exc()}


def job_key(job: dict) -> str:
    return f"{job['scene']}/{job['mode']}/{job['actions']}/{job['selector']}"


def jobs_of(prof: dict) -> list[dict]:
    base = {"overrides": prof["overrides"], "offline": prof.get("offline"), "reset_jitter": prof.get("reset_jitter", 0.0),
            "offline_epochs": prof.get("offline_epochs", 3000)}
    jobs = [{**base, "scene": "three_objects", "actions": "27", "mode": "stationary", "selector": sel, "seed": s,
             "budgets": sorted({*prof["budgets"], *(prof.get("agent_budgets", []) if sel == "agent" else [])})}
            for sel in prof.get("selectors", SELECTORS) for s in prof["seeds"]]
    # the agent on the paper's other action set (several magnitudes: issue 10's "richer experience"), same seeds
    # (--action-set-selectors: the exploration policy as the variable there too)
    jobs += [{**base, "scene": "three_objects", "actions": a, "mode": "stationary", "selector": sel, "seed": s,
              "budgets": sorted(prof["budgets"])} for a in prof.get("action_sets", [])
             for sel in prof.get("action_set_selectors", ["agent"]) for s in prof["seeds"]]
    jobs += [{**base, "scene": sc, "actions": "27", "mode": "stationary", "selector": "agent", "seed": s,
              "budgets": [prof["count_budget"]]} for sc in prof["count_scenes"] for s in prof["count_seeds"]]
    # --ns-selectors: the exploration policy as the variable where every state is new (the paper's problem 2)
    jobs += [{**base, "scene": "three_objects", "actions": "9", "mode": "non_stationary", "selector": sel,
              "seed": s, "budgets": prof["ns_budgets"]} for sel in prof.get("ns_selectors", ["agent"])
             for s in prof["ns_seeds"]]
    return jobs


# Interactions/s of one worker (2 side by side) measured here, for ordering and the estimate.
SPEED = {("three_objects", "stationary", "agent"): 60.0, ("three_objects", "stationary", "random"): 150.0,
         ("three_objects", "stationary", "sweep"): 150.0, ("six_objects", "stationary", "agent"): 45.0,
         ("eight_objects", "stationary", "agent"): 35.0, ("three_objects", "non_stationary", "agent"): 6.0,
         ("three_objects", "non_stationary", "random"): 8.0, ("three_objects", "non_stationary", "sweep"): 8.0}


def job_seconds(job: dict) -> float:
    return max(job["budgets"]) / SPEED.get((job["scene"], job["mode"], job["selector"]), 20.0) + 5


# ----------------------------------------------------------------------------- aggregation and printing
def spread(values) -> dict:
    v = [x for x in values if x is not None and np.isfinite(x)]
    if not v:
        return {"n": 0}
    return {"n": len(v), "median": float(statistics.median(v)), "mean": float(statistics.fmean(v)),
            "min": float(min(v)), "max": float(max(v)), "sd": float(statistics.stdev(v)) if len(v) > 1 else 0.0}


def aggregate(runs: list[dict]) -> dict:
    """{key: {budget: {origin: {group: {metric: spread over seeds}}, 'rollout': {...}}}}."""
    out: dict = {}
    for r in runs:
        if "error" in r:
            continue
        for e in r["evals"]:
            cell = out.setdefault(r["key"], {}).setdefault(str(e["budget"]), {"seeds": [], "_e": []})
            cell["seeds"].append(r["seed"])
            cell["_e"].append(e)
    for key, budgets in out.items():
        for b, cell in budgets.items():
            es = cell.pop("_e")
            for origin in ("scene", "trained"):
                cell[origin] = {g: {m: spread([e[origin][g][m] for e in es]) for m in es[0][origin][g]}
                                for g in es[0][origin]}
            if "rollout" in es[0]:
                ro = {}
                for m, v in es[0]["rollout"].items():
                    if isinstance(v, list) and v and isinstance(v[0], float):
                        ro[m] = [spread([e["rollout"][m][k] for e in es]) for k in range(len(v))]
                    elif isinstance(v, float):
                        ro[m] = spread([e["rollout"][m] for e in es])
                ro["horizons"] = es[0]["rollout"]["horizons"]
                cell["rollout"] = ro
            if "offline" in es[0]:  # --offline-set: how the offline fits went
                cell["offline"] = {m: spread([e["offline"][m] for e in es])
                                   for m in ("transitions", "kept_epoch", "epochs_run", "fit_s")}
            cell["coverage"] = spread([e["coverage"] for e in es])
            cell["train_s"] = spread([e["train_s"] for e in es])
    return out


def _med(cell, origin, group, metric):
    try:
        return cell[origin][group][metric]
    except KeyError:
        return None


def fmt(s, scale=1.0, digits=2) -> str:
    if not s or not s.get("n"):
        return "n/a"
    if s["n"] == 1:
        return f"{s['median'] * scale:.{digits}f}"
    return f"{s['median'] * scale:.{digits}f} ({s['min'] * scale:.{digits}f}..{s['max'] * scale:.{digits}f})"


def ref_cell(refs: dict, name: str, origin: str, group: str, metric: str):
    v = refs[name][origin].get(group, {}).get(metric)
    return None if v is None else {"n": 1, "median": v, "min": v, "max": v, "mean": v, "sd": 0.0}


def rows_for(agg: dict, refs: dict, key_of, groups, metric, scale, digits, origin="scene") -> list[list[str]]:
    rows = []
    for sel in SELECTORS:
        key = key_of(sel)
        for b, cell in sorted(agg.get(key, {}).items(), key=lambda kv: int(kv[0])):
            rows.append([f"{sel} @ {b}", *[fmt(_med(cell, origin, g, metric), scale, digits) for g in groups]])
    for name in refs:
        rows.append([name, *[fmt(ref_cell(refs, name, "scene", g, metric), scale, digits) for g in groups]])
    return rows


def table(header, rows) -> str:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    line = lambda r: "| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |"  # noqa: E731
    return "\n".join([line(header), "|" + "|".join("-" * (w + 2) for w in widths) + "|", *map(line, rows)])


def ratios(agg: dict, groups, metric="pos_pushed_m", actions="27") -> dict:
    """random / agent and sweep / agent error ratios of the 3-object predictors trained with `actions`, per
    budget and group (medians over seeds): > 1 means the agent's data gave the better predictor."""
    out = {}
    a = agg.get(f"three_objects/stationary/{actions}/agent", {})
    for other in ("random", "sweep"):
        o = agg.get(f"three_objects/stationary/{actions}/{other}", {})
        for b in a:
            if b in o:
                for g in groups:
                    x, y = _med(a[b], "scene", g, metric), _med(o[b], "scene", g, metric)
                    if x and y and x.get("n") and y.get("n"):
                        out.setdefault(f"{other}/agent", {}).setdefault(b, {})[g] = y["median"] / x["median"]
    return out


NS_KEY = "three_objects/non_stationary/9/{}"
NS_RATIO_HORIZONS = (10, 45)  # frames: issue 10's two rollout targets


def ns_ratios(agg: dict) -> dict:
    """--ns-selectors: other / agent for the non-stationary predictors, per budget (medians over seeds; > 1:
    the agent's data gave the better predictor): the geometric mean over the transfer sets, the action set,
    and the rollouts' all-sphere error at NS_RATIO_HORIZONS."""
    out = {}
    a = agg.get(NS_KEY.format("agent"), {})
    for other in ("random", "sweep"):
        o = agg.get(NS_KEY.format(other), {})
        for b in sorted(set(a) & set(o), key=int):
            sets = [g for g in TRANSFER_SETS if g in a[b]["scene"]]  # the quick and tiny settings have fewer
            per = {g: _med(o[b], "scene", g, "pos_pushed_m")["median"] / _med(a[b], "scene", g, "pos_pushed_m")["median"]
                   for g in sets + ["three_objects/action_set"]}
            hs = a[b]["rollout"]["horizons"]
            cell = {"transfer_sets": geometric_mean(per[g] for g in sets), "per_set": per,
                    "action_set": per["three_objects/action_set"]}
            for h in NS_RATIO_HORIZONS:
                k = hs.index(h)
                cell[f"rollout_h{h}"] = o[b]["rollout"]["pos_err_m"][k]["median"] / a[b]["rollout"]["pos_err_m"][k]["median"]
            out.setdefault(f"{other}/agent", {})[b] = cell
    return out


def _one_frame_targets(agg: dict, actions: str) -> dict:
    """The one-frame targets of the 3-object agent trained with `actions`, at its largest budget <= 3000
    (medians over seeds). 'action_set' is the 27-action set, a subset of the 75-action one."""
    a = agg.get(f"three_objects/stationary/{actions}/agent", {})
    bs = [int(b) for b in a if int(b) <= 3000]
    if not bs:
        return {}
    b = str(max(bs))
    cell = a[b]
    med = lambda g, m: (_med(cell, "scene", f"three_objects/{g}", m) or {}).get("median")  # noqa: E731
    sfx = "" if actions == "27" else f"_{actions}_actions"
    return {f"budget{sfx}": int(b),
            f"box_pushed_mm{sfx}": {"value": 1000 * med("box", "pos_pushed_m"), "target": 1.0},
            f"box_pushed_ms{sfx}": {"value": med("box", "vel_pushed_ms"), "target": 0.05},
            f"action_set_pushed_mm{sfx}": {"value": 1000 * med("action_set", "pos_pushed_m"), "target": 0.5}}


def targets(agg: dict) -> dict:
    """Issue 10's targets, on the agent's 3-object predictor at the largest budget <= 3000 (median over seeds);
    the one-frame ones also for the agent trained with the 75-action set, where the artefact has it."""
    out = _one_frame_targets(agg, "27")
    if not out:
        return {}
    b = str(out["budget"])
    out.update(_one_frame_targets(agg, "75"))
    ns = agg.get("three_objects/non_stationary/9/agent", {})
    if ns:
        nb = max(ns, key=int)
        ro = ns[nb].get("rollout", {})
        hs = ro.get("horizons", [])
        if 10 in hs and 45 in hs:
            out["rollout_budget"] = int(nb)
            out["rollout_10_m"] = {"value": ro["pos_err_m"][hs.index(10)]["median"], "target": 0.02}
            out["rollout_45_m"] = {"value": ro["pos_err_m"][hs.index(45)]["median"], "target": 0.10}
            out["interpenetration"] = {"value": ro["interpenetration_pred_all_frames"]["median"], "target": 0.02}
    # zero-shot to another count: (trained on A, tested on B) / (trained on B, tested on B), box pushes
    zs = {}
    for ta in COUNTS:
        for tb in COUNTS:
            ka, kb = f"{ta}/stationary/27/agent", f"{tb}/stationary/27/agent"
            if ta == tb or ka not in agg or kb not in agg:
                continue
            for bb in set(agg[ka]) & set(agg[kb]):
                x = _med(agg[ka][bb], "scene", f"{tb}/box", "pos_pushed_m")
                y = _med(agg[kb][bb], "scene", f"{tb}/box", "pos_pushed_m")
                if x and y and x.get("n") and y.get("n"):
                    zs[f"{COUNTS[ta]}->{COUNTS[tb]} @ {bb}"] = x["median"] / y["median"]
    if zs:
        out["zero_shot_over_in_distribution"] = {"value": max(zs.values()), "per_pair": zs, "target": 2.0}
    rat = ratios(agg, TRANSFER_SETS)
    if b in rat.get("random/agent", {}):
        per = rat["random/agent"][b]
        out["random_over_agent"] = {"value": geometric_mean(per.values()), "per_set": per, "target": 2.0}
    for k, v in out.items():
        if isinstance(v, dict) and "target" in v:
            v["met"] = bool(v["value"] >= v["target"]) if k == "random_over_agent" else bool(v["value"] <= v["target"])
    return out


def geometric_mean(values) -> float:
    return float(np.exp(np.mean(np.log(list(values)))))


def report(results: dict) -> str:
    agg, refs = results["aggregate"], results["references"]
    three = lambda sel: f"three_objects/stationary/27/{sel}"  # noqa: E731
    lines = []
    fg = [f"three_objects/{g}" for g in FORCE_GROUPS]
    lg = [f"three_objects/{g}" for g in LAYOUT_GROUPS if f"three_objects/{g}" in results["sets"]]
    for title, groups in (("forces, 3 objects (scene file layout)", fg), ("new layouts, 27 actions", lg)):
        short = [g.split("/", 1)[1] for g in groups]
        for metric, scale, unit, d in (("pos_pushed_m", 1000, "pushed sphere, position error [mm]", 2),
                                       ("vel_pushed_ms", 1, "pushed sphere, velocity error [m/s]", 3),
                                       ("pos_pushed_rel", 100, "pushed sphere, position error / its motion [%]", 1),
                                       ("pos_all_m", 1000, "all spheres, position error [mm]", 2)):
            lines += [f"\n{title}: {unit}, median (min..max) over seeds",
                      table(["predictor @ interactions", *short], rows_for(agg, refs, three, groups, metric, scale, d))]
    jit = [g for g in lg if g.split("/", 1)[1] in ("jitter_1cm", "jitter_3cm", "jitter_5cm", "rotated", "mirrored")]
    if jit:
        lines += ["\nnew layouts with the trained Featurizer (origin of the training layout): pushed sphere [mm]",
                  table(["predictor @ interactions", *[g.split("/", 1)[1] for g in jit]],
                        [r for r in rows_for(agg, {}, three, jit, "pos_pushed_m", 1000, 2, "trained")])]
    # object counts
    rows = []
    scenes = [s for s in COUNTS if any(k.startswith(f"{s}/stationary/27/agent") for k in agg)]
    for trained in scenes:
        key = f"{trained}/stationary/27/agent"
        for b, cell in sorted(agg.get(key, {}).items(), key=lambda kv: int(kv[0])):
            row = [f"{COUNTS[trained]} objects @ {b}"]
            for test in scenes:
                for f in COUNT_FORCES:
                    row.append(fmt(_med(cell, "scene", f"{test}/{f}", "pos_pushed_m"), 1000, 2))
            rows.append(row)
    header = ["trained on"] + [f"{COUNTS[t]} obj {f}" for t in scenes for f in COUNT_FORCES]
    for name in refs:
        rows.append([name, *[fmt(ref_cell(refs, name, "scene", f"{t}/{f}", "pos_pushed_m"), 1000, 2)
                             for t in scenes for f in COUNT_FORCES]])
    lines += ["\nobject counts (zero-shot off the diagonal): pushed sphere position error [mm]", table(header, rows)]
    # rollouts
    rows = []
    hs = None
    for key, cells in agg.items():
        for b, cell in sorted(cells.items(), key=lambda kv: int(kv[0])):
            ro = cell.get("rollout")
            if not ro:
                continue
            hs = ro["horizons"]
            rows.append([f"{key.split('/', 1)[1]} @ {b}", *[fmt(s, 1, 3) for s in ro["pos_err_m"]],
                         fmt(ro["interpenetration_pred_all_frames"], 100, 1)])
    for name, r in refs.items():
        ro = r["rollout"]
        rows.append([name, *[f"{x:.3f}" for x in ro["pos_err_m"]],
                     f"{100 * ro['interpenetration_pred_all_frames']:.1f}"])
    if hs:
        tp = refs[next(iter(refs))]["rollout"]["interpenetration_true_all_frames"]
        lines += [f"\nnon-stationary rollouts (51-case set): all spheres, position error [m] after h frames; "
                  f"interpenetrating predicted frames [%] (pybullet: {100 * tp:.1f} %)",
                  table(["predictor @ interactions", *[f"h={h}" for h in hs], "interpen. %"], rows)]
    parts = []
    for key, cells in agg.items():
        for b, cell in sorted(cells.items(), key=lambda kv: int(kv[0])):
            ro = cell.get("rollout") or {}
            for m, what in (("first_frame_only_pos_err_m", "push frame only"), ("after_first_frame_pos_err_m",
                                                                                "later frames only")):
                if m in ro:
                    parts.append([f"{key.split('/', 1)[1]} @ {b}, {what}", *[fmt(x, 1, 3) for x in ro[m]]])
    if parts and hs:
        lines += ["\nwhere the rollout error comes from: 'push frame only' = the predictor's first frame, then pybullet "
                  "(with its own spin); 'later frames only' = pybullet's first frame, then the predictor (carrying "
                  "pybullet's spin); all spheres, position error [m]",
                  table(["predictor @ interactions, part", *[f"h={h}" for h in hs]], parts)]
    rat = ratios(agg, fg + lg)
    for name, by_b in rat.items():
        for b, gs in sorted(by_b.items(), key=lambda kv: int(kv[0])):
            lines.append(f"error ratio {name} @ {b} (pushed sphere position, medians): " +
                         ", ".join(f"{g.split('/', 1)[1]} {v:.2f}" for g, v in gs.items()))
    t = results.get("targets", {})
    if t:
        lines.append("\ntargets (issue 10), agent, 3 objects @ %s interactions:" % t.get("budget"))
        for k, v in t.items():
            if isinstance(v, dict) and "target" in v:
                val = f"{v['value']:.4g}"
                if "per_pair" in v:
                    val += " (worst pair; " + ", ".join(f"{g} {x:.2f}" for g, x in v["per_pair"].items()) + ")"
                if "per_set" in v:
                    val += " (geometric mean; " + ", ".join(f"{g.split('/', 1)[1]} {x:.2f}"
                                                            for g, x in v["per_set"].items()) + ")"
                lines.append(f"  {k}: {val} (target {'>=' if k == 'random_over_agent' else '<='} {v['target']})"
                             + ("" if "met" not in v else "  met" if v["met"] else "  NOT met"))
    for actions, pairs in results.get("action_set_ratios", {}).items():
        for pair, cells in pairs.items():
            lines.append(f"\n{actions} actions, {pair} (> 1: the agent's data gave the better predictor):")
            for b, per in sorted(cells.items(), key=lambda kv: int(kv[0])):
                sets = [g for g in TRANSFER_SETS if g in per]
                lines.append(f"  @ {b}: transfer sets {geometric_mean(per[g] for g in sets):.2f} (geometric mean), "
                             f"action set {per.get('three_objects/action_set', float('nan')):.2f}")
    for pair, cells in results.get("ns_ratios", {}).items():
        lines.append(f"\nnon-stationary, {pair} (> 1: the agent's data gave the better predictor):")
        for b, c in cells.items():
            lines.append(f"  @ {b}: transfer sets {c['transfer_sets']:.2f} (geometric mean), action set "
                         f"{c['action_set']:.2f}, " + ", ".join(f"rollout {h} frames {c[f'rollout_h{h}']:.2f}"
                                                                 for h in NS_RATIO_HORIZONS))
    return "\n".join(lines)


def compact(results: dict, budget: str | None = None) -> str:
    """The README's tables: medians over seeds at one budget (default: the largest every policy has),
    'position mm / velocity m/s' of the pushed sphere, and the spread of the position in brackets."""
    agg, refs = results["aggregate"], results["references"]
    three = lambda sel: f"three_objects/stationary/27/{sel}"  # noqa: E731
    common = set.intersection(*[set(agg.get(three(s), {})) for s in SELECTORS if three(s) in agg])
    b = budget or max(common, key=int)

    def cell(stats):
        p, v = stats.get("pos_pushed_m"), stats.get("vel_pushed_ms")
        if not p or not p.get("n"):
            return "n/a"
        sp = f" ({1000 * p['min']:.2f}..{1000 * p['max']:.2f})" if p["n"] > 1 else ""
        return f"{1000 * p['median']:.2f}{sp} / {v['median']:.3f}"

    def ref(name, g):
        e = refs[name]["scene"].get(g)
        return "n/a" if e is None else f"{1000 * e['pos_pushed_m']:.2f} / {e['vel_pushed_ms']:.3f}"

    out = []
    for title, groups in (("forces", FORCE_GROUPS), ("layouts", LAYOUT_GROUPS)):
        gs = [f"three_objects/{g}" for g in groups if f"three_objects/{g}" in results["sets"]]
        rows = []
        for sel in SELECTORS:
            for bb in sorted(agg.get(three(sel), {}), key=int):
                if bb == b or (sel == "agent"):
                    rows.append([f"{sel}, {bb}", *[cell(agg[three(sel)][bb]["scene"][g]) for g in gs]])
        rows += [[name, *[ref(name, g) for g in gs]] for name in refs]
        out += [f"\n{title}: pushed sphere, position [mm] (min..max over seeds) / velocity [m/s], medians",
                table(["data, interactions", *[g.split("/", 1)[1] for g in gs]], rows)]
        rel = [[f"{sel}, {b}", *[f"{100 * agg[three(sel)][b]['scene'][g]['pos_pushed_rel']['median']:.1f} / "
                                 f"{100 * agg[three(sel)][b]['scene'][g]['pos_all_rel']['median']:.1f}" for g in gs]]
               for sel in SELECTORS if b in agg.get(three(sel), {})]
        out += [f"{title}: position error relative to the motion [%], pushed sphere / all spheres, at {b}",
                table(["data, interactions", *[g.split("/", 1)[1] for g in gs]], rel)]
    return "\n".join(out)


LEVER_SETS = (("action set", "action_set"), ("inside the box", "box"), ("downward", "down"),
              ("20-400 N, any direction", "magnitude"), ("jitter 3 cm", "jitter_3cm"), ("rotated", "rotated"),
              ("mirrored", "mirrored"), ("other masses, radii", "masses_radii"))


def levers(variants: list[tuple[str, dict]], budget: str = "3000", ns_budget: str = "1500") -> str:
    """The lever comparison: one column per artefact (label, results), the agent's 3-object predictor at
    `budget` (medians over seeds), its zero-shot counts, and the non-stationary agent's rollouts at
    `ns_budget` (the budget every artefact has)."""
    three = "three_objects/stationary/27/agent"
    cols = []
    for label, res in variants:
        agg = res["aggregate"]
        cell = agg[three][budget]["scene"]
        c = {}
        for name, g in LEVER_SETS:
            st = cell.get(f"three_objects/{g}")
            c[name] = "n/a" if st is None else (f"{1000 * st['pos_pushed_m']['median']:.2f} / "
                                                f"{st['vel_pushed_ms']['median']:.3f}")
        for n in ("six", "eight"):
            st = cell.get(f"{n}_objects/box")
            c[f"3 -> {COUNTS[n + '_objects']} objects, box [mm]"] = ("n/a" if st is None else
                                                                   f"{1000 * st['pos_pushed_m']['median']:.2f}")
        t = targets(agg)
        zs = t.get("zero_shot_over_in_distribution")
        c["worst zero-shot / in-distribution"] = f"{zs['value']:.2f}" if zs else "n/a"
        ns = agg["three_objects/non_stationary/9/agent"]
        for nb in sorted({ns_budget, *[b for _, r in variants
                                       for b in r["aggregate"]["three_objects/non_stationary/9/agent"]]}, key=int):
            ro = ns.get(nb, {}).get("rollout")
            hs = ro["horizons"] if ro else []
            c[f"rollout at {nb}, 10 / 45 frames [m]"] = ("n/a" if not ro else
                                                        f"{ro['pos_err_m'][hs.index(10)]['median']:.3f} / "
                                                        f"{ro['pos_err_m'][hs.index(45)]['median']:.3f}")
            c[f"interpenetrating frames at {nb}"] = ("n/a" if not ro else
                                                    f"{100 * ro['interpenetration_pred_all_frames']['median']:.1f} %")
        box75 = t.get("box_pushed_mm_75_actions")
        c["inside the box, agent trained on 75 actions"] = ("n/a" if not box75 else
                                                           f"{box75['value']:.2f} / {t['box_pushed_ms_75_actions']['value']:.3f}")
        ra = t.get("random_over_agent")
        c["random / agent error, geometric mean"] = f"{ra['value']:.2f}" if ra else "n/a"
        full = sorted((r["seed"], e["full_at"]) for r in res["runs"] if r["key"] == three
                      for e in r["evals"] if str(e["budget"]) == budget)
        c["full coverage at (seeds)"] = ", ".join(str(f) for _, f in full)
        cols.append(c)
    # a row no artefact has (the 75-action agent, a further rollout budget) is left out
    rows = [[k, *[c[k] for c in cols]] for k in cols[0] if any(c[k] != "n/a" for c in cols)]
    head = ("agent, 3 objects, 3000 interactions: pushed sphere position [mm] / velocity [m/s] unless a row says "
            "otherwise; medians over seeds")
    return head + "\n\n" + table(["set", *[label for label, _ in variants]], rows)


# ----------------------------------------------------------------------------- main
def machine() -> dict:
    from common import machine_info

    return machine_info()


def git_info() -> dict:
    from common import git

    def g(*a):
        return git(*a, cwd=ROOT)
    return {"commit": g("rev-parse", "--short", "HEAD"), "branch": g("rev-parse", "--abbrev-ref", "HEAD"),
            "dirty": g("status", "--porcelain", "--", "benchmarks", "ros_ws/src")}


def _jsonable(o):
    from common import jsonable

    return jsonable(o)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="the quick setting (a few minutes)")
    g.add_argument("--tiny", action="store_true", help="the test setting (seconds, in this process)")
    ap.add_argument("--out", type=pathlib.Path, help="JSON artefact [docs/bench/transfer.json; --quick/--tiny: "
                                                      "/tmp/bench_transfer_<setting>.json]")
    ap.add_argument("--workers", type=int, help="worker processes (0: in this process) [2]")
    ap.add_argument("--seeds", type=int, nargs="+", help="seeds of the 3-object runs")
    ap.add_argument("--budgets", type=int, nargs="+", help="interaction budgets of the 3-object runs")
    ap.add_argument("--ns-budgets", type=int, nargs="+", help="interaction budgets of the non-stationary runs")
    ap.add_argument("--ns-seeds", type=int, nargs="+", help="seeds of the non-stationary runs")
    ap.add_argument("--count-seeds", type=int, nargs="+", help="seeds of the 6- and 8-object runs")
    ap.add_argument("--selectors", nargs="+", choices=SELECTORS, help="exploration policies of the 3-object runs "
                                                                      "[agent random sweep]")
    ap.add_argument("--ns-selectors", nargs="+", choices=SELECTORS, help="exploration policies of the "
                                                                         "non-stationary runs [agent]")
    ap.add_argument("--action-sets", nargs="+", choices=("75",), help="also train the 3-object agent with these "
                                                                      "action sets (its seeds and budgets) [none]")
    ap.add_argument("--action-set-selectors", nargs="+", choices=SELECTORS, help="exploration policies of the "
                                                                               "--action-sets runs [agent]")
    ap.add_argument("--skip", nargs="+", choices=("counts", "ns", "three"), default=[],
                    help="leave out the 6/8-object runs ('counts'), the non-stationary runs ('ns') or the 3-object "
                         "stationary runs ('three': no targets but the rollouts')")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a core config override for every trained predictor (dotted key, YAML value), e.g. "
                         "predictor.hidden=256; repeatable")
    ap.add_argument("--offline-set", action="append", metavar="predictor.KEY=VALUE",
                    help="evaluate, at each budget, a new predictor with these options trained offline "
                         "(train_offline's defaults) on the run's transitions, instead of the run's own (which "
                         "still drives its rewards, so the exploration is the run's); repeatable; "
                         "'--offline-set none': offline with no option changed")
    ap.add_argument("--reset-jitter", type=float, default=0.0, metavar="M",
                    help="train in a world that draws a new layout at each reset, each sphere moved by up to M in "
                         "x and y [m] (WorldConfig.reset_jitter; issue 10's richer experience) [0: the scene's]")
    ap.add_argument("--render", type=pathlib.Path, metavar="JSON",
                    help="run nothing: print the tables of a JSON artefact this script wrote")
    args = ap.parse_args(argv)
    if args.render:
        r = json.loads(args.render.read_text())
        print(report(r))
        print(compact(r))
        return 0
    name = "tiny" if args.tiny else "quick" if args.quick else "full"
    prof = json.loads(json.dumps(PROFILES[name]))
    if args.workers is not None:
        prof["workers"] = args.workers
    if args.seeds:
        prof["seeds"] = args.seeds
    if args.budgets:
        prof["budgets"], prof["agent_budgets"] = args.budgets, []
    if args.selectors:
        prof["selectors"] = args.selectors
    if args.ns_budgets:
        prof["ns_budgets"] = args.ns_budgets
    if args.ns_seeds:
        prof["ns_seeds"] = args.ns_seeds
    if args.ns_selectors:
        prof["ns_selectors"] = args.ns_selectors
    if args.action_sets:
        prof["action_sets"] = args.action_sets
    if args.action_set_selectors:
        if not args.action_sets:
            ap.error("--action-set-selectors needs --action-sets (the action sets those policies train with)")
        prof["action_set_selectors"] = args.action_set_selectors
    if args.count_seeds:
        prof["count_seeds"] = args.count_seeds
    if "counts" in args.skip:
        prof["count_seeds"] = []
    if "ns" in args.skip:
        prof["ns_seeds"] = []
    if "three" in args.skip:  # the 3-object stationary runs (agent, other selectors, other action sets)
        prof["seeds"] = []
    if args.offline_set:
        from intuphys_agent.offline import predictor_overrides

        try:
            prof["offline"] = predictor_overrides([kv for kv in args.offline_set if kv != "none"])
        except ValueError as err:
            ap.error(str(err))
    if args.reset_jitter:
        from intuphys_sim.world import WorldConfig

        try:
            WorldConfig(reset_jitter=args.reset_jitter).validate()
        except ValueError as err:
            ap.error(str(err))
        prof["reset_jitter"] = args.reset_jitter
    if args.set:
        import yaml

        for kv in args.set:
            k, _, v = kv.partition("=")
            prof["overrides"][k] = yaml.safe_load(v)
    out = args.out or (ROOT / "docs" / "bench" / "transfer.json" if name == "full"
                       else pathlib.Path(f"/tmp/bench_transfer_{name}.json"))
    started = datetime.datetime.now(datetime.timezone.utc)
    mach, git = machine(), git_info()
    jobs = sorted(jobs_of(prof), key=lambda j: -job_seconds(j))
    est = sum(map(job_seconds, jobs)) / max(prof["workers"], 1)
    print(f"bench_transfer: {name} setting, {len(jobs)} training runs on {prof['workers']} worker(s), expected "
          f"about {est / 60:.1f} min of training; {mach['cpu']}, {mach['nproc']} vCPUs; commit {git['commit']}",
          flush=True)
    t0 = time.perf_counter()
    sets = make_sets(prof)
    sets_s = time.perf_counter() - t0
    print(f"  sets generated by pybullet in {sets_s:.1f} s: {len(sets['groups'])} groups, "
          f"{sum(len(s) for g in sets['groups'].values() for s in g)} pushes, {len(sets['cases'])} rollout cases",
          flush=True)
    refs = {"no change": evaluate(_ref("nochange"), sets, 3), "free flight": evaluate(_ref("free"), sets, 3),
            "free flight, damped": evaluate(_ref("damped"), sets, 3)}
    runs = []
    if prof["workers"] == 0:
        _init(sets)
        it = map(run_job, jobs)
        pool = None
    else:
        pool = mp.get_context("spawn").Pool(prof["workers"], initializer=_init, initargs=(sets,))
        it = pool.imap_unordered(run_job, jobs)
    try:
        for r in it:
            runs.append(r)
            what = r.get("error") or f"{r['interactions']} interactions, {r['train_s']:.0f} s training, " \
                                     f"{r['eval_s']:.0f} s evaluating"
            print(f"  [{time.perf_counter() - t0:6.0f} s] {r['key']} seed {r['seed']}: {what}", flush=True)
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    runs.sort(key=lambda r: (r["key"], r["seed"]))
    agg = aggregate(runs)
    results = {"setting": name, "command": " ".join(["benchmarks/bench_transfer.py",
                                                     *(argv if argv is not None else sys.argv[1:])]),
               "started_utc": started.isoformat(timespec="seconds"), "machine": mach, "git": git,
               "profile": prof, "set_seed": SET_SEED, "ns_seed": NS_SEED, "sets_s": sets_s,
               "sets": describe_sets(sets), "references": refs, "runs": runs, "aggregate": agg}
    results["targets"] = targets(agg)
    results["ratios"] = ratios(agg, [g for g in sets["groups"] if g.startswith("three_objects/")])
    results["ns_ratios"] = ns_ratios(agg)
    # --action-set-selectors: the same ratios for the agent and the others trained with another action set
    results["action_set_ratios"] = {a: r for a in prof.get("action_sets", [])
                                    if (r := ratios(agg, [g for g in sets["groups"] if g.startswith("three_objects/")],
                                                    actions=a))}
    results["wall_s"] = time.perf_counter() - t0
    results["finished_utc"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    text = report(results)
    print(text, flush=True)
    print(f"bench_transfer: done in {results['wall_s'] / 60:.1f} min ({len(runs)} runs, "
          f"{sum('error' in r for r in runs)} failed); wrote {out}", flush=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1, default=_jsonable))
    return 1 if any("error" in r for r in runs) else 0


def _ref(kind: str):
    from intuphys_agent import evaluation as ev
    from intuphys_agent.core import physics

    if kind == "nochange":
        return ev.NoChange()
    # "damped": pybullet's velocity damping too (physics.DAMPING), so its errors are the contacts' alone
    return ev.FreeFlight(damping=physics.DAMPING if kind == "damped" else 0.0)


if __name__ == "__main__":
    sys.exit(main())
