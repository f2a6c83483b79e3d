"""Parallel environments in the no-ROS loop: the speed and coverage targets, where the extra interactions go, the
training worker, and the rollouts preset's cost per interaction."""

from __future__ import annotations

import pathlib
import statistics

from intuphys_agent import reproduction as rp

from .common import NUMBER, fmt, load, source


def _overlap_tag(key: str) -> tuple[str, str | None]:
    """A bench_envs target key (bench_envs._tag) split into the key without its overlap tag and the worker:
    None without train_overlap, '' with it and no worker recorded (artefacts from before overlap_worker)."""
    for worker in ("thread", "process"):
        if key.endswith(f"_overlap_{worker}"):
            return key[: -len(f"_overlap_{worker}")], worker
    return (key[: -len("_overlap")], "") if key.endswith("_overlap") else (key, None)


def block_envs(rel: str, prior: str = "none", alone: bool = False) -> str:
    """`prior`: the predictor.prior its runs had (the default at the artefact's commit; its runs do not record it).
    `alone`: nothing else ran on the machine meanwhile (the artefact does not record it either)."""
    d = load(rel)

    def span(st, digits=1):
        return (
            "-" if st is None else f"{fmt(st['median'], digits)} ({fmt(st['min'], digits)}..{fmt(st['max'], digits)})"
        )

    label = {"three_objects": "3 objects", "eight_objects": "8 objects"}
    overlap = any(r.get("overlap") for r in d["rows"])  # artefacts of bench_envs --overlap on|both
    skip8 = d["args"].get("skip8") == "True"  # 3-object runs only
    rows = []
    for r in d["rows"]:
        full = "-" if not r["full_runs"] else f"{span(r['full_over_K'], 2)}, {r['full_reached']}/{r['full_runs']}"
        rows.append(
            [
                label.get(r["scene"], r["scene"]),
                r["actions"],
                str(r["envs"]),
                r["mode"]
                + (" + train_overlap" if r.get("overlap") else "")
                + (f" ({r['overlap_worker']})" if r.get("overlap_worker") else ""),
                str(r["runs"]),
                span(r["interactions_per_s"]),
                fmt(r["speedup_over_E1"], 2),
            ]
            + ([fmt(r["speedup_over_E1_no_overlap"], 2)] if overlap else [])
            + [span(r["interactions_per_s_second_half"]), full, fmt(r["full_over_K_vs_E1"], 2)]
        )
    tg = d["targets"]
    eight = [(k, t) for k, t in tg.items() if k.startswith("eight_75")]
    three_x = [(k, t) for k, t in tg.items() if k.startswith("E4_3x")]
    cov = [(k, t) for k, t in tg.items() if k.startswith("coverage_within")]

    def verdict(t):
        return "met" if t["met"] else "not met"

    lines = [
        f"`benchmarks/bench_envs.py` ({d['setting']} setting, commit {d['commit']}, `predictor.prior: {prior}`; "
        f"{d['machine']}, {d['date'][:16].replace('T', ' ')}; "
        f"one process, one torch thread, the variants interleaved per seed, "
        + ("nothing else running" if alone else "the 2 vCPUs shared with other work")
        + "; seeds "
        + ("" if d["args"].get("skip3") == "True" else f"{d['args']['seeds3']} on 3 objects")
        + (
            ""
            if skip8
            else (", " if d["args"].get("skip3") != "True" else "")
            + f"{d['args']['seeds8']} on 8 objects; 8-object runs "
            f"capped at {d['args']['cap8']} interactions"
            + (f" except E = {d['args']['coverage8']}, which ran to full coverage" if d["args"]["coverage8"] else "")
        )
        + "). Interactions/s: median (min..max) over seeds"
        + ("" if skip8 else f", on 8 objects over the first {d['args']['cap8']} interactions")
        + "; x E = 1: ratio of the medians; full coverage / K: N of M runs "
        f"reached it. The whole benchmark took {fmt(d['seconds'] / 60, 1)} min.",
        "",
        *(
            [
                "x E = 1: over E = 1 with the same train_overlap"
                + (" and worker" if any(r.get("overlap_worker") for r in d["rows"]) else "")
                + "; x E = 1 without: over E = 1 without it (one environment as it runs by default).",
                "",
            ]
            if overlap
            else []
        ),
        rp.markdown_table(
            ["scene", "|A|", "E", "parallel_updates", "runs", "interactions/s", "x E = 1"]
            + (["x E = 1 without"] if overlap else [])
            + ["interactions/s, 2nd half of a coverage run", "full coverage / K", "x E = 1"],
            rows,
        ),
        "",
        "The speed and coverage targets, from these figures (the no-ROS loop):",
        "",
    ]

    def named(k):  # a target's key, without its _overlap tag (and worker), and the words for the tag
        base, worker = _overlap_tag(k)
        return base, "" if worker is None else " + train_overlap" + (f" ({worker})" if worker else "")

    for k, t in eight:
        k, tag = named(k)
        e, mode = k.split("_per_s_E", 1)[1].split("_", 1)
        mode += tag
        lines.append(
            f"- 8 objects / 75 actions, E = {e}" + (f", {mode}" if e != "1" else tag) + ": "
            f"{fmt(t['interactions_per_s'], 1)} interactions/s over "
            f"{t['over'].replace('--cap8', str(d['args']['cap8']))}, a 75,000-interaction run "
            f"in {fmt(t['minutes_for_75000'], 1)} min (target: 15): {verdict(t)}"
        )
    for k, t in three_x:
        k, tag = named(k)
        scene, mode = k[len("E4_3x_") :].split("_objects_")
        mode += tag
        lines.append(
            f"- E = 4 over E = 1, {NUMBER[scene]} objects, {mode}: {fmt(t['speedup'], 2)}x (target: 3x): {verdict(t)}"
        )
    for k, t in cov:
        k, tag = named(k)
        rest = k[len("coverage_within_10pct_") :]
        scene, rest = rest.split("_objects_")
        e, mode = rest.split("_", 1)
        mode += tag
        lines.append(
            f"- full coverage / K over E = 1's, {NUMBER[scene]} objects, E = {e[1:]}, {mode}: "
            f"{fmt(t['full_over_K_vs_E1'], 2)} (target: at most 1.10): {verdict(t)}"
        )
    return "\n".join(lines) + "\n\n" + source(rel)


def _one_and_four(d: dict) -> tuple[dict, dict]:
    """{seed: run} of a bench_envs artefact's coverage runs: E = 1 per_transition and E = 4 predictor_per_round."""

    def runs(e, mode):
        return {r["seed"]: r for r in d["runs"] if r["envs"] == e and r["mode"] == mode and r["to_full"]}

    one, four = runs(1, "per_transition"), runs(4, "predictor_per_round")
    assert one and set(one) == set(four), "every seed needs both runs"
    return one, four


def block_envs8_e4_seeds6(rel: str = "docs/bench/envs8_e4_seeds6.json") -> str:
    """8 objects / 75 actions, E = 1 and E = 4 predictor_per_round, both to full coverage in one run of the
    code as it is (the one-push table changed 8-object runs after the envs8_e4 block): per seed, the two
    counts and their ratio, the ratio of means (the coverage rule) and the whole runs' speeds."""
    d = load(rel)
    one, four = _one_and_four(d)
    rows = []
    for seed in sorted(one):
        a, b = one[seed], four[seed]
        rows.append(
            [
                str(seed),
                str(a["full_at"] or "not reached"),
                str(b["full_at"] or "not reached"),
                fmt(b["full_at"] / a["full_at"], 2) if a["full_at"] and b["full_at"] else "-",
                fmt(a["interactions_per_s"], 1),
                fmt(b["interactions_per_s"], 1),
                fmt(b["interactions_per_s"] / a["interactions_per_s"], 2),
            ]
        )
    covered = all(r["full_at"] for r in [*one.values(), *four.values()])
    ratio = (
        statistics.mean(r["full_at"] for r in four.values()) / statistics.mean(r["full_at"] for r in one.values())
        if covered
        else None
    )
    speed = statistics.median(four[s]["interactions_per_s"] / one[s]["interactions_per_s"] for s in one)
    tag = " + train_overlap" if next(iter(one.values())).get("overlap") else ""
    return (
        f"`benchmarks/bench_envs.py --skip3 --envs 1,4 --modes per_transition,predictor_per_round --seeds8 "
        f"{d['args']['seeds8']} --coverage8 1,4{' --overlap on' if tag else ''}` (commit {d['commit']}; "
        f"{d['machine']}, "
        f"{d['date'][:10]}; today's default predictor; one process, the runs one after another): 8 objects / 75 "
        f"actions, E = 1 and E = 4 `predictor_per_round`, both{tag} (the same choices as without it), to full "
        f"coverage; interactions to full coverage per seed and interactions/s over the whole run:\n\n"
        + rp.markdown_table(
            ["seed", "E = 1: full coverage at", "E = 4", "ratio", "E = 1: interactions/s", "E = 4", "ratio"], rows
        )
        + "\n\n"
        + (
            ""
            if ratio is None
            else f"Ratio of means of interactions to full coverage: {fmt(ratio, 3)} (the coverage "
            f"rule: at most 1.10, {'met' if ratio <= 1.10 else 'not met'}). "
        )
        + f"Median speed ratio over the seeds: {fmt(speed, 2)}x (the target: at least 3x, "
        f"{'met' if speed >= 3.0 else 'not met'}).\n\n" + source(rel)
    )


# the latest full runs, each with train_overlap's worker (the first two predate recording it: a thread then)
ENVS_75K_LATEST = {
    "docs/bench/envs_75k_amd_1223_step.json": "thread",
    "docs/bench/envs_75k_amd_1223_step_seed1.json": "thread",
    "docs/bench/envs_75k_amd_1224_process.json": "process",
}


ENVS_SPEED3 = "docs/bench/envs3_workers.json"  # E = 1 and 4, without train_overlap and with each worker, 6 seeds


ENVS_TAIL = "docs/bench/envs_tail.json"  # 3 objects, E = 1 and 4 in every mode, 12 seeds


ENVS3_E8 = (
    "docs/bench/envs3_e8_seeds12.json"  # 3 objects, E = 1 and 8 (per_transition, predictor_per_round), the same 12
)


ENVS8_SEEDS6 = "docs/bench/envs8_e4_seeds6.json"  # 8 objects, E = 1 and 4 predictor_per_round, 6 seeds


def _setting(key: str) -> str:
    """A bench_envs target key's mode and overlap tag in words: 'predictor_per_round_overlap_process' ->
    `predictor_per_round` + `train_overlap` (process worker)."""
    base, worker = _overlap_tag(key)
    return f"`{base}`" + (
        "" if worker is None else " + `train_overlap` (opt-in" + (f"; {worker} worker)" if worker else ")")
    )


def block_envs_targets() -> str:
    """The parallel-environment targets, one line each, from the latest artefact that measures each on this machine:
    all of the no-ROS loop (core.agent.run_loop_many in one process), with the opt-in train_overlap named."""
    runs75 = [(load(rel), worker) for rel, worker in ENVS_75K_LATEST.items()]
    t3 = load(ENVS_SPEED3)["targets"]
    best3 = max((k for k in t3 if k.startswith("E4_3x_three_objects_")), key=lambda k: t3[k]["speedup"])
    # E = 4 in every mode and E = 8 in two, the same twelve seeds (each artefact's E = 1 is the same runs)
    rows3 = {rel: load(rel)["rows"] for rel in (ENVS_TAIL, ENVS3_E8)}
    tail = {(r["envs"], r["mode"]): r["milestones"]["1.0"] for rs in rows3.values() for r in rs if r["envs"] > 1}
    e1 = {rel: next(r["milestones"]["1.0"]["mean"] for r in rs if r["envs"] == 1) for rel, rs in rows3.items()}
    assert len(set(e1.values())) == 1, f"the two artefacts' one-environment runs differ: {e1}"
    best_tail = min(tail, key=lambda k: tail[k]["over_E1"])
    one, four = _one_and_four(load(ENVS8_SEEDS6))
    speed8 = [four[k]["interactions_per_s"] / one[k]["interactions_per_s"] for k in sorted(one)]
    cov8 = statistics.mean(r["full_at"] for r in four.values()) / statistics.mean(r["full_at"] for r in one.values())
    ok = lambda met: "**met**" if met else "not met"  # noqa: E731
    rows = [
        [
            "8 objects / 75 actions: 75,000 interactions in at most 15 min",
            "; ".join(f"seed {d['args']['seed']}, {w} worker: {fmt(d['minutes'], 1)} min" for d, w in runs75)
            + f", {ok(all(d['met'] for d, _ in runs75))}",
            "E = 8, `predictor_per_round` + `train_overlap` (opt-in)",
            ", ".join(f"`{pathlib.PurePath(r).name}`" for r in ENVS_75K_LATEST),
        ],
        [
            "E = 4 at least 3x the interactions/s of E = 1, 8 objects",
            f"median {fmt(statistics.median(speed8), 2)}x (min {fmt(min(speed8), 2)}) over {len(speed8)} seeds, "
            f"{ok(min(speed8) >= 3.0)}",
            "`predictor_per_round` + `train_overlap` (opt-in; thread worker)",
            f"`{pathlib.PurePath(ENVS8_SEEDS6).name}`",
        ],
        [
            "E = 4 at least 3x the interactions/s of E = 1, 3 objects",
            f"{fmt(t3[best3]['speedup'], 2)}x at best, {ok(t3[best3]['met'])}",
            _setting(best3.removeprefix("E4_3x_three_objects_")),
            f"`{pathlib.PurePath(ENVS_SPEED3).name}`",
        ],
        [
            "interactions to full coverage at most 1.10x E = 1's, 8 objects, E = 4",
            f"{fmt(cov8, 3)} (ratio of means over {len(one)} seeds), {ok(cov8 <= 1.10)}",
            "`predictor_per_round`",
            f"`{pathlib.PurePath(ENVS8_SEEDS6).name}`",
        ],
        [
            "interactions to full coverage at most 1.10x E = 1's, 3 objects, E = 4 or 8",
            f"{fmt(tail[best_tail]['over_E1'], 2)} at best (ratio of means over {tail[best_tail]['n']} seeds), "
            f"{ok(tail[best_tail]['over_E1'] <= 1.10)}",
            f"E = {best_tail[0]}, `{best_tail[1]}`",
            f"`{pathlib.PurePath(ENVS_TAIL).name}`, `{pathlib.PurePath(ENVS3_E8).name}`",
        ],
    ]
    return (
        "**The no-ROS loop** (`core.agent.run_loop_many`: E pybullet Worlds and one agent in one process, not "
        "the ROS graph), on this project's AMD EPYC machine (2 vCPUs), from the latest artefact that measures "
        "each target. `train_overlap` is opt-in and exists in the no-ROS loop only (the nodes do not declare "
        "it; in the graph the predictor and the actor are separate processes anyway):\n\n"
        + rp.markdown_table(["target", "measured", "setting", "artefact"], rows)
        + "\n\n"
        + source(*ENVS_75K_LATEST, ENVS8_SEEDS6, ENVS_SPEED3, ENVS_TAIL, ENVS3_E8)
    )


def block_envs_75k_pair(rel: str, field: str, key: str, values: tuple[str, str], command: str | None = None) -> str:
    """Capped bench_75k runs, two settings of one config field in turn (bench_75k --set field=value, or
    `command` as given)."""
    d = load(rel)
    runs = d["runs"]
    first = runs[0]
    command = command or f"--set {field}={key[0].upper()}"
    rows = [
        f"| run | `{field}` | interactions | seconds | interactions/s | 75,000 at that rate |",
        "|---|---|---|---|---|---|",
    ]
    for k, r in enumerate(runs, 1):
        x = r["run"]
        rows.append(
            f"| {k} | {r[key]} | {x['interactions']} | {fmt(x['seconds'], 1)} | "
            f"{fmt(x['interactions_per_s'], 1)} | {fmt(75000 / x['interactions_per_s'] / 60, 1)} min |"
        )
    by = {c: [r["run"]["interactions_per_s"] for r in runs if r[key] == c] for c in values}
    med = {c: statistics.median(v) for c, v in by.items()}
    a, b = values
    return (
        f"`benchmarks/bench_75k.py {command} --cap {first['run']['cap']}` (commit {first['commit']}; "
        f"{first['machine']}, {first['date'][:10]}; the {({4: 'four', 6: 'six'}).get(len(runs), len(runs))} runs "
        f"one after the other, in the order below, "
        f"nothing else running): 8 objects / 75 actions, E = {first['args']['envs']}, "
        f"`parallel_updates: {first['args']['mode']}`, `train_overlap: true`, seed {first['args']['seed']}.\n\n"
        + "\n".join(rows)
        + "\n\n"
        f"Median interactions/s: {a} {fmt(med[a], 1)} ({fmt(min(by[a]), 1)}..{fmt(max(by[a]), 1)}), "
        f"{b} {fmt(med[b], 1)} ({fmt(min(by[b]), 1)}..{fmt(max(by[b]), 1)}); "
        f"{a} / {b} {fmt(med[a] / med[b], 2)}.\n\n" + source(rel)
    )


def block_envs_75k_rollouts_pair(rel: str = "docs/bench/envs_75k_rollouts_pair.json") -> str:
    """The cost per interaction of the `rollouts` preset: today's default and the preset in turn."""
    return block_envs_75k_pair(
        rel,
        "preset",
        "preset",
        ("rollouts", "none"),
        "[--set predictor.prior_damping=true --set predictor.train_objects=all]",
    )


def block_envs_75k_one_push(rel: str = "docs/bench/envs_75k_one_push.json") -> str:
    """Capped bench_75k runs of the code before the one-push table and of the code with it, the default and
    the `rollouts` preset, in a palindromic order (so a drift of the machine hits every comparison alike)."""
    d = load(rel)
    runs = d["runs"]
    rows = [
        "| run | code | `preset` | interactions | seconds | interactions/s | full coverage at |",
        "|---|---|---|---|---|---|---|",
    ]
    for k, r in enumerate(runs, 1):
        x = r["run"]
        rows.append(
            f"| {k} | {r['code']} ({r['commit']}) | {r['preset']} | {x['interactions']} | {fmt(x['seconds'], 1)} | "
            f"{fmt(x['interactions_per_s'], 1)} | {x['full_at'] if x['full_at'] is not None else '-'} |"
        )
    rate = {
        (c, p): statistics.median(r["run"]["interactions_per_s"] for r in runs if (r["code"], r["preset"]) == (c, p))
        for c in ("before", "after")
        for p in ("none", "rollouts")
    }
    first = runs[0]
    return (
        f"`benchmarks/bench_75k.py [--set predictor.prior_damping=true --set predictor.train_objects=all] --cap "
        f"{first['run']['cap']}`, the code before the one-push table and with it ({first['machine']}, "
        f"{first['date'][:10]}; the {len(runs)} runs one after the other in the order below, nothing else running): "
        f"8 objects / 75 actions, E = {first['args']['envs']}, `parallel_updates: {first['args']['mode']}`, "
        f"`train_overlap: true`, seed {first['args']['seed']}.\n\n" + "\n".join(rows) + "\n\n"
        f"Median interactions/s, before / after: the default {fmt(rate['before', 'none'], 1)} / "
        f"{fmt(rate['after', 'none'], 1)} (after / before {fmt(rate['after', 'none'] / rate['before', 'none'], 2)}), "
        f"`rollouts` {fmt(rate['before', 'rollouts'], 1)} / {fmt(rate['after', 'rollouts'], 1)} (after / before "
        f"{fmt(rate['after', 'rollouts'] / rate['before', 'rollouts'], 2)}); `rollouts` / the default: before "
        f"{fmt(rate['before', 'rollouts'] / rate['before', 'none'], 2)}, after "
        f"{fmt(rate['after', 'rollouts'] / rate['after', 'none'], 2)}.\n\n" + source(rel)
    )


def block_envs_tail(rel: str = "docs/bench/envs_tail.json") -> str:
    """Where the parallel settings spend their extra interactions: bench_envs's milestones of the triples tried."""
    d = load(rel)
    rows3 = [r for r in d["rows"] if r["scene"] == "three_objects"]
    fracs = [f for f in rows3[0]["milestones"]]
    head = (
        ["E", "parallel_updates", "runs"]
        + [f"{round(float(f) * 100)} % of K tried" for f in fracs]
        + ["rounds to full coverage"]
    )
    rows = []
    for r in rows3:
        m = r["milestones"]
        cells = []
        for f in fracs:
            x = m.get(f)
            cells.append(
                "-"
                if x is None
                else fmt(x["mean"], 0)
                + ("" if r["envs"] == 1 or x["over_E1"] is None else f" ({fmt(x['over_E1'], 2)}x)")
            )
        full = m.get("1.0")
        rows.append(
            [str(r["envs"]), r["mode"] if r["envs"] > 1 else "(one environment)", str(r["runs"])]
            + cells
            + ["-" if full is None else fmt(full["rounds_mean"], 0)]
        )
    seeds = d["args"]["seeds3"]
    return (
        f"`benchmarks/bench_envs.py --skip8 --envs 1,4 --modes {d['args']['modes']} --seeds3 {seeds}` "
        f"(commit {d['commit']}; {d['machine']}, {d['date'][:10]}; the default predictor; beside other work, "
        f"so its times are not read): 3 objects / {rows3[0]['actions']} actions, K = "
        f"{3 * 2 * int(rows3[0]['actions'])}. Mean interactions until the given share of the K triples had "
        f"been tried (x E = 1: over one environment's mean), and the mean rounds of E choices to full "
        f"coverage:\n\n" + rp.markdown_table(head, rows) + "\n\n" + source(rel)
    )
