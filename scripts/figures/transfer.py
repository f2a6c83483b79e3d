"""What the predictor learns beyond its training pushes (benchmarks/bench_transfer.py): the targets, the levers,
curiosity's data against random data, zero-shot to other object counts, long rollouts, and the options fitted
offline."""

from __future__ import annotations

import pathlib
import statistics
import subprocess

from intuphys_agent import reproduction as rp
from intuphys_agent.evaluation import transfer_results as tables  # the tables bench_transfer prints

from .common import ROOT, artefact_paths, default_candidate, fmt, load, source, worst_pooled


def block_transfer_levers() -> str:
    rels = [
        ("no prior (`prior: none`, the paper's)", "docs/bench/transfer.json"),
        ("prior, no contact features", "docs/bench/transfer_prior.json"),
        ("prior + augment", "docs/bench/transfer_prior_augment.json"),
        ("prior + input_noise 0.05", "docs/bench/transfer_noise.json"),
    ]

    return (
        tables.levers([(label, load(rel)) for label, rel in rels]).rstrip()
        + "\n\n"
        + source(*(rel for _, rel in rels))
    )


def block_transfer_pair() -> str:
    """Today's default, reach + pair frame and reach + pair_mirror + 2 updates, all run on one machine (the
    lever columns above ran on another CPU model)."""
    rels = [
        ("prior, no contact features", "docs/bench/transfer_amd_default.json"),
        ("prior + reach 0.23 + frame pair", "docs/bench/transfer_pair.json"),
        ("prior + reach 0.23 + frame pair_mirror + 2 updates per step", "docs/bench/transfer_pair_mirror.json"),
    ]

    runs = [load(rel) for _, rel in rels]
    # pair_mirror's non-stationary agents, rerun alone to 3000 (bench_transfer --skip three counts): the same
    # seeds and code, so their 1500 evaluation must be the full run's, and 3000 joins the column
    more = load(NS_MORE)
    ns = "three_objects/non_stationary/9/agent"
    mine, extra = runs[2]["aggregate"][ns], more["aggregate"][ns]
    assert more["profile"]["overrides"] == runs[2]["profile"]["overrides"], "the rerun tests another predictor"
    assert extra["1500"]["rollout"] == mine["1500"]["rollout"], "the rerun's 1500 differs from the full run's"
    runs[2]["aggregate"][ns] = {**mine, **extra}
    runs.append(more)  # for the machine and commit lines only
    mach = {r["machine"]["cpu"] for r in runs}
    assert len(mach) == 1, f"the columns ran on different CPU models: {mach}"
    head = (
        f"All columns on {next(iter(mach))}, {runs[0]['machine']['nproc']} vCPUs, "
        f"{runs[0]['started_utc'][:10]} (commits {', '.join(r['git']['commit'] for r in runs)}):\n\n"
    )
    return (
        head
        + tables.levers([(label, r) for (label, _), r in zip(rels, runs)]).rstrip()
        + "\n\n"
        + f"The third column's non-stationary agents at 3000: `{NS_MORE}`, rerun alone (its 1500 is the "
        "full run's, to the bit).\n\n" + source(*(rel for _, rel in rels), NS_MORE)
    )


NS_MORE = "docs/bench/transfer_pair_mirror_ns3000.json"


def merged_probe(three_rel: str, ns_rel: str) -> dict:
    """One column from two probes of the same predictor: the 3-object agents (bench_transfer --budgets 3000
    --selectors agent --skip counts ns) and the non-stationary agents (--skip three counts)."""
    three, ns = load(three_rel), load(ns_rel)
    assert three["profile"]["overrides"] == ns["profile"]["overrides"], (
        f"{three_rel} and {ns_rel} test different predictors"
    )
    assert three["machine"]["cpu"] == ns["machine"]["cpu"], "the two probes ran on different CPU models"
    key = "three_objects/non_stationary/9/agent"
    return {
        **three,
        "aggregate": {**three["aggregate"], key: ns["aggregate"][key]},
        "git": {"commit": f"{three['git']['commit']}, {ns['git']['commit']}"},
    }


CONTACT_PROBE = ("docs/bench/transfer_probe_pair_contact.json", "docs/bench/transfer_probe_ns_pair_contact.json")


def block_transfer_contact() -> str:
    """Contact features (predictor.contact: sweep) beside today's default and reach + pair frame, all on one
    machine; the last column joins two probes (3-object agents only; non-stationary agents at 1500)."""
    rels = [
        ("prior, no contact features", "docs/bench/transfer_amd_default.json"),
        ("prior + contact sweep (prior_spin rolling)", "docs/bench/transfer_contact.json"),
        ("prior + reach 0.23 + frame pair", "docs/bench/transfer_pair.json"),
    ]

    runs = [load(rel) for _, rel in rels] + [merged_probe(*CONTACT_PROBE)]
    labels = [label for label, _ in rels] + ["prior + reach 0.23 + frame pair + contact sweep (probes)"]
    mach = {r["machine"]["cpu"] for r in runs}
    assert len(mach) == 1, f"the columns ran on different CPU models: {mach}"
    box = "three_objects/box"
    three = "three_objects/stationary/27/agent"
    per = [
        ", ".join(
            f"{v:.3f}"
            for v in sorted(
                e["scene"][box]["vel_pushed_ms"]
                for rr in run["runs"]
                if rr["key"] == three
                for e in rr["evals"]
                if str(e["budget"]) == "3000"
            )
        )
        for run in runs
    ]
    head = (
        f"All columns on {next(iter(mach))}, {runs[0]['machine']['nproc']} vCPUs, "
        f"{runs[0]['started_utc'][:10]} (commits {'; '.join(r['git']['commit'] for r in runs)}):\n\n"
    )
    return (
        head
        + tables.levers(list(zip(labels, runs))).rstrip()
        + "\n\n"
        + "Inside the box, velocity [m/s] per seed of the 27-action agent: "
        + "; ".join(f"{label}: {p}" for label, p in zip(labels, per))
        + ".\n\n"
        + source(*(rel for _, rel in rels), *CONTACT_PROBE)
    )


def block_transfer_small_budgets(rel: str = "docs/bench/transfer_small_budgets.json") -> str:
    """Curiosity against random choices and the count sweep before the agent has tried every triple."""

    d = load(rel)
    rows = []
    for pol, per in d["ratios"].items():
        for b, sets in sorted(per.items(), key=lambda kv: int(kv[0])):
            off = [sets[g] for g in tables.TRANSFER_SETS]
            rows.append(
                [
                    pol.split("/")[0],
                    b,
                    fmt(sets["three_objects/action_set"], 2),
                    fmt(tables.geometric_mean(off), 2),
                    f"{fmt(min(off), 2)}..{fmt(max(off), 2)}",
                ]
            )
    return (
        f"`{d['command']}` ({d['machine']['cpu']}, {d['machine']['nproc']} vCPUs, {d['started_utc'][:10]}, "
        f"commit {d['git']['commit']}; seeds {', '.join(map(str, d['profile']['seeds']))}; today's default "
        f"predictor): the other policy's error over the agent's, pushed sphere position, medians over seeds "
        f"(above 1: curiosity's data taught the better predictor):\n\n"
        + rp.markdown_table(
            ["data", "interactions", "action set", "transfer sets, geometric mean", "transfer sets, min..max"], rows
        )
        + "\n\n"
        + source(rel)
    )


COUNT_PROBES = (
    "docs/bench/transfer_probe_counts_pair_contact.json",
    "docs/bench/transfer_probe_counts_pair_contact_seeds12.json",
)


def count_matrix(agg: dict, budget: str = "3000") -> tuple[list, list]:
    """Pushed-sphere position error [mm] of the agents' predictors of each object count on every
    scene's action set and box pushes (off the diagonal: zero-shot): (header, rows)."""

    counts = tables.COUNTS
    head = ["trained on (seeds)"] + [f"{n} objects, {g}" for n in counts.values() for g in ("action set", "box")]
    rows = []
    for ta, na in counts.items():
        cell = agg[f"{ta}/stationary/27/agent"][budget]
        rows.append(
            [f"{na} objects ({', '.join(map(str, cell['seeds']))})"]
            + [
                tables.fmt(tables._med(cell, "scene", f"{tb}/{g}", "pos_pushed_m"), 1000)
                for tb in counts
                for g in ("action_set", "box")
            ]
        )
    return head, rows


OFFLINE_PAIR = "docs/bench/transfer_offline_pair.json"


# the rollout options (prior_damping + train_objects all) fitted offline on the default non-stationary agent's play
NS_OFFLINE = "docs/bench/transfer_ns_offline_damping_all.json"


def block_transfer_offline() -> str:
    """Zero-shot and the one-frame sets of predictors fitted offline (train_offline.fit) with reach + pair
    frame on the default agent's own transitions (bench_transfer --offline-set): the exploration is the
    default's, so Table 1 is untouched by the options."""

    d = load(OFFLINE_PAIR)
    assert d["profile"]["offline"] and not d["profile"]["overrides"], "not the default agent with an offline fit"
    agg = d["aggregate"]
    t = d["targets"]
    zs = t["zero_shot_over_in_distribution"]
    head, rows = count_matrix(agg)
    pairs = ", ".join(f"{k.split(' @ ')[0]} {v:.2f}" for k, v in zs["per_pair"].items())
    opts = " ".join(f"--offline-set {k}={v}" for k, v in d["profile"]["offline"].items())
    fits = []
    for sc, n in tables.COUNTS.items():
        f = agg[f"{sc}/stationary/27/agent"]["3000"]["offline"]
        fits.append(
            f"{n} objects: kept epoch {f['kept_epoch']['median']:.0f} "
            f"({f['kept_epoch']['min']:.0f}..{f['kept_epoch']['max']:.0f}) of "
            f"{f['epochs_run']['median']:.0f} run"
        )
    online = load(GLANCE_ONE_FRAME)["targets"]
    online_zs = load(GLANCE_ZERO_SHOT)["targets"]["zero_shot_over_in_distribution"]["value"]
    ok = lambda m: "met" if m else "not met"  # noqa: E731
    return (
        f"`bench_transfer.py --budgets 3000 --selectors agent --count-seeds 0 1 2 --skip ns {opts}` "
        f"({d['machine']['cpu']}, {d['machine']['nproc']} vCPUs, {d['started_utc'][:10]}, commit "
        f"{d['git']['commit']}): the default agent explores as always, and at 3000 "
        f"interactions a new predictor with these options is fitted offline on its transitions (train_offline's "
        f"defaults: early stopping on a fifth held out) and evaluated in its place. Pushed sphere position error "
        f"[mm], median (min..max) over seeds, on every scene's resting layout (off the diagonal: zero-shot):\n\n"
        + rp.markdown_table(head, rows)
        + "\n\n"
        f"Zero-shot over in-distribution (box pushes, ratio of medians): {pairs}; worst **{zs['value']:.2f}** "
        f"(target: at most 2): {ok(zs['met'])}; the online default's worst is {online_zs:.2f}. On 3 objects the "
        f"same fitted predictors give, inside the box off the action set, {t['box_pushed_mm']['value']:.2f} mm / "
        f"{t['box_pushed_ms']['value']:.3f} m/s ({ok(t['box_pushed_mm']['met'] and t['box_pushed_ms']['met'])}; "
        f"the online default {online['box_pushed_mm']['value']:.2f} mm / {online['box_pushed_ms']['value']:.3f} "
        f"m/s) and on the action set, the very pushes they were fitted on, {t['action_set_pushed_mm']['value']:.2f} mm "
        f"({ok(t['action_set_pushed_mm']['met'])}; online {online['action_set_pushed_mm']['value']:.2f} mm). "
        f"The fits: {'; '.join(fits)}.\n\n" + source(OFFLINE_PAIR, GLANCE_ONE_FRAME, GLANCE_ZERO_SHOT)
    )


OFFLINE_DEFAULT = "docs/bench/transfer_offline_default.json"  # the control: fitted offline, no option changed


OFFLINE_PAIR_RANDOM = "docs/bench/transfer_offline_pair_random.json"  # reach + pair offline, agent and random


OFFLINE_SMALL = "docs/bench/transfer_small_offline_default.json"  # fitted offline at 100 and 215 interactions


DISTINCT = "docs/bench/distinct.json"


def _random_over_agent(d: dict, budget: str) -> tuple[float, float]:
    """(geometric mean of random / agent over the transfer sets, the same on the action set) at `budget`."""

    per = d["ratios"]["random/agent"][budget]
    return (
        tables.geometric_mean(per[k] for k in tables.TRANSFER_SETS),
        per["three_objects/action_set"],
    )


def block_transfer_offline_control() -> str:
    """Is the zero-shot gain the options' or the offline fit's? The online default, the control (fitted
    offline, no option changed) and reach + pair fitted offline, side by side; and curiosity over random
    for each."""
    online, ctrl, pair = load(GLANCE_ONE_FRAME), load(OFFLINE_DEFAULT), load(OFFLINE_PAIR)
    pair_random = load(OFFLINE_PAIR_RANDOM)
    assert ctrl["profile"]["offline"] == {} and not ctrl["profile"]["overrides"], "not the control"
    assert pair_random["profile"]["offline"] == pair["profile"]["offline"], "not the same options"
    zs_online = load(GLANCE_ZERO_SHOT)["targets"]["zero_shot_over_in_distribution"]["value"]

    def row(label, one, zs, rnd):
        t = one["targets"]
        return [
            label,
            f"{zs:.2f}",
            f"{t['box_pushed_mm']['value']:.2f} / {t['box_pushed_ms']['value']:.3f}",
            f"{t['action_set_pushed_mm']['value']:.2f}",
            f"{rnd[0]:.2f} ({rnd[1]:.2f})",
        ]

    zs = lambda d: d["targets"]["zero_shot_over_in_distribution"]["value"]  # noqa: E731
    rows = [
        row("the run's own predictor, online (default options)", online, zs_online, _random_over_agent(online, "3000")),
        row("fitted offline, default options (`--offline-set none`)", ctrl, zs(ctrl), _random_over_agent(ctrl, "3000")),
        row("fitted offline, `reach: 0.23` + `frame: pair`", pair, zs(pair), _random_over_agent(pair_random, "3000")),
    ]
    same_agent = pair_random["aggregate"]["three_objects/stationary/27/agent"]["3000"]
    mine = pair["aggregate"]["three_objects/stationary/27/agent"]["3000"]
    group = same_agent["scene"]["three_objects/box"]["pos_pushed_m"]["median"]
    again = abs(group - mine["scene"]["three_objects/box"]["pos_pushed_m"]["median"]) < 1e-12
    return (
        f"`{ctrl['command']}` ({ctrl['machine']['cpu']}, {ctrl['machine']['nproc']} vCPUs, "
        f"{ctrl['started_utc'][:10]}, commit {ctrl['git']['commit']}): the control, the same fit with no option "
        f"changed; and `{pair_random['command']}` (commit {pair_random['git']['commit']}): reach + pair fitted "
        f"offline on the data of random choices too. All at 3000 interactions, medians over three seeds; "
        f"pushed sphere position error [mm] (velocity [m/s]); the last column is random's error over the "
        f"agent's (above 1: curiosity's data gave the better predictor), the geometric mean over the ten "
        f"transfer sets (and on the action set):\n\n"
        + rp.markdown_table(
            [
                "predictor evaluated",
                "worst zero-shot pair (target: at most 2)",
                "3 objects, box (at most 1 / 0.05)",
                "3 objects, action set (at most 0.5)",
                "random / agent (target: at least 2)",
            ],
            rows,
        )
        + "\n\n"
        f"The agent's three runs in the second artefact are the same runs as in "
        f"`{pathlib.PurePath(OFFLINE_PAIR).name}` "
        f"(seeded, deterministic): {'the same box error to the last digit' if again else 'NOT the same box error'}.\n\n"
        + source(OFFLINE_DEFAULT, OFFLINE_PAIR, OFFLINE_PAIR_RANDOM, GLANCE_ONE_FRAME, GLANCE_ZERO_SHOT)
    )


JITTER = "docs/bench/transfer_reset_jitter.json"  # trained with a new layout at each reset (reset_jitter)


JITTER_CONTROL = "docs/bench/transfer_reset_jitter_control.json"  # the same command without it, same commit


JITTER_GROUPS = ["action_set", "box", "jitter_1cm", "jitter_3cm", "jitter_5cm", "rotated", "mirrored", "masses_radii"]


def _pushed_mm(scene_cells: dict, group: str) -> str:
    """The pushed sphere's median position error [mm] of one set group in an aggregate cell's 'scene'."""
    return f"{1000 * scene_cells[group]['pos_pushed_m']['median']:.2f}"


def block_transfer_reset_jitter() -> str:
    """A world that draws a new layout at each reset against the scene's fixed layout, the same command and
    commit: the pushed sphere's errors on the 3-object sets per policy, random / agent, and what it costs."""
    sets = tables.TRANSFER_SETS

    jit, ctl = load(JITTER), load(JITTER_CONTROL)
    assert jit["profile"].get("reset_jitter", 0.0) > 0.0 and ctl["profile"].get("reset_jitter", 0.0) == 0.0
    commits = jit["git"]["commit"], ctl["git"]["commit"]
    same_code = (
        commits[0] == commits[1]
        or subprocess.run(["git", "diff", "--quiet", *commits, "--", "ros_ws", "benchmarks"], cwd=ROOT).returncode == 0
    )
    assert same_code, f"the two runs are not of the same code ({commits})"
    m = jit["profile"]["reset_jitter"]
    budget = str(max(jit["profile"]["budgets"]))
    rows = []
    for sel in jit["profile"]["selectors"]:
        for label, d in (("scene's layout", ctl), (f"reset_jitter {m * 100:g} cm", jit)):
            cell = d["aggregate"][f"three_objects/stationary/27/{sel}"][budget]["scene"]
            ratio = (
                "-"
                if sel == "agent"
                else f"{tables.geometric_mean(d['ratios'][f'{sel}/agent'][budget][k] for k in sets):.2f}"
            )
            rows.append([sel, label] + [_pushed_mm(cell, f"three_objects/{g}") for g in JITTER_GROUPS] + [ratio])

    def runs(d, sel):
        return [r for r in d["runs"] if r["key"] == f"three_objects/stationary/27/{sel}"]

    def speed(d, sel):
        return statistics.median(r["interactions_per_s"] for r in runs(d, sel))

    def full_at(d):
        return [r["evals"][-1]["full_at"] for r in runs(d, "agent")]

    zs = {
        d_name: {
            sc: 1000
            * d["aggregate"]["three_objects/stationary/27/agent"][budget]["scene"][f"{sc}/box"]["pos_pushed_m"][
                "median"
            ]
            for sc in ("six_objects", "eight_objects")
        }
        for d_name, d in (("ctl", ctl), ("jit", jit))
    }
    fa_c, fa_j = full_at(ctl), full_at(jit)
    at = (
        f"commit {commits[0]}"
        if commits[0] == commits[1]
        else (f"commits {commits[0]} and {commits[1]}, which differ in no file under ros_ws/ or benchmarks/")
    )
    return (
        f"`{jit['command']}` and the same without `--reset-jitter` (`{JITTER_CONTROL}`), {at} "
        f"({jit['machine']['cpu']}, {jit['machine']['nproc']} vCPUs, {jit['started_utc'][:10]}): "
        f"3 objects / 27 actions, {budget} interactions, seeds {', '.join(map(str, jit['profile']['seeds']))}; pushed "
        f"sphere position error [mm], median over seeds, on the sets the simulator generates (their layouts come from "
        f"the sets' own seed, never a training run's); the last column is that policy's error over the agent's in "
        f"the same world, the geometric mean over the ten transfer sets (target: at least 2):\n\n"
        + rp.markdown_table(["policy", "trained in", *[g.replace("_", " ") for g in JITTER_GROUPS], "x agent"], rows)
        + "\n\n"
        f"What it costs: the agent trains at {speed(jit, 'agent'):.1f} interactions/s with a new layout at each reset "
        f"against {speed(ctl, 'agent'):.1f} on the scene's (random choices {speed(jit, 'random'):.1f} against "
        f"{speed(ctl, 'random'):.1f}; median over seeds, two runs side by side). Every state is new, so the "
        f"DQN and the predictor encode every sampled state instead of one. Full coverage (the paper's metric, "
        f"162 triples), per seed: {', '.join(map(str, fa_j))} interactions with it, {', '.join(map(str, fa_c))} "
        f"without. Zero-shot, the agent's 3-object predictor on the 6- and 8-object box pushes: "
        f"{zs['jit']['six_objects']:.2f} / {zs['jit']['eight_objects']:.2f} mm with it, "
        f"{zs['ctl']['six_objects']:.2f} / {zs['ctl']['eight_objects']:.2f} mm without.\n\n"
        + source(JITTER, JITTER_CONTROL)
    )


JITTER_OFFLINE = "docs/bench/transfer_reset_jitter_offline_pair.json"  # reach + pair fitted offline, new layouts


JITTER_OFFLINE_CONTROL = "docs/bench/transfer_reset_jitter_offline_pair_control.json"  # the same, scene's layout


def block_transfer_reset_jitter_offline() -> str:
    """The transfer preset's options fitted offline on the agent's play with a new layout at each reset,
    against the same fit on the scene's fixed layout: the 3-object sets and the zero-shot box pushes."""
    jit, ctl = load(JITTER_OFFLINE), load(JITTER_OFFLINE_CONTROL)
    assert jit["profile"]["offline"] == ctl["profile"]["offline"] and jit["profile"]["offline"], "not the same fit"
    assert jit["profile"].get("reset_jitter", 0.0) > 0.0 and ctl["profile"].get("reset_jitter", 0.0) == 0.0
    m = jit["profile"]["reset_jitter"]
    rows = []
    for label, d in (("scene's layout", ctl), (f"reset_jitter {m * 100:g} cm", jit)):
        cell = d["aggregate"]["three_objects/stationary/27/agent"]["3000"]
        sc = cell["scene"]
        fit = cell["offline"]
        rows.append(
            [label]
            + [_pushed_mm(sc, f"three_objects/{g}") for g in JITTER_GROUPS]
            + [_pushed_mm(sc, f"{c}/box") for c in ("six_objects", "eight_objects")]
            + [f"{fit['kept_epoch']['median']:.0f}"]
        )
    opts = " ".join(f"--offline-set {k}={v}" for k, v in jit["profile"]["offline"].items())
    return (
        f"`{jit['command']}` (commit {jit['git']['commit']}) and the same without `--reset-jitter` (commit "
        f"{ctl['git']['commit']}; {jit['machine']['cpu']}, {jit['machine']['nproc']} vCPUs, "
        f"{jit['started_utc'][:10]}): "
        f"the default agent explores, and at 3000 interactions a new predictor with `{opts}` is fitted "
        f"offline on its transitions (train_offline's defaults) and evaluated in its place; pushed sphere position "
        f"error [mm], median over seeds {', '.join(map(str, jit['profile']['seeds']))}; the last three columns are "
        f"zero-shot (box pushes on the 6- and 8-object scenes) and the epoch the fit kept:\n\n"
        + rp.markdown_table(
            [
                "agent's play in",
                *[g.replace("_", " ") for g in JITTER_GROUPS],
                "6 objects, box",
                "8 objects, box",
                "kept epoch",
            ],
            rows,
        )
        + "\n\n"
        + source(JITTER_OFFLINE, JITTER_OFFLINE_CONTROL)
    )


NS_SELECTORS = "docs/bench/transfer_ns_selectors.json"  # the non-stationary predictors of agent and random play


def block_transfer_ns_selectors() -> str:
    """Curiosity against random choices where every state is new: the non-stationary predictors of each
    policy's play, on the transfer sets and on the rollouts, and the ratios tables.ns_ratios gives."""
    d = load(NS_SELECTORS)
    hs = d["sets"]["rollout_cases"]["horizons"]
    sels = d["profile"]["ns_selectors"]
    rows = []
    for b in map(str, d["profile"]["ns_budgets"]):
        for sel in sels:
            c = d["aggregate"][f"three_objects/non_stationary/9/{sel}"][b]
            ro = c["rollout"]
            full = [
                next(e["full_at"] for e in r["evals"] if str(e["budget"]) == b)
                for r in sorted(
                    (r for r in d["runs"] if r["key"] == f"three_objects/non_stationary/9/{sel}"),
                    key=lambda r: r["seed"],
                )
            ]
            rows.append(
                [
                    f"{sel} @ {b}",
                    ", ".join(str(x) if x else "not reached" for x in full),
                    _pushed_mm(c["scene"], "three_objects/box"),
                    *[f"{ro['pos_err_m'][hs.index(h)]['median']:.3f}" for h in (10, 45)],
                    f"{100 * ro['interpenetration_pred_all_frames']['median']:.1f} %",
                ]
            )
    ratio = d["ns_ratios"]["random/agent"]
    lines = [
        f"at {b}: {c['transfer_sets']:.2f} on the transfer sets, {c['action_set']:.2f} on the action set, "
        f"{c['rollout_h10']:.2f} and {c['rollout_h45']:.2f} on the rollouts at 10 and 45 frames"
        for b, c in ratio.items()
    ]
    return (
        f"`{d['command']}` ({d['machine']['cpu']}, {d['machine']['nproc']} vCPUs, {d['started_utc'][:10]}, commit "
        f"{d['git']['commit']}): the non-stationary problem (3 objects, 9 actions), seeds "
        f"{', '.join(map(str, d['profile']['ns_seeds']))}, the predictor of the agent's play and of random "
        f"choices', medians over seeds: full coverage of the 54 triples (the paper's metric; per seed), the "
        f"pushed sphere inside the action "
        f"box [mm], and all spheres' error on the 51 colliding rollouts after 10 and 45 frames [m]:\n\n"
        + rp.markdown_table(
            [
                "policy @ interactions",
                "full coverage at",
                "box [mm]",
                "rollout, 10 frames [m]",
                "rollout, 45 frames [m]",
                "frames interpenetrating",
            ],
            rows,
        )
        + "\n\n"
        "Random's error over the agent's (above 1: curiosity's data gave the better predictor): "
        + "; ".join(lines)
        + ".\n\n"
        + source(NS_SELECTORS)
    )


SELECTORS_75 = "docs/bench/transfer_75_selectors.json"  # agent, random and sweep trained on the 75 actions


def _full_at_per_seed(d: dict, key: str) -> list:
    """A bench_transfer artefact's full coverage (at its last budget) of the runs of `key`, in seed order."""
    return [
        r["evals"][-1]["full_at"] for r in sorted((r for r in d["runs"] if r["key"] == key), key=lambda r: r["seed"])
    ]


def block_transfer_75_selectors() -> str:
    """Curiosity against random choices and the count sweep with the 75 actions (several magnitudes): each
    policy's full coverage (the paper's metric), its predictor's pushed-sphere errors, and other / agent."""
    sets = tables.TRANSFER_SETS

    d = load(SELECTORS_75)
    per = d["action_set_ratios"]["75"]
    budget = str(max(d["profile"]["budgets"]))
    rows = []
    for sel in d["profile"]["action_set_selectors"]:
        key = f"three_objects/stationary/75/{sel}"
        cell = d["aggregate"][key][budget]["scene"]
        full = _full_at_per_seed(d, key)
        ratio = (
            "-"
            if sel == "agent"
            else f"{tables.geometric_mean(per[f'{sel}/agent'][budget][k] for k in sets):.2f}"
        )
        rows.append(
            [f"{sel}, 75 actions", ", ".join(str(x) if x else "not reached" for x in full)]
            + [_pushed_mm(cell, f"three_objects/{g}") for g in JITTER_GROUPS]
            + [ratio]
        )
    cell = d["aggregate"]["three_objects/stationary/27/agent"][budget]["scene"]
    full = _full_at_per_seed(d, "three_objects/stationary/27/agent")
    rows.append(
        ["agent, 27 actions", ", ".join(map(str, full))]
        + [_pushed_mm(cell, f"three_objects/{g}") for g in JITTER_GROUPS]
        + ["-"]
    )
    return (
        f"`{d['command']}` ({d['machine']['cpu']}, {d['machine']['nproc']} vCPUs, {d['started_utc'][:10]}, commit "
        f"{d['git']['commit']}): 3 objects, {budget} interactions, seeds {', '.join(map(str, d['profile']['seeds']))}; "
        f"full coverage per seed (the paper's metric; K = 450 triples with the 75 actions, 162 with the 27), and the "
        f"pushed sphere's position error [mm], median over seeds ('action set' is the 27 actions, a subset of the 75); "
        f"the last column is that policy's error over the agent's, the geometric mean over the ten transfer sets "
        f"(target: at least 2):\n\n"
        + rp.markdown_table(
            ["policy", "full coverage at", *[g.replace("_", " ") for g in JITTER_GROUPS], "other / agent"], rows
        )
        + "\n\n"
        + source(SELECTORS_75)
    )


def block_transfer_data() -> str:
    """Why curiosity's data cannot be twice random's in the stationary problem: the distinct transitions each
    policy collects (bench_distinct), and random / agent of predictors fitted offline at small budgets."""
    d = load(DISTINCT)
    small = load(OFFLINE_SMALL)
    budgets = d["profile"]["budgets"]
    rows = []
    for sel in d["profile"]["selectors"]:
        runs = [r for r in d["runs"] if r["selector"] == sel and r["mode"] == "stationary"]
        by = {b: [next(x for x in r["rows"] if x["interactions"] == b) for r in runs] for b in budgets}
        rows.append(
            [sel]
            + [
                f"{statistics.median(x['distinct_pushes'] for x in by[b]):.0f} "
                f"({min(x['distinct_pushes'] for x in by[b])}..{max(x['distinct_pushes'] for x in by[b])})"
                for b in budgets
            ]
            + [f"{min(x['fewest_copies'] for x in by[budgets[-1]])}..{max(x['most_copies'] for x in by[budgets[-1]])}"]
        )
        assert all(x["distinct_transitions"] == x["distinct_pushes"] for b in budgets for x in by[b])
    ns = {r["selector"]: r["rows"][-1] for r in d["runs"] if r["mode"] == "non_stationary"}
    ratio = {b: _random_over_agent(small, b) for b in ("100", "215")}
    cov = {
        sel: small["aggregate"][f"three_objects/stationary/27/{sel}"]["215"]["coverage"]["median"]
        for sel in ("agent", "random")
    }
    t = small["targets"]
    n_seeds = len(d["profile"]["seeds"])
    return (
        f"`{d['command']}` ({d['machine']['cpu']}, {d['machine']['nproc']} vCPUs, {d['started_utc'][:10]}, commit "
        f"{d['git']['commit']}): distinct pushes (sphere, force) in each policy's prediction buffer, 3 objects / "
        f"27 actions, median (min..max) over {n_seeds} seeds; of 81 possible. The distinct transitions (whole "
        f"before and after states) are the distinct pushes in every row, as the stationary problem makes them:\n\n"
        + rp.markdown_table(
            ["policy"]
            + [f"{b} interactions" for b in budgets]
            + [f"copies of one push at {budgets[-1]} (fewest..most)"],
            rows,
        )
        + "\n\n"
        f"In the non-stationary problem (9 actions, seed {d['profile']['seeds'][0]}) {ns['agent']['interactions']} "
        f"interactions start from {ns['agent']['distinct_start_states']} distinct states for the agent and "
        f"{ns['random']['distinct_start_states']} for random choices. Fitted offline on the agent's and on random "
        f"data at small budgets (`{small['command']}`, commit {small['git']['commit']}), random / agent: at 100 "
        f"interactions {ratio['100'][0]:.2f} on the transfer sets and {ratio['100'][1]:.2f} on the action set; at "
        f"215 {ratio['215'][0]:.2f} and {ratio['215'][1]:.2f} (action coverage, the paper's metric, at 215: the "
        f"agent's median "
        f"{cov['agent']:.2f}, random's {cov['random']:.2f}). The agent's fit at 215 already gives "
        f"{t['box_pushed_mm']['value']:.2f} mm / {t['box_pushed_ms']['value']:.3f} m/s inside the box and "
        f"{t['action_set_pushed_mm']['value']:.2f} mm on the action set.\n\n" + source(DISTINCT, OFFLINE_SMALL)
    )


def block_transfer_counts() -> str:
    """Zero-shot to other object counts with reach + pair frame + contact sweep: one probe with the 3-object
    agents and the 6- and 8-object agents of seed 0, one with the 6- and 8-object agents of seeds 1 and 2
    (the same sets, predictor and machine), their runs aggregated together as bench_transfer does."""

    a, b = (load(rel) for rel in COUNT_PROBES)
    assert a["profile"]["overrides"] == b["profile"]["overrides"], "the two probes test different predictors"
    assert a["sets"] == b["sets"], "the two probes evaluated different sets"
    assert a["machine"]["cpu"] == b["machine"]["cpu"], "the two probes ran on different CPU models"
    runs = a["runs"] + b["runs"]
    keys = [(r["key"], r["seed"]) for r in runs]
    assert len(keys) == len(set(keys)), "a run is in both probes"
    agg = tables.aggregate(runs)
    zs = tables.targets(agg)["zero_shot_over_in_distribution"]
    head, rows = count_matrix(agg)
    pairs = ", ".join(f"{k.split(' @ ')[0]} {v:.2f}" for k, v in zs["per_pair"].items())
    overrides = " ".join(f"--set {k}={v}" for k, v in a["profile"]["overrides"].items())
    return (
        f"`bench_transfer.py --budgets 3000 --selectors agent --skip ns {overrides}` with `--count-seeds 0`, "
        f"then `--count-seeds 1 2 --skip three ns` ({a['machine']['cpu']}, {a['machine']['nproc']} vCPUs, "
        f"{a['started_utc'][:10]}; commits {a['git']['commit']}, {b['git']['commit']}): the agents' predictors "
        f"after 3000 interactions on the 27 actions, pushed sphere position error [mm], median (min..max) over "
        f"seeds, on every scene's resting layout (off the diagonal: zero-shot):\n\n"
        + rp.markdown_table(head, rows)
        + "\n\n"
        f"Zero-shot over in-distribution (box pushes, ratio of medians): {pairs}; worst "
        f"{zs['value']:.2f} (target: at most 2): {'met' if zs['value'] <= 2.0 else 'not met'}.\n\n"
        + source(*COUNT_PROBES)
    )


NS_CARRIED = [
    ("`prior_spin: rolling` (the spin restarted each frame)", "docs/bench/transfer_contact.json"),
    ("`prior_spin: carried`", "docs/bench/transfer_ns_carried.json"),
    ("`prior_spin: carried` + `reach: 0.23` + `frame: pair` (opt-in)", "docs/bench/transfer_ns_carried_pair.json"),
]


# The default (carried) again, to twice the budget: does more non-stationary play reach the rollout targets?
NS_LONGER = [NS_CARRIED[1], ("the default (`prior_spin: carried`), to 20000", "docs/bench/transfer_ns_20000.json")]


def block_transfer_ns_carried(table=None, ref_rows=()) -> str:
    """The non-stationary agents with the spin restarted each frame and carried, the same seeds, cases and
    budgets, run the same day; medians over seeds with the range, and the rollout targets (for every
    row after the first). `ref_rows`: reference rows of the last run's artefact (bench_transfer's
    'references', no learning) appended under the runs."""
    table = NS_CARRIED if table is None else table
    key = "three_objects/non_stationary/9/agent"
    runs = [(label, rel, load(rel)) for label, rel in table]
    first = runs[0][2]
    for _, rel, d in runs:  # the rows must be comparable: same sets, seeds and machine
        assert d["profile"]["ns_seeds"] == first["profile"]["ns_seeds"], rel
        assert set(first["profile"]["ns_budgets"]) & set(d["profile"]["ns_budgets"]), rel
        assert d["sets"]["rollout_cases"] == first["sets"]["rollout_cases"], rel
        assert d["machine"]["cpu"] == first["machine"]["cpu"], rel
    hs = first["sets"]["rollout_cases"]["horizons"]
    rows, last = [], {}
    for label, _, d in runs:
        for budget in map(str, d["profile"]["ns_budgets"]):
            ro = d["aggregate"][key][budget]["rollout"]
            def cell(s, k=1.0, digits=3):
                return f"{k * s['median']:.{digits}f} ({k * s['min']:.{digits}f}..{k * s['max']:.{digits}f})"

            box = d["aggregate"][key][budget]["trained"]["three_objects/box"]
            rows.append(
                [
                    f"{label} @ {budget}",
                    *(cell(ro["pos_err_m"][hs.index(h)]) for h in hs),
                    cell(ro["interpenetration_pred_all_frames"], 100.0, 1),
                    cell(ro["vel_err_ms"][0]),
                    f"{cell(box['pos_pushed_m'], 1000.0, 2)} / {cell(box['vel_pushed_ms'])}",
                ]
            )
            last[label] = (budget, ro)
    for name in ref_rows:  # one value each: the references do not depend on a seed
        ref = runs[-1][2]["references"][name]
        ro_ref, box = ref["rollout"], ref["scene"]["three_objects/box"]  # no Featurizer: its "trained" is empty
        rows.append(
            [
                f"reference: {name}",
                *(f"{ro_ref['pos_err_m'][hs.index(h)]:.3f}" for h in hs),
                f"{100 * ro_ref['interpenetration_pred_all_frames']:.1f}",
                f"{ro_ref['vel_err_ms'][0]:.3f}",
                f"{1000 * box['pos_pushed_m']:.2f} / {box['vel_pushed_ms']:.3f}",
            ]
        )
    verdict = lambda ok: "met" if ok else "not met"  # noqa: E731

    def near(x, target):  # one more digit where three would print the target for a value just above it
        return f"{x:.4f}" if x > target and float(f"{x:.3f}") <= target else f"{x:.3f}"

    lines = []
    for label, _, d in runs[1:]:  # the carried rows, at each budget
        for budget in map(str, d["profile"]["ns_budgets"]):
            ro = d["aggregate"][key][budget]["rollout"]
            med = lambda i, ro=ro: ro["pos_err_m"][hs.index(i)]["median"]  # noqa: E731
            pen = 100.0 * ro["interpenetration_pred_all_frames"]["median"]
            lines.append(
                f"- {label} @ {budget}: {near(med(10), 0.02)} m at 10 frames (target: at most 0.02): "
                f"{verdict(med(10) <= 0.02)}; {near(med(45), 0.10)} m at 45 frames (target: at most 0.10): "
                f"{verdict(med(45) <= 0.10)}; {pen:.1f} % of frames interpenetrating (target: at most "
                f"2 %): {verdict(pen <= 2.0)}"
            )
    targets = "The rollout targets (medians over the seeds):\n\n" + "\n".join(lines)
    m = first["machine"]
    runs_of = "; ".join(
        f"{label}: `{d['command'].split('bench_transfer.py', 1)[-1].strip() or 'the full run'}`, "
        f"commit {d['git']['commit']}, {d['started_utc'][:10]}"
        for label, _, d in runs
    )
    head = (
        f"`bench_transfer.py` on {m['cpu']}, {m['nproc']} vCPUs ({runs_of}): the non-stationary agents "
        f"(3 objects, 9 actions, seeds {', '.join(map(str, first['profile']['ns_seeds']))}), all spheres' "
        f"position error [m] after h "
        f"frames on the 51 colliding cases, median (min..max) over seeds; the predicted frames that "
        f"interpenetrate [%] (pybullet: "
        f"{100 * ro['interpenetration_true_all_frames']['median']:.1f} %); all spheres' velocity error after "
        f"one frame of the rollouts [m/s]; and the same predictor on one-frame pushes from rest inside the "
        f"action box, pushed sphere, position [mm] / velocity [m/s]:\n\n"
    )
    return (
        head
        + rp.markdown_table(
            ["predictor @ interactions", *(f"h={h}" for h in hs), "interpenetrating %", "velocity, h=1", "box"], rows
        )
        + "\n\n"
        + targets
        + "\n\n"
        + source(*(rel for _, rel in table))
    )


NS_PARTS = "docs/bench/transfer_ns_parts.json"


# predictor.train_objects: 'all' (opt-in) beside the default, the same seeds, cases and budgets
NS_TRAIN_OBJECTS = [
    ("the default", NS_PARTS),
    ("`train_objects: all` (opt-in)", "docs/bench/transfer_ns_all_objects.json"),
]


# predictor.prior_damping: true (opt-in) beside the default, the same seeds, cases and budgets
NS_DAMPING = [("the default", NS_PARTS), ("`prior_damping: true` (opt-in)", "docs/bench/transfer_ns_damping.json")]


# both opt-ins together (the `rollouts` preset), beside each alone: its 1500 (the reproduction's budget) was
# run on its own after 3000 and 10000, the same seeds and cases
NS_DAMPING_ALL = [
    ("`prior_damping: true`", NS_DAMPING[1][1]),
    ("`train_objects: all`", NS_TRAIN_OBJECTS[1][1]),
    ("both", "docs/bench/transfer_ns_damping_all_objects_1500.json"),
    ("both", "docs/bench/transfer_ns_damping_all_objects.json"),
]


def block_transfer_ns_parts(rels, against: str | None = NS_CARRIED[1][1], budgets=None) -> str:
    """Where the rollout error comes from (evaluation.rollout_parts): the whole rollout, the push's frame alone
    (then pybullet), the later frames alone (pybullet's first frame, then the predictor), per run of `rels`
    (label, artefact) at each budget; bench_hidden_spin's spin-unknown row is the floor of a model of the
    paper's state. With `against`, the first run repeats that committed run, and its whole-rollout rows
    must equal it."""
    key = "three_objects/non_stationary/9/agent"
    runs, hs_d = [(label, load(rel)) for label, rel in rels], load("docs/bench/hidden_spin.json")
    d = runs[0][1]
    hs = d["sets"]["rollout_cases"]["horizons"]
    assert hs_d["horizons"] == hs
    for _, r in runs:
        assert r["sets"]["rollout_cases"] == d["sets"]["rollout_cases"] and r["machine"]["cpu"] == d["machine"]["cpu"]
        assert r["profile"]["ns_seeds"] == d["profile"]["ns_seeds"]
    ref = load(against) if against else None
    cols = [h for h in hs if h > 1]
    rows = []
    for budget in map(
        str, sorted({b for _, r in runs for b in r["profile"]["ns_budgets"] if budgets is None or b in budgets})
    ):
        for n_run, (run_label, r) in enumerate(runs):
            if budget not in r["aggregate"][key]:  # a run of other budgets
                continue
            ro = r["aggregate"][key][budget]["rollout"]
            if ref is not None and n_run == 0:
                assert ro["pos_err_m"] == ref["aggregate"][key][budget]["rollout"]["pos_err_m"], (
                    f"the rerun's {budget} differs from {against}"
                )
            for label, m in (
                ("whole rollout", "pos_err_m"),
                ("push frame only", "first_frame_only_pos_err_m"),
                ("later frames only", "after_first_frame_pos_err_m"),
            ):
                rows.append(
                    [
                        f"{run_label} @ {budget}, {label}",
                        *(
                            f"{ro[m][hs.index(h)]['median']:.3f} ({ro[m][hs.index(h)]['min']:.3f}.."
                            f"{ro[m][hs.index(h)]['max']:.3f})"
                            for h in cols
                        ),
                    ]
                )
    floor = hs_d["rows"]["no spin"]["pos_err_m"]
    rows.append(
        ["pybullet from the start without its spin (`hidden_spin`)", *(f"{floor[hs.index(h)]:.3f}" for h in cols)]
    )
    m = d["machine"]
    what = "; ".join(
        f"{label}: `bench_transfer.py {r['command'].split('bench_transfer.py', 1)[-1].strip()}`, commit "
        f"{r['git']['commit']}, {r['started_utc'][:10]}"
        for label, r in runs
    )
    head = (
        f"{what} ({m['cpu']}, {m['nproc']} vCPUs): the predictors of the non-stationary agents, seeds "
        f"{', '.join(map(str, d['profile']['ns_seeds']))}, on the 51 colliding cases; all spheres' position "
        "error [m] after h frames, median (min..max) over seeds. *Push frame only*: the predictor's first frame, "
        "where the collision starts, then pybullet (with its own spin there); *later frames only*: pybullet's "
        "first frame, then the predictor, carrying pybullet's spin"
        + (
            f". The whole rollout's rows of the first are the committed `{pathlib.Path(against).stem}` run's, to "
            "the last digit"
            if against
            else ""
        )
        + ":\n\n"
    )
    return (
        head
        + rp.markdown_table(["interactions, part", *(f"h={h}" for h in cols)], rows)
        + "\n\n"
        + source(*(rel for _, rel in rels), *([against] if against else []), "docs/bench/hidden_spin.json")
    )


def block_hidden_spin() -> str:
    rel = "docs/bench/hidden_spin.json"
    d = load(rel)
    s = d["starts"]
    rows = [[name, *(f"{v:.4f}" for v in r["pos_err_m"])] for name, r in d["rows"].items()]
    return (
        f"`benchmarks/bench_hidden_spin.py` ({d['machine']}, {d['date'][:10]}, commit {d['commit']}), the "
        f"{d['cases']} rollout cases: {100 * s['moving_fraction']:.0f} % of the spheres move at the start "
        f"(> 5 cm/s); of those {100 * s['slipping_fraction_of_moving']:.0f} % slip by more than 0.1 m/s "
        f"(median slip {s['slip_moving_median_ms']:.2f} m/s at a median speed {s['speed_moving_median_ms']:.2f} m/s). "
        "pybullet's own trajectory from the same start with another spin, mean distance from the true one [m], "
        "all spheres:\n\n"
        + rp.markdown_table(["spin at the start", *(f"h={h}" for h in d["horizons"])], rows)
        + "\n\n"
        + source(rel)
    )


def block_default_pair() -> str:
    """Table 1 with the reach + pair-frame predictor beside today's default, both run here (bench_default
    --report '' --against): seeds 0-2 of every configuration, then seeds 3-9 of the three cheapest,
    and the ratio of means over every seed each configuration has."""
    return default_candidate(["docs/bench/default_pair.json"], "docs/bench/default_pair_seeds3_9.json")


def block_default_contact() -> str:
    """Table 1 with predictor.contact: sweep, as block_default_pair (seeds 0-2 in two runs: the three cheapest
    configurations, then the other three)."""
    return default_candidate(
        ["docs/bench/default_contact.json", "docs/bench/default_contact_big.json"],
        "docs/bench/default_contact_seeds3_9.json",
    )


THREE_DAMPING = [
    ("the default", "docs/bench/transfer_three_default.json"),
    ("`prior_damping: true`", "docs/bench/transfer_three_damping.json"),
]


def block_transfer_three_damping() -> str:
    """One-frame pushes from rest, the 3-object agents and random data at 3000 interactions, the default and
    prior_damping run one after the other: pushed sphere, median over seeds, and curiosity's advantage."""
    runs = [(label, rel, load(rel)) for label, rel in THREE_DAMPING]
    first = runs[0][2]
    for _, rel, d in runs:
        assert d["profile"]["seeds"] == first["profile"]["seeds"] and d["sets"] == first["sets"], rel
        assert d["machine"]["cpu"] == first["machine"]["cpu"], rel
    groups = ["box", "down", "cube", "jitter_5cm", "masses_radii"]
    rows = []
    for label, _, d in runs:
        b = str(d["targets"]["budget"])
        for sel in ("agent", "random"):
            sc = d["aggregate"][f"three_objects/stationary/27/{sel}"][b]["scene"]
            rows.append(
                [
                    f"{label}, {sel} @ {b}",
                    *(
                        f"{1000 * sc['three_objects/' + g]['pos_pushed_m']['median']:.2f} / "
                        f"{sc['three_objects/' + g]['vel_pushed_ms']['median']:.3f}"
                        for g in groups
                    ),
                ]
            )
        rows.append(
            [
                f"{label}: random / agent (geometric mean over the transfer sets)",
                f"{d['targets']['random_over_agent']['value']:.2f}",
                *([""] * (len(groups) - 1)),
            ]
        )
    refs = first["references"]
    for name in ("free flight", "free flight, damped"):
        sc = refs[name]["scene"]
        rows.append(
            [
                f"reference: {name}",
                *(
                    f"{1000 * sc['three_objects/' + g]['pos_pushed_m']:.2f} / "
                    f"{sc['three_objects/' + g]['vel_pushed_ms']:.3f}"
                    for g in groups
                ),
            ]
        )
    m = first["machine"]
    what = "; ".join(
        f"{label}: `{d['command'].split('bench_transfer.py', 1)[-1].strip()}`, commit {d['git']['commit']}, "
        f"{d['started_utc'][:16].replace('T', ' ')}"
        for label, _, d in runs
    )
    head = (
        f"`bench_transfer.py` ({m['cpu']}, {m['nproc']} vCPUs; {what}; seeds "
        f"{', '.join(map(str, first['profile']['seeds']))}, 27 actions): one-frame pushes from rest, pushed "
        "sphere, position [mm] / velocity [m/s], median over seeds:\n\n"
    )
    return head + rp.markdown_table(["predictor", *groups], rows) + "\n\n" + source(*(rel for _, rel in THREE_DAMPING))


def block_default_damping() -> str:
    """Table 1's three cheapest configurations with predictor.prior_damping on top of today's default (the
    contact features' candidate runs), seeds 0-2 and 3-9; the other three were not run: 6 / 27 is already out."""
    return default_candidate(
        ["docs/bench/default_damping.json"],
        "docs/bench/default_damping_seeds3_9.json",
        base="docs/bench/default_contact.json",
        base2="docs/bench/default_contact_seeds3_9.json",
    )


def block_default_pair_contact() -> str:
    """Table 1's three cheapest configurations with reach + pair frame on top of today's default (contact
    features), against the contact artefacts' candidate runs (today's default, the same seeds)."""
    return default_candidate(
        ["docs/bench/default_pair_contact.json"],
        "docs/bench/default_pair_contact_seeds3_9.json",
        "docs/bench/default_contact.json",
        "docs/bench/default_contact_seeds3_9.json",
    )


# the `rollouts` preset's Table 1 artefacts: (seeds 0-2 of the cheapest three, of the larger three), seeds 3-9
DAMPING_ALL_T1 = (
    ["docs/bench/default_damping_all_objects.json", "docs/bench/default_damping_all_objects_big.json"],
    "docs/bench/default_damping_all_objects_seeds3_9.json",
)


def block_default_damping_all_objects() -> str:
    """Table 1 with prior_damping and train_objects: all together (the `rollouts` preset): every configuration's
    seeds 0-2 (the three larger ones against default_contact_big.json), the three cheapest's seeds 3-9."""
    return default_candidate(
        DAMPING_ALL_T1[0],
        DAMPING_ALL_T1[1],
        base=["docs/bench/default_contact.json", "docs/bench/default_contact_big.json"],
        base2="docs/bench/default_contact_seeds3_9.json",
    )


def block_default_damping_all_objects_one_push() -> str:
    """The `rollouts` pair's 6- and 8-object Table 1 rows again with the one-push table (its 3-object rows keep
    their bits), against the one-push default's runs of the same seeds."""
    return default_candidate(
        [
            "docs/bench/default_damping_all_objects_one_push.json",
            "docs/bench/default_damping_all_objects_one_push_big.json",
            "docs/bench/default_damping_all_objects_one_push_big8.json",
        ],
        "docs/bench/default_damping_all_objects_one_push_seeds3_9.json",
        base=[
            "docs/bench/default_one_push.json",
            "docs/bench/default_one_push_big.json",
            "docs/bench/default_one_push_big.json",
        ],
        base2="docs/bench/default_one_push_seeds3_9.json",
    )


def block_default_all_objects() -> str:
    """Table 1's three cheapest configurations with predictor.train_objects: all on top of today's default (the
    contact features' candidate runs), seeds 0-2 and 3-9."""
    return default_candidate(
        ["docs/bench/default_all_objects.json"],
        "docs/bench/default_all_objects_seeds3_9.json",
        base="docs/bench/default_contact.json",
        base2="docs/bench/default_contact_seeds3_9.json",
    )


# The transfer targets at a glance: where each artefact behind the table comes from
GLANCE_ONE_FRAME = "docs/bench/transfer_three_default.json"  # today's default, agent and random at 3000


GLANCE_ZERO_SHOT = "docs/bench/transfer_contact.json"  # today's default's counts (the contact features)


GLANCE_NS = [("the default", NS_PARTS), ("the default", NS_LONGER[1][1])]


# Table 1 as the code stands. The one-push table changed the bits of 6- and 8-object runs only (a 3-object
# batch never takes it), so a 3-object row from before it still holds and a 6- or 8-object one does not.
THREE_OBJ = {("three_objects", "27"), ("three_objects", "75")}


GLANCE_NS_OPT = (
    "`prior_damping: true` + `train_objects: all`",
    NS_DAMPING_ALL[3][1],
    (
        [
            ("docs/bench/default_damping_all_objects.json", THREE_OBJ),
            "docs/bench/default_damping_all_objects_one_push.json",
            "docs/bench/default_damping_all_objects_one_push_big.json",
            "docs/bench/default_damping_all_objects_one_push_big8.json",
        ],
        [
            ("docs/bench/default_damping_all_objects_seeds3_9.json", THREE_OBJ),
            "docs/bench/default_damping_all_objects_one_push_seeds3_9.json",
        ],
    ),
)


GLANCE_ZERO_OPT = (
    "`reach: 0.23` + `frame: pair`",
    (
        [("docs/bench/default_pair_contact.json", THREE_OBJ)],
        [("docs/bench/default_pair_contact_seeds3_9.json", THREE_OBJ)],
    ),
)


GLANCE_CURIOSITY = [
    "docs/bench/transfer_three_default.json",
    "docs/bench/transfer_three_damping.json",
    "docs/bench/transfer_contact.json",
    "docs/bench/transfer_pair.json",
    "docs/bench/transfer_pair_mirror.json",
    "docs/bench/transfer_prior.json",
    "docs/bench/transfer_prior_augment.json",
    # fitted offline on each policy's data: default options, and reach + pair
    "docs/bench/transfer_offline_default.json",
    "docs/bench/transfer_offline_pair_random.json",
    # trained with a new layout at each reset, and its control (same command and commit)
    JITTER,
    JITTER_CONTROL,
]


def block_transfer_targets() -> str:
    """One line per transfer target: today's default, and the opt-in options that meet it where one does, with
    their Table 1 (the worst configuration they were run on, over its seeds). Every figure is read from
    the artefacts of the blocks further down; nothing here is measured anew."""

    ok = lambda met: "**met**" if met else "not met"  # noqa: E731
    one = load(GLANCE_ONE_FRAME)
    t, budget = one["targets"], one["targets"]["budget"]
    key = "three_objects/non_stationary/9/agent"

    def ns(rel, budget):
        d = load(rel)
        ro = d["aggregate"][key][str(budget)]["rollout"]
        hs = d["sets"]["rollout_cases"]["horizons"]
        return (
            ro["pos_err_m"][hs.index(10)]["median"],
            ro["pos_err_m"][hs.index(45)]["median"],
            ro["interpenetration_pred_all_frames"]["median"],
        )

    def table1(firsts_rel2):
        cfg, ratio, n = worst_pooled(*firsts_rel2)
        return f"worst {cfg}: {ratio:.2f} over {n} seeds ({ok(ratio <= 1.10).replace('met', 'within the rule')})"

    ns_default = [(rel, b, ns(rel, b)) for _, rel in GLANCE_NS for b in [max(load(rel)["profile"]["ns_budgets"])]]
    opt_label, opt_rel, opt_t1 = GLANCE_NS_OPT
    ob = max(load(opt_rel)["profile"]["ns_budgets"])
    opt = ns(opt_rel, ob)
    offb = max(load(NS_OFFLINE)["profile"]["ns_budgets"])
    off = ns(NS_OFFLINE, offb)

    def ns_cell(i, target, scale=1.0, unit="m", digits=3):
        return "; ".join(f"@ {b}: {scale * v[i]:.{digits}f} {unit}, {ok(v[i] <= target)}" for _, b, v in ns_default)

    zs_default = load(GLANCE_ZERO_SHOT)["targets"]["zero_shot_over_in_distribution"]["value"]
    zs_offline = load(OFFLINE_PAIR)["targets"]["zero_shot_over_in_distribution"]["value"]
    a, b = (load(rel) for rel in COUNT_PROBES)
    zs_opt = tables.targets(tables.aggregate(a["runs"] + b["runs"]))["zero_shot_over_in_distribution"][
        "value"
    ]
    curious = [(rel, load(rel)["targets"]["random_over_agent"]["value"]) for rel in GLANCE_CURIOSITY]
    best_rel, best = max(curious, key=lambda c: c[1])
    ns_curious = load(NS_SELECTORS)["ns_ratios"]["random/agent"][str(budget)]["transfer_sets"]
    per75 = load(SELECTORS_75)["action_set_ratios"]["75"]["random/agent"][str(budget)]
    curious75 = tables.geometric_mean(per75[k] for k in tables.TRANSFER_SETS)
    rows = [
        [
            f"inside the action box, off the set: pushed sphere at most 1 mm and 0.05 m/s (3 objects, {budget})",
            f"{t['box_pushed_mm']['value']:.2f} mm / {t['box_pushed_ms']['value']:.3f} m/s, "
            f"{ok(t['box_pushed_mm']['met'] and t['box_pushed_ms']['met'])}",
            "-",
            "-",
        ],
        [
            f"on the action set: at most 0.5 mm ({budget})",
            f"{t['action_set_pushed_mm']['value']:.2f} mm, {ok(t['action_set_pushed_mm']['met'])}",
            "-",
            "-",
        ],
        [
            "zero-shot to another object count: at most 2x the in-distribution error (worst pair)",
            f"{zs_default:.2f}x, {ok(zs_default <= 2.0)}",
            f"{GLANCE_ZERO_OPT[0]}: {zs_opt:.2f}x, {ok(zs_opt <= 2.0)}; the same two fitted offline on the default "
            f"agent's play (`train_offline --preset transfer`): {zs_offline:.2f}x, {ok(zs_offline <= 2.0)}",
            table1(GLANCE_ZERO_OPT[1]) + "; fitted offline: the default's own exploration, unchanged",
        ],
        [
            "non-stationary rollouts, 10 frames: at most 0.02 m",
            ns_cell(0, 0.02),
            f"{opt_label} @ {ob}: {opt[0]:.3f} m, {ok(opt[0] <= 0.02)}; the same two fitted offline on the "
            f"default agent's play @ {offb}: "
            f"{off[0]:.3f} m, {ok(off[0] <= 0.02)}",
            table1(opt_t1) + "; fitted offline: the default's own exploration, unchanged",
        ],
        [
            "non-stationary rollouts, 45 frames: at most 0.10 m",
            ns_cell(1, 0.10),
            f"{opt_label} @ {ob}: {opt[1]:.3f} m, {ok(opt[1] <= 0.10)}; the same two fitted offline on the "
            f"default agent's play @ {offb}: "
            f"{off[1]:.3f} m, {ok(off[1] <= 0.10)}",
            table1(opt_t1) + "; fitted offline: the default's own exploration, unchanged",
        ],
        [
            "predicted frames interpenetrating: at most 2 %",
            ns_cell(2, 0.02, 100.0, "%", 1),
            f"{opt_label} @ {ob}: {100 * opt[2]:.1f} %, {ok(opt[2] <= 0.02)}; the same two fitted offline on the "
            f"default agent's play @ {offb}: "
            f"{100 * off[2]:.1f} %, {ok(off[2] <= 0.02)}",
            table1(opt_t1) + "; fitted offline: the default's own exploration, unchanged",
        ],
        [
            f"curiosity's data against random data: at least 2x on the transfer sets ({budget})",
            f"{t['random_over_agent']['value']:.2f}x, {ok(t['random_over_agent']['met'])}",
            f"none of {len(curious)} measured predictors; the best {best:.2f}x (`{pathlib.PurePath(best_rel).name}`); "
            f"in the non-stationary problem {ns_curious:.2f}x (`{pathlib.PurePath(NS_SELECTORS).name}`); with the 75 "
            f"actions {curious75:.2f}x (`{pathlib.PurePath(SELECTORS_75).name}`)",
            "-",
        ],
    ]
    return (
        "Medians over seeds, on this project's AMD EPYC runs; each figure is one of the blocks below. "
        "*Table 1 with them*: the options' worst ratio of means of interactions to full coverage against today's "
        "default (the rule: at most 1.10), over the configurations they were run on with the code as it is: the "
        "rollout options on all six (3 / 27, 3 / 75 and 6 / 27 with ten seeds, the three larger with three; the "
        "6- and 8-object rows rerun with the one-push table), the zero-shot options on 3 / 27 and 3 / 75 with ten "
        "(their 6 / 27 run predates the table, which changed 6-object runs):\n\n"
        + rp.markdown_table(["target", "today's default", "opt-in options", "Table 1 with them"], rows)
        + "\n\n"
        + source(
            GLANCE_ONE_FRAME,
            *(rel for rel, _, _ in ns_default),
            GLANCE_ZERO_SHOT,
            *COUNT_PROBES,
            OFFLINE_PAIR,
            opt_rel,
            NS_OFFLINE,
            *artefact_paths(GLANCE_ZERO_OPT[1][0]),
            *artefact_paths(GLANCE_ZERO_OPT[1][1]),
            *artefact_paths(opt_t1[0]),
            *artefact_paths(opt_t1[1]),
            *(rel for rel in GLANCE_CURIOSITY if rel != GLANCE_ONE_FRAME and rel != GLANCE_ZERO_SHOT),
            NS_SELECTORS,
            SELECTORS_75,
        )
    )
