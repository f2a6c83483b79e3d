"""Table 1 and what the full reproduction measured: the report's Table 1, the README's short table, the ablations
and deviations, the same seeds on two machines, the predictor's errors, the non-stationary target, the real
`make run`, and Table 1 under the free-flight prior."""

from __future__ import annotations

import statistics

from intuphys_agent import reproduction as rp

from .common import REPORT, ROOT, SCENE_N, fmt, load, per_seed, source


def _readme_cell(s: dict) -> str:
    return rp.cell(s).replace(" +- ", " ± ")


def block_table1() -> str:
    rel = f"{REPORT}/results.json"
    r = load(rel)
    rp.aggregate(r)
    prof, m = r["settings"], r["machine"]
    rows = []
    for key in rp.CONFIGS:
        t = r["table1"][f"{key[0]}/{key[1]}"]
        rows.append(
            [
                rp.SCENE_LABEL[key[0]],
                key[1],
                str(t["K"]),
                rp.paper_cell(key),
                _readme_cell(t[rp.PAPER_KIND]),
                _readme_cell(t["agent"]),
                f"{fmt(t['agent']['coverage_mean'], 3)} ± {fmt(t['agent']['coverage_sd'], 3)}",
                _readme_cell(t["random"]),
                f"{fmt(t['ucb1']['mean'])} / {fmt(t['sweep']['mean'])}",
            ]
        )
    head = [
        "Scene",
        "|A|",
        "K = N(N-1)|A|",
        "Paper (Table 1)",
        "The paper's method (preset `paper`)",
        "Ours",
        "Ours: action coverage at stop",
        "Uniform random",
        "UCB1 / sweep (= K by construction)",
    ]
    agent = [x for x in r["runs"] if x.get("kind") == "agent"]
    reached = [x for x in agent if x["full_at"] is not None]
    per_cfg = {k: r["table1"][f"{k[0]}/{k[1]}"]["agent"] for k in rp.CONFIGS}
    ratios = [
        rp.PAPER_TABLE1[k]["interactions"] / s["mean"]
        for k, s in per_cfg.items()
        if s["reached"] == s["n"] and s["n"] and rp.PAPER_TABLE1[k]["sd"] is not None
    ]
    failed = [
        f"{rp.SCENE_LABEL[x['scene']]} / {x['actions']} seed {x['seed']} (action coverage {fmt(x['coverage'], 3)}, "
        f"triples {fmt(x['triple_fraction'], 3)} at {x['interactions']}"
        f"{', stopped by the wall budget' if x['stopped'] == 'wall budget' else ''})"
        for x in agent
        if x["full_at"] is None
    ]
    longest = max(agent, key=lambda x: x["seconds"])
    paper = [x for x in r["runs"] if x.get("kind") == rp.PAPER_KIND]
    text = [
        f"**Latest full run:** `{REPORT}/REPORT.md`, {fmt(r['wall_s'] / 60, 1)} min "
        f"({r['started'][:16].replace('T', ' ')}) on {m['cpu']} ({m['nproc']} vCPUs, {prof['workers']} worker "
        f"processes), torch {m['torch']}, pybullet {m['pybullet']}, commit {r['git']['commit']}. The no-ROS loop "
        f"(`core.agent.run_loop` with the pybullet World, the library the nodes run). Ours: seeds {prof['seeds']}, "
        f"capped at the paper's 75000 interactions and {prof['run_budget_s']} s of wall time per run. The paper's "
        f"method: seeds {rp.seed_text(prof['paper_seeds'])}, caps {rp.caps_text(prof['paper_caps'])}. Uniform random, "
        f"UCB1 and the sweep: seeds {prof['baseline_seeds']}. Cells: interactions to full action coverage (the "
        "paper's metric), mean ± sample sd over the seeds that reached it, / K, and how many did; each seed that "
        "did not is listed as 'seed s: action coverage / triples tried at the interaction count where it stopped'.",
        "",
        rp.markdown_table(head, rows),
        "",
        f"- Ours: {len(reached)} of {len(agent)} runs reach full coverage."
        + (
            f" Where every seed of a configuration did, the paper needed {fmt(min(ratios), 1)}-{fmt(max(ratios), 1)} "
            "times as many interactions (its mean over ours)."
            if ratios
            else ""
        )
        + (" Not reached: " + "; ".join(failed) + "." if failed else ""),
        f"- The paper's method, as the paper writes it (`core/presets.py`): "
        f"{sum(x['full_at'] is not None for x in paper)} of {len(paper)} runs reach full coverage within their caps.",
        "- UCB1 and the sweep are K by construction (reward-free, on the coverage matrix), not a result.",
        f"- The longest run: {longest['kind']} {rp.SCENE_LABEL[longest['scene']]} / {longest['actions']} seed "
        f"{longest['seed']}, {longest['interactions']} interactions in {fmt(longest['seconds'])} s, with another "
        "run on the second core.",
        "",
        source(rel),
    ]
    return "\n".join(text)


def block_ablations() -> str:
    rel = f"{REPORT}/results.json"
    r = load(rel)
    rp.aggregate(r)
    prof = r["settings"]
    text = [
        f"Each row is our agent with one change (seeds {rp.seed_text(prof['ablation_seeds'])}, caps "
        f"{rp.caps_text(prof['ablation_caps'])}), then the paper's method in its two forms. '/ ours': the ratio of "
        "the mean interactions to full coverage to ours, where every seed of both reached it.",
        "",
        rp.markdown_table(rp.ABLATION_COLUMNS, rp.ablation_rows(r)),
        "",
        "Every deviation from the paper, with its measured effect where the run measures it:",
        "",
        rp.markdown_table(rp.DEVIATION_COLUMNS, rp.deviation_rows(r)),
        "",
        source(rel),
    ]
    return "\n".join(text)


OLD_REPORT = "reports/2026-12-15"  # the previous full run, on another CPU


def block_machines() -> str:
    rels = (f"{OLD_REPORT}/results.json", f"{REPORT}/results.json")
    old, new = (load(r) for r in rels)
    rows = []
    for key in rp.CONFIGS:
        a = {x["seed"]: x for x in old["runs"] if x.get("kind") == "agent" and (x["scene"], x["actions"]) == key}
        b = {x["seed"]: x for x in new["runs"] if x.get("kind") == "agent" and (x["scene"], x["actions"]) == key}
        for seed in sorted(set(a) & set(b)):

            def one(x):
                return str(x["full_at"]) if x["full_at"] is not None else f"not by {x['interactions']}"

            rows.append([rp.SCENE_LABEL[key[0]], key[1], str(seed), one(a[seed]), one(b[seed])])

    def flat(d, prefix=""):
        out = {}
        for k, v in d.items():
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k: v})
        return out

    ca = flat(next(x for x in old["runs"] if x.get("kind") == "agent")["config"])
    cb = flat(next(x for x in new["runs"] if x.get("kind") == "agent")["config"])
    skip = {"scene", "action_set", "seed"}
    diff = [
        f"`{k}` {ca.get(k, 'absent')} -> {cb.get(k, 'absent')}"
        for k in sorted(set(ca) | set(cb))
        if k not in skip and ca.get(k, "absent") != cb.get(k, "absent")
    ]
    return (
        "Our agent, interactions to full coverage, the same seed on two machines:\n\n"
        + rp.markdown_table(
            [
                "Scene",
                "|A|",
                "seed",
                f"{old['machine']['cpu']} ({old['started'][:10]})",
                f"{new['machine']['cpu']} ({new['started'][:10]})",
            ],
            rows,
        )
        + "\n\nThe agent's configuration (results.json `config`) of the two runs differs in: "
        + ("; ".join(diff) or "nothing")
        + ".\n\n"
        + source(*rels)
    )


def block_prediction() -> str:
    rel = f"{REPORT}/results.json"
    r = load(rel)
    pe = r["prediction_error"]
    one = []
    for scene, g in pe.items():
        i = g["k"].index(1)
        one.append(
            f"{rp.SCENE_LABEL[scene]}: pushed object {fmt(g['pos_err_pushed_m'][i], 5)} m / "
            f"{fmt(g['vel_err_pushed_ms'][i], 4)} m/s, all objects {fmt(g['pos_err_m'][i], 5)} m / "
            f"{fmt(g['vel_err_ms'][i], 4)} m/s"
        )
    allk = [
        f"{rp.SCENE_LABEL[s]} {fmt(g['pos_err_m'][-1], 4)} m / {fmt(g['vel_err_ms'][-1], 3)} m/s" for s, g in pe.items()
    ]
    ns = r["nonstationary"]["rollout"]
    hz = ", ".join(f"{fmt(e, 3)}" for e in ns["pos_err_m"])
    text = [
        "Prediction, on the training pushes (the resting start state and the 27 actions, generated by the "
        "simulator; after full coverage every one-object push in it is one the agent trained on, so this is fit, "
        "not transfer): mean 1-frame errors of our agent's predictors at their stopping point, one focus object: "
        + "; ".join(one)
        + ". The paper reports within 0.002 m and 0.15 m/s, without saying over which objects. "
        "Pushing all N objects at once (never trained): " + "; ".join(allk) + ".",
        "",
        f"Non-stationary rollouts ({rp.SCENE_LABEL[r['nonstationary']['scene']]} scene, 9 xy actions, "
        f"{ns['cases']} colliding cases, a predictor trained for {r['nonstationary']['interactions']} "
        f"interactions): {hz} m after {', '.join(map(str, ns['horizons']))} frames, and predicted spheres "
        f"interpenetrate in {fmt(100 * ns['interpenetration_pred_all_frames'], 1)} % of predicted frames "
        f"(pybullet {fmt(100 * ns['interpenetration_true_all_frames'], 1)} %): the paper's stated limitation, "
        "measured.",
        "",
    ]
    g = r.get("graph")
    if g and "error" not in g:
        s, o = g["summary"], g["offline"]
        text += [
            f"The real graph once (`experiment --max-interactions {r['settings']['graph']} --seed 0`): "
            f"{fmt(s.get('interactions'))} interactions, full coverage at {fmt(s.get('full_coverage_at'))}; "
            + (
                f"`train_offline` on its recording ({o['train']} / {o['val']} transitions): validation 1-frame "
                f"error {fmt(o['before']['pos_err_m'], 5)} -> {fmt(o['after']['pos_err_m'], 5)} m."
                if "error" not in o
                else "train_offline failed (see the report)."
            ),
            "",
        ]
    text.append(source(rel))
    return "\n".join(text)


def block_ns_target() -> str:
    rel = "docs/bench/ns_target.json"
    d = load(rel)
    parts = []
    for form in ("clipped", "saturating"):
        rs = [x for x in d["runs"] if x["form"] == form]
        full = [x["full_at"] for x in rs if x["full_at"] is not None]
        parts.append(
            f"{form}: full coverage at {', '.join(str(x['full_at']) for x in rs)} (K = {rs[0]['K']}; "
            f"median {fmt(statistics.median(full)) if full else '-'}), bootstrapped targets at exactly 1 "
            f"while R < 1: median {fmt(statistics.median(x['clipped_fraction'] for x in rs), 3)} "
            f"({fmt(min(x['clipped_fraction'] for x in rs), 3)}..{fmt(max(x['clipped_fraction'] for x in rs), 3)})"
        )
    return (
        f"`benchmarks/bench_ns_target.py` ({d['machine']}, {d['date'][:10]}; 3-object scene, 9 actions, "
        f"seeds {d['args']['seeds']}): " + "; ".join(parts) + ".\n\n" + source(rel)
    )


def block_default_prior() -> str:
    rel = "docs/bench/default_prior.json"
    d = load(rel)
    sets = ", ".join(f"`{k}: {v}`" for k, v in d["overrides"].items())
    rows = []
    for r in d["rows"]:
        ratio = f"{r['ratio']:.3f}" if r["ratio"] is not None else "-"
        rows.append(
            [
                f"{SCENE_N[r['scene']]} / {r['actions']}",
                ", ".join(str(x) for x in r["baseline"]),
                fmt(r["baseline_mean"]),
                per_seed(r["candidate"]),
                fmt(r["candidate_mean"]) if r["candidate_mean"] is not None else "-",
                ratio,
            ]
        )
    rerun = "; ".join(
        f"{SCENE_N[x['scene']]} / {x['actions']} seed {x['seed']}: {x['full_at']} (report {x['report']})"
        for x in d["baseline_rerun"]
    )
    return (
        f"`benchmarks/bench_default.py` ({d['machine']}, {d['date'][:10]}, commit {d['commit']}, "
        f"{d['wall_s'] / 60:.0f} min): our agent's Table 1 runs (cap 75000) with {sets}, beside "
        f"`{d['baseline_report']}`'s runs of the same seeds; interactions to full coverage per seed:\n\n"
        + rp.markdown_table(
            [
                "objects / actions",
                "report, per seed",
                "report, mean",
                "with the change, per seed",
                "with the change, mean",
                "ratio of means",
            ],
            rows,
        )
        + f"\n\nThe report's runs rerun here give the report's counts: {rerun}.\n\n"
        + source(rel)
    )


MAKE_RUN = "docs/make_run"  # a real `make run` of today's default (benchmarks/bench_graph_repro.py --keep-run)


def block_make_run() -> str:
    """`make run`'s own output, from the kept run: its first line, its last live line (the terminal rewrites
    one line in place) and its closing lines; then what that run was."""
    s = load(f"{MAKE_RUN}/summary.json")
    machine = load(f"{MAKE_RUN}/machine.json")["machine"]
    out = (ROOT / MAKE_RUN / "output.txt").read_text()
    stamp = load(f"{MAKE_RUN}/machine.json")["run_folder"].rsplit("__", 1)[1]
    lines = [seg for line in out.splitlines() for seg in line.split("\r") if seg.strip()]
    live = [x for x in lines if x.startswith("interactions ")]
    shown = [lines[0], live[-1], *[x for x in lines if not x.startswith("interactions ")][1:]]
    shown = [x.replace(stamp, "<time>") for x in shown]
    paper = rp.PAPER_TABLE1[("three_objects", "27")]
    return (
        "```\n$ make run\n" + "\n".join(shown) + "\n```\n\n"
        "The runner's own lines (`make run` prints its setup line before them); of the live line, rewritten "
        f"in place, the last one. That run ({machine}; "
        f"{fmt(s['wall_seconds_this_session'])} s of graph wall time, start-up included) reached full action "
        f"coverage after {s['full_coverage_at']} interactions, {s['ratio_to_K']:.2f} x the lower bound "
        f"K = N(N-1)|A| = {s['lower_bound_K']} (the paper: {paper['interactions']:.0f} ± {paper['sd']:.0f}, in its "
        f"own simulator). `docs/make_run/` keeps its output, summary, report and plots.\n\n"
        + source(f"{MAKE_RUN}/output.txt", f"{MAKE_RUN}/summary.json", f"{MAKE_RUN}/machine.json")
    )


def block_readme_table1() -> str:
    """Table 1 on the paper's metric, short: the paper's published figure, ours under today's default (many
    seeds, with the worst) and uniform random's, each with K; the caveats beside it (which loop ran it, the
    simulators differ, the artefacts)."""
    rel = f"{REPORT}/results.json"
    r = load(rel)
    rp.aggregate(r)
    ours_art = load(MARGIN)
    ours = {(x["scene"], x["actions"]): x for x in ours_art["rows"]}
    rows = []
    for key in rp.CONFIGS:
        t = r["table1"][f"{key[0]}/{key[1]}"]
        o = ours.get(key)
        cell, _ = _ours_cell(o)
        worst = f"{o['worst']} ({o['worst_K']:.2f} K)" if o and o["worst"] is not None else "-"
        rows.append([rp.SCENE_LABEL[key[0]], key[1], str(t["K"]), rp.paper_cell(key), cell, worst,
                     _readme_cell(t["random"])])
    partial = "" if ours_art["complete"] else (
        f" The ours column holds {ours_art['runs_done']} of its {ours_art['runs_wanted']} runs so far; a cell shows "
        "how many seeds it has.")
    return (
        rp.markdown_table(["Scene", "|A|", "K = N(N-1)|A|", "Paper (its Table 1)", "Ours", "Ours: worst seed",
                           "Uniform random"], rows)
        + "\n\n"
        "Interactions to full action coverage (the paper's metric), mean ± sd over the seeds that reached it, "
        "/ K, and how many did. Read it with its caveats:\n\n"
        "- **The comparison crosses simulators.** The paper's column is its published figure, from its own "
        "simulator and scenes; ours and uniform random ran here in pybullet on our scenes (the paper gives no "
        "layout). [The paper's method](docs/research/paper-method.md), run here, is the fair comparison.\n"
        "- **No-ROS loop.** These runs are `core.agent.run_loop` with the pybullet World, the library the nodes "
        "run; the ROS graph gives the same kind of run (the example above).\n"
        f"- **Its artefacts:** ours, today's default, seeds 0-19 on 3 and 6 objects and 0-9 on 8: `{MARGIN}` "
        f"({ours_art['machine']}, commit {', '.join(ours_art['run_commits'])}).{partial} Uniform random: "
        f"[`{REPORT}/REPORT.md`]({REPORT}/REPORT.md) (seeds {r['settings']['seeds']}; its choices do not depend "
        "on the agent's defaults).\n\n"
        + source(rel, MARGIN)
    )


MAKE_TEST = "docs/make_test"  # a real `make test` in a clean checkout (benchmarks/record_make_test.py)


def block_make_test() -> str:
    """`make test`'s own output, shortened to what a user reads: make's setup line, the linter's verdict, the
    summary pytest gives (-ra: every test not passed, with its reason) and its final count; then where it ran."""
    m = load(f"{MAKE_TEST}/machine.json")
    lines = (ROOT / MAKE_TEST / "output.txt").read_text().splitlines()
    head = [x for x in lines[:3] if x.startswith("[setup]") or x.startswith("All checks passed")]
    lint = [x for x in lines if x.startswith("All checks passed") or x.startswith("Found ")][:1]
    start = next((i for i, x in enumerate(lines) if "short test summary info" in x), len(lines) - 1)
    summary = [x for x in lines[start:] if x.strip()]
    shown = list(dict.fromkeys(head + lint)) + ["..."] + summary
    return ("```\n$ make test\n" + "\n".join(shown) + "\n```\n\n"
            f"At commit {m['commit']} ({'a clean checkout' if m['clean_checkout'] else 'a checkout with local edits'}"
            f", {m['machine']}, {m['started_utc'][:10]}): {fmt(m['wall_s'] / 60, 1)} min, exit code "
            f"{m['returncode']}. The dots and the slowest tests' durations are left out (`docs/make_test/output.txt` "
            "has all of it).\n\n" + source(f"{MAKE_TEST}/output.txt", f"{MAKE_TEST}/machine.json"))


TAIL = "docs/bench/table1_tail.json"  # benchmarks/bench_table1.py without the tie-break (dqn.untried_margin 0)
MARGIN = "docs/bench/table1_margin.json"  # the same seeds with dqn.untried_margin 0.2 (today's default)
TAIL_8_75 = "docs/bench/table1_tail_8_75.json"  # 8 objects / 75 actions without it, run after the default changed


def _same_seeds(lever_row: dict, base_row: dict) -> dict | None:
    """Per configuration, the lever's runs against the base's on the seeds both have (a seed that did not reach
    full coverage counts at the cap)."""
    mine = dict(zip(lever_row["seeds"], lever_row["interactions"]))
    theirs = dict(zip(base_row["seeds"], base_row["interactions"]))
    seeds = sorted(set(mine) & set(theirs))
    if not seeds:
        return None
    c = [mine[x] if mine[x] is not None else 75000 for x in seeds]
    o = [theirs[x] if theirs[x] is not None else 75000 for x in seeds]
    K = lever_row["K"]
    return {"seeds": seeds, "mean": statistics.mean(c), "base_mean": statistics.mean(o), "worst_K": max(c) / K,
            "base_worst_K": max(o) / K, "better": sum(x < y for x, y in zip(c, o)),
            "worse": sum(x > y for x, y in zip(c, o)), "K": K}


def _tail_rows(d: dict) -> list[str]:
    out = []
    for r in d["rows"]:
        counts = [c for c in r["interactions"] if c is not None]
        if not counts:
            continue
        worst_seed = r["seeds"][r["interactions"].index(r["worst"])]
        t = r["target"]
        out.append(f"| {rp.SCENE_LABEL[r['scene']]} | {r['actions']} | {r['K']} | {r['reached']} of {r['of']} | "
                   f"{fmt(r['mean'])} ({r['mean_K']:.2f} K) | {fmt(r['median'])} ({r['median_K']:.2f} K) | "
                   f"{fmt(r['p90'])} ({r['p90_K']:.2f} K) | {r['worst']} ({r['worst_K']:.2f} K; seed {worst_seed}) | "
                   f"{'yes' if t['every_seed_at_most_2K'] else 'no'} | {'yes' if t['mean_at_most_1.3K'] else 'no'} |")
    return out


def block_table1_tail() -> str:
    """Table 1 of our agent on many seeds, with its tail (mean, median, 90th percentile, worst seed), with and
    without the tie-break toward untried triples, and the two on the same seeds."""
    base, lever = load(TAIL), load(MARGIN)
    extra = load(TAIL_8_75) if (ROOT / TAIL_8_75).is_file() else None
    base_rows = base["rows"] + (extra["rows"] if extra else [])
    head = ("| Scene | \\|A\\| | K | seeds reached | mean | median | 90th percentile | worst | every seed <= 2.0 K | "
            "mean <= 1.3 K |\n|---|---|---|---|---|---|---|---|---|---|")
    parts = []
    def state(d):
        return ("every requested run" if d["complete"] else
                f"{d['runs_done']} of the {d['runs_wanted']} requested runs so far; a configuration with no row has "
                "none yet")
    parts.append("**Today's default** (`dqn.untried_margin: 0.2`, the tie-break toward untried triples), "
                 f"{state(lever)}, commit {', '.join(lever['run_commits'])}:\n\n{head}\n"
                 + "\n".join(_tail_rows(lever)))
    more = (f"; 8 objects / 75 actions from `{TAIL_8_75}`, {state(extra)}, commit "
            f"{', '.join(extra['run_commits'])}, with `--set dqn.untried_margin=0`") if extra else ""
    parts.append("**Without the tie-break** (`dqn.untried_margin: 0`, the plain argmax of Eq. argmaxa), "
                 f"{state(base)}, commit {', '.join(base['run_commits'])}{more}:\n\n{head}\n"
                 + "\n".join(_tail_rows({"rows": base_rows})))
    pair = ["| Scene | \\|A\\| | same seeds | without: mean (K) | with: mean (K) | ratio of means | without: worst / K "
            "| with: worst / K | seeds better / worse |", "|---|---|---|---|---|---|---|---|---|"]
    by_base = {(r["scene"], r["actions"]): r for r in base_rows}
    for lr in lever["rows"]:
        br = by_base.get((lr["scene"], lr["actions"]))
        r = _same_seeds(lr, br) if br else None
        if r is None:
            continue
        K = r["K"]
        pair.append(f"| {rp.SCENE_LABEL[lr['scene']]} | {lr['actions']} | {len(r['seeds'])} | {fmt(r['base_mean'])} "
                    f"({r['base_mean'] / K:.2f}) | {fmt(r['mean'])} ({r['mean'] / K:.2f}) | "
                    f"{r['mean'] / r['base_mean']:.3f} | {r['base_worst_K']:.2f} | {r['worst_K']:.2f} | "
                    f"{r['better']} / {r['worse']} |")
    m = lever["machine"] if isinstance(lever.get("machine"), str) else lever.get("machine", {}).get("cpu", "")
    return ("\n\n".join(parts) + "\n\nThe two on the same seeds (a configuration is compared once both have runs):"
            "\n\n" + "\n".join(pair) + "\n\n"
            f"No-ROS loop (`core.agent.run_loop`, the pybullet World), cap 75,000 interactions, every other field "
            f"the default; {m}. Interactions to full action coverage, / K = N(N-1)|A|; the 90th percentile by "
            "linear interpolation. Coverage counts depend on the CPU model, not on the load.\n\n"
            + source(MARGIN, TAIL, *([TAIL_8_75] if extra else [])))


TUNE = "docs/bench/table1_tune"  # bench_table1 on seeds apart from Table 1's: how the margin was chosen
TUNE_RUNS = {"3-object / 27, seeds 100-119": ("tune3", ["0", "0.05", "0.1", "0.2", "0.3"]),
             "6-object / 27, seeds 100-109": ("tune6", ["0", "0.1", "0.2"])}


def block_table1_tune() -> str:
    """The tie-break's margin, chosen on seeds Table 1 does not use."""
    lines = ["| runs | dqn.untried_margin | mean | worst | seeds |", "|---|---|---|---|---|"]
    rels = []
    for label, (stem, margins) in TUNE_RUNS.items():
        for m in margins:
            rel = f"{TUNE}/{stem}_{m}.json"
            rels.append(rel)
            r = load(rel)["rows"][0]
            lines.append(f"| {label} | {m} | {fmt(r['mean'])} ({r['mean_K']:.2f} K) | {r['worst']} "
                         f"({r['worst_K']:.2f} K) | {r['reached']} of {r['of']} |")
    return ("\n".join(lines) + "\n\nNo-ROS loop, interactions to full action coverage (/ K), every other field the "
            "default of the runs' commit.\n\n" + source(*rels))


PAPER_REPORT = "reports/2026-12-25"  # the paper's method to its stopping rule, U measured (a sweep in parts)


def _paper_results() -> tuple[dict, str]:
    rel = f"{PAPER_REPORT}/results.partial.json"
    if (ROOT / f"{PAPER_REPORT}/results.json").is_file():
        rel = f"{PAPER_REPORT}/results.json"
    r = load(rel)
    rp.aggregate(r)
    return r, rel


def _partial_note(r: dict) -> str:
    if not r.get("partial"):
        return "Every run of the sweep is in."
    done = len(r["runs"])
    return (f"The sweep is not finished: {done} runs are in, and a cell with no seeds has none yet "
            f"(`scripts/reproduce.py --resume {PAPER_REPORT}` goes on; its REPORT.md lists what is still to run).")


def block_paper_u() -> str:
    """The paper's method with U fixed at each value, and the preset's U by the float32 rule."""
    r, rel = _paper_results()
    return (rp.markdown_table(rp.U_COLUMNS, rp.u_rows(r)).replace(" +- ", " ± ") + "\n\n"
            "No-ROS loop, the paper's method (`preset: paper`) with only U changed, to the paper's stopping rule "
            "(full coverage or 75,000 interactions): interactions to full action coverage, mean ± sd (/ K; seeds "
            f"reached / run), and per seed. {_partial_note(r)}\n\n" + source(rel))


def _ours_cell(row: dict | None) -> tuple[str, float | None]:
    if not row:
        return "-", None
    c = [x for x in row["interactions"] if x is not None]
    if not c:
        return "-", None
    sd = statistics.stdev(c) if len(c) > 1 else 0.0
    return (f"{fmt(row['mean'])} ± {fmt(sd)} ({row['mean_K']:.2f} K; {row['reached']}/{len(row['interactions'])})",
            row["mean"])


def block_one_simulator() -> str:
    """Table 1 inside one simulator: the paper's method, uniform random and ours, all run here; the paper's
    published figure beside them as a reference from another environment."""
    r, rel = _paper_results()
    ours = {(x["scene"], x["actions"]): x for x in load(MARGIN)["rows"]}
    rows = []
    for key in rp.CONFIGS:
        t = r["table1"][f"{key[0]}/{key[1]}"]
        p, rnd = t[rp.PAPER_KIND], t["random"]
        o, o_mean = _ours_cell(ours.get(key))

        def ratio(s):
            full = [x for x in s.get("full_at", []) if x is not None]
            if o_mean is None or not full or s.get("reached") != s.get("n"):
                return "-"
            return f"{statistics.mean(full) / o_mean:.1f}x"
        rows.append([rp.SCENE_LABEL[key[0]], key[1], str(t["K"]), _readme_cell(p), _readme_cell(rnd), o,
                     ratio(p), ratio(rnd), rp.paper_cell(key)])
    return (rp.markdown_table(["Scene", "|A|", "K", "The paper's method, here", "Uniform random, here",
                               "Ours (today's default), here", "paper's method / ours", "random / ours",
                               "Reference: published (another environment)"], rows) + "\n\n"
            "Interactions to full action coverage (the paper's metric), mean ± sd (/ K; seeds reached / run). All "
            "three methods ran here, in the no-ROS loop with the pybullet World on this project's scenes; the "
            "paper's method and uniform random from the sweep (seeds 0-4; the paper's method 0-2 on 6 and 8 "
            "objects), ours from `benchmarks/bench_table1.py` (seeds 0-19 on 3 and 6 objects, 0-9 on 8). The "
            f"published column is Choi & Yoon (2019), Table 1, from its own simulator. {_partial_note(r)}\n\n"
            + source(rel, MARGIN))
