"""The transfer benchmark's results (evaluation.transfer's runs): medians and spreads over seeds, the ratios
between exploration policies, issue 10's targets, and the tables benchmarks/bench_transfer.py prints and the
docs show, all computed from an artefact's runs alone (so a figure can be regenerated from the JSON)."""
from __future__ import annotations

import statistics

import numpy as np

from .transfer import COUNT_FORCES, COUNTS, FORCE_GROUPS, LAYOUT_GROUPS, SELECTORS, TRANSFER_SETS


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

    def line(r):
        return "| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |"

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
            per = {g: (_med(o[b], "scene", g, "pos_pushed_m")["median"]
                       / _med(a[b], "scene", g, "pos_pushed_m")["median"]) for g in sets + ["three_objects/action_set"]}
            hs = a[b]["rollout"]["horizons"]
            cell = {"transfer_sets": geometric_mean(per[g] for g in sets), "per_set": per,
                    "action_set": per["three_objects/action_set"]}
            for h in NS_RATIO_HORIZONS:
                k = hs.index(h)
                cell[f"rollout_h{h}"] = (o[b]["rollout"]["pos_err_m"][k]["median"]
                                         / a[b]["rollout"]["pos_err_m"][k]["median"])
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

    def med(g, m):
        return (_med(cell, "scene", f"three_objects/{g}", m) or {}).get("median")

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

    def three(sel):
        return f"three_objects/stationary/27/{sel}"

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
        lines += ["\nwhere the rollout error comes from: 'push frame only' = the predictor's first frame, then "
                  "pybullet (with its own spin); 'later frames only' = pybullet's first frame, then the predictor "
                  "(carrying pybullet's spin); all spheres, position error [m]",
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

    def three(sel):
        return f"three_objects/stationary/27/{sel}"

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
        c["inside the box, agent trained on 75 actions"] = (
            "n/a" if not box75 else f"{box75['value']:.2f} / {t['box_pushed_ms_75_actions']['value']:.3f}")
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
