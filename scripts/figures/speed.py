"""Throughput: the simulator alone and through its node, the learning core's steps, the closed loop three ways, the
one-push table and the DQN step."""

from __future__ import annotations

import statistics

from intuphys_agent import reproduction as rp

from .common import NUMBER, default_candidate, fmt, load, med, source


def block_world() -> str:
    rel = "docs/bench/world.json"
    d = load(rel)
    rows = [
        [
            s.replace("_objects", " objects").replace("three", "3").replace("six", "6").replace("eight", "8"),
            med(d["world_fps"][s]),
            med(d["node_interactions_per_s"][s]) if s in d["node_interactions_per_s"] else "-",
        ]
        for s in d["world_fps"]
    ]
    return (
        f"`benchmarks/bench_world.py` (part of `make bench`), {d['machine']}, {d['date'][:16].replace('T', ' ')}, "
        f"median (min..max) of {d['args']['repeats']} runs:\n\n"
        + rp.markdown_table(
            ["scene", "world module alone [frames/s]", "through the node, client in another process [interactions/s]"],
            rows,
        )
        + "\n\n"
        + source(rel)
    )


def block_core() -> str:
    rel = "docs/bench/core.json"
    d = load(rel)
    rows = []
    for x in d["rows"]:
        if x["what"] == "select":
            continue
        ratio = statistics.median(x["naive_ms"]) / statistics.median(x["stationary_ms"])
        rows.append(
            [
                str(x["threads"]),
                str(x["N"]),
                str(x["A"]),
                "predictor" if x["what"] == "predictor" else "DQN",
                fmt(statistics.median(x["stationary_ms"])),
                fmt(statistics.median(x["distinct_ms"])),
                fmt(statistics.median(x["naive_ms"])),
                f"{ratio:.1f}x",
            ]
        )
    sel = [x for x in d["rows"] if x["what"] == "select"]
    sel_txt = ", ".join(
        f"N {x['N']} / {x['A']} actions {fmt(statistics.median(x['stationary_ms']), 2)} ms"
        for x in sel
        if x["threads"] == 1
    )
    return (
        f"`benchmarks/bench_core.py`, {d['machine']}, {d['date'][:16].replace('T', ' ')}, batch {d['batch']}, "
        f"hidden {d['hidden']}, the default DQN (SiLU, logit penalty); medians in ms:\n\n"
        + rp.markdown_table(
            ["threads", "N", "|A|", "step", "core, stationary", "core, distinct states", "naive", "naive / core"], rows
        )
        + f"\n\nGreedy selection (batch 1, 1 thread): {sel_txt}.\n\n"
        + source(rel)
    )


def block_default_one_push() -> str:
    """Table 1 with the one-push table (a change of code: 6 and 8 objects add in another order) against the
    contact artefacts' runs of today's default before it, the same seeds; 3 / 27 as the check that 3-object
    runs keep their bits."""
    return default_candidate(
        ["docs/bench/default_one_push.json", "docs/bench/default_one_push_big.json"],
        "docs/bench/default_one_push_seeds3_9.json",
        base=["docs/bench/default_contact.json", "docs/bench/default_contact_big.json"],
        base2="docs/bench/default_contact_seeds3_9.json",
        label="the one-push table (code, no config change)",
    )


def block_overlap_workers(rel: str = "docs/bench/overlap.json") -> str:
    """bench_overlap: one interaction's DQN steps alone, beside a predictor-training thread, beside a
    predictor-training process (the summary over the repeats)."""
    d = load(rel)

    def span(st, digits=2):
        return f"{fmt(st['median'], digits)} ({fmt(st['min'], digits)}..{fmt(st['max'], digits)})"

    rows = [
        [
            f"{NUMBER[m['scene'].split('_')[0]]}",
            m["actions"],
            span(m["alone_ms"]),
            span(m["thread_ms"]),
            span(m["thread_over_alone"]),
            span(m["process_ms"]),
            span(m["process_over_alone"]),
            span(m["predictor_step_ms"], 1),
        ]
        for m in d["summary"]
    ]
    steps = d["rows"][0]["dqn_steps"]
    return (
        f"`benchmarks/bench_overlap.py` (commit {d['commit']}; {d['machine']}, {d['date'][:10]}; nothing else "
        f"running; one torch thread per process): one interaction's DQN steps ({steps}, `ActorRole.train`) after "
        f"a 200-interaction default run, timed alone, beside the predictor's steps in a thread of the same "
        f"process and beside them in a forked process, the three interleaved call by call, "
        f"{d['rows'][0]['calls']} calls each; medians in ms, then median (min..max) over "
        f"{d['summary'][0]['repeats']} repeats:\n\n"
        + rp.markdown_table(
            [
                "objects",
                "actions",
                "alone [ms]",
                "beside a thread [ms]",
                "x alone",
                "beside a process [ms]",
                "x alone",
                "one predictor step [ms]",
            ],
            rows,
        )
        + "\n\n"
        + source(rel)
    )


def block_dqn_step(rel: str = "docs/bench/dqn_step.json") -> str:
    """bench_dqn_step: one DQN step with the written gradient and with autograd, interleaved."""
    d = load(rel)
    rows = [
        "| objects | actions | written [ms] | autograd [ms] | autograd / written (IQR) | steps | losses the same |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in d["rows"]:
        rows.append(
            f"| {r['scene'].split('_')[0]} | {r['actions']} | {fmt(r['written_ms'], 3)} | {fmt(r['autograd_ms'], 3)} | "
            f"{fmt(r['autograd_over_written'], 2)} ({fmt(r['ratio_iqr'][0], 2)}..{fmt(r['ratio_iqr'][1], 2)}) | "
            f"{r['steps']} | {'yes' if r['same_losses'] else 'no'} |"
        )
    return (
        f"`benchmarks/bench_dqn_step.py` (commit {d['commit']}; {d['machine']}, {d['date'][:10]}; one torch thread, "
        f"nothing else running): the default DQN after a 200-interaction default run, both gradients stepping "
        f"the same batches, one after the other, step by step; medians, and the median and quartiles of the "
        f"per-step ratio:\n\n" + "\n".join(rows) + "\n\n" + source(rel)
    )


def block_one_push(rel: str = "docs/bench/one_push.json") -> str:
    """bench_one_push: a predictor training step with every relation decoded and with the one-push table."""
    d = load(rel)
    rows = [
        "| objects | actions | train_objects | every relation [ms] | one push [ms] | every / one push | "
        "relations left | the predictor takes |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in d["rows"]:
        rows.append(
            f"| {r['objects']} | {r['actions']} | {r['train_objects']} | {med(r['ms']['every relation'])} | "
            f"{med(r['ms']['one push'])} | {fmt(r['ratio'], 2)} | {fmt(r['relation_share'], 2)} | "
            f"{r['default_takes']} |"
        )
    return (
        f"`benchmarks/bench_one_push.py` (commit {d['commit']}; {d['machine']}, {d['date'][:10]}; one torch "
        f"thread, nothing else running): one predictor training step on a stationary batch of {d['batch']} on "
        f"each scene's spheres, the default predictor, both paths on the same batch and weights, alternated; "
        f'median (min..max) of {len(d["rows"][0]["ms"]["one push"])} steps each. "relations left" is the share '
        f"of the relations the table decodes; the predictor takes it at {fmt(d['one_push_at'], 2)} or less "
        f"(`core/predictor.py`, `ONE_PUSH_AT`):\n\n" + "\n".join(rows) + "\n\n" + source(rel)
    )


GRAPH_ENVS = "docs/bench/graph_envs.json"  # bench_graph.py: 8 objects / 75 actions, E = 1, 2, 4, 8, recorder on
GRAPH_SMALL = "docs/bench/graph_envs_3_27.json"  # the same on 3 objects / 27 actions, E = 1
GRAPH_REPEAT = "docs/bench/graph_envs_repeat.json"  # the same code and benchmark again, E = 4 and 8 (the host varies)
# The same benchmark before transition and scene_state went through plumbing.cdr (52c411e) and before the
# recorder and the runner polled (dc28adb).
BEFORE_CDR = ("docs/bench/graph_envs_before_cdr.json", "docs/bench/graph_envs_3_27_before_cdr.json")
NODES = ("simulator", "predictor", "motivator", "actor", "recorder", "runner")


def _speeds(d: dict) -> list[tuple[str, list, list, list]]:
    out = []
    for e, v in sorted(d["envs"].items(), key=lambda kv: int(kv[0])):
        g = [r["interactions_per_s"] for r in v["graph"]]
        lp = [r["interactions_per_s"] for r in v["loop"]]
        out.append((e, g, lp, [a / b for a, b in zip(g, lp)]))
    return out


def block_graph_envs() -> str:
    """The ROS graph first (recorded, today's defaults), the no-ROS loop beside it, the targets of 8 objects /
    75 actions at E = 4 and of 3 objects / 27 actions at E = 1; then where each node's CPU goes and what
    crosses each topic."""
    big, small = load(GRAPH_ENVS), load(GRAPH_SMALL)
    rows = []
    for d in (big, small):
        scene = f"{d['args']['scene'].replace('_objects', ' objects')} / {d['args']['actions']}"
        for e, g, lp, ratio in _speeds(d):
            minutes = 75000 / statistics.median(g) / 60
            rows.append([scene, e, med(g), med(lp), med(ratio), f"{minutes:.0f} min"])
    table = rp.markdown_table(["scene / actions", "E", "graph, recorded [interactions/s]",
                               "no-ROS loop [interactions/s]", "graph / loop", "75,000 at the graph's median"],
                              rows)
    targets = []
    # E = 4 from every run of it (the benchmark and its repeat): the machine's speed moves between runs.
    runs4 = [{e: (g, ratio) for e, g, _, ratio in _speeds(d)}.get("4") for d in (big, load(GRAPH_REPEAT))]
    runs4 = [r for r in runs4 if r]
    if runs4:
        rates = [statistics.median(g) for g, _ in runs4]
        ratios = [statistics.median(ratio) for _, ratio in runs4]
        targets.append(f"8 objects / 75 actions, E = 4: {' and '.join(fmt(r) for r in rates)} interactions/s "
                       f"against the target of 83 (met in {sum(r >= 83 for r in rates)} of {len(rates)} runs), "
                       f"{' and '.join(f'{r:.3f}x' for r in ratios)} the loop against 0.9x "
                       f"(met in {sum(r >= 0.9 for r in ratios)} of {len(ratios)})")
    s1 = {e: ratio for e, _, _, ratio in _speeds(small)}
    if "1" in s1:
        r = statistics.median(s1["1"])
        targets.append(f"3 objects / 27 actions, E = 1: {r:.2f}x the loop against 1.0x "
                       f"({'met' if r >= 1.0 else 'not met'})")
    cpu_rows = []
    for e, v in sorted(big["envs"].items(), key=lambda kv: int(kv[0])):
        def ms(r, n):  # the E simulators (env<k>/simulator) together
            return sum(c["ms_per_interaction"] for k, c in r["cpu"].items() if k.rsplit("/", 1)[-1] == n)
        per = {n: statistics.median([ms(r, n) for r in v["graph"]]) for n in NODES}
        loop_ms = statistics.median([r["ms_per_interaction"] for r in v["loop"]])
        cpu_rows.append([e] + [fmt(per[n], 2) for n in NODES]
                        + [fmt(sum(per.values()), 2), fmt(loop_ms, 2)])
    cpu = rp.markdown_table(["E", "simulators", *NODES[1:], "all nodes", "no-ROS loop"], cpu_rows)
    # What plumbing.cdr changed: graph / loop of each run (both measured in the same run, so the host's drift
    # between the two benchmarks cancels), before and after.
    lever_rows, befores = [], [load(r) for r in BEFORE_CDR]
    for before, after in zip(befores, (big, small)):
        scene = f"{after['args']['scene'].replace('_objects', ' objects')} / {after['args']['actions']}"
        old = {e: ratio for e, _, _, ratio in _speeds(before)}
        for e, _, _, ratio in _speeds(after):
            if e in old:
                lever_rows.append([scene, e, med(old[e]), med(ratio)])
    then = befores[0].get("commit_at_write", befores[0]["commit"])
    rep = load(GRAPH_REPEAT)
    repeat = rp.markdown_table(["E", "graph, recorded [interactions/s]", "no-ROS loop [interactions/s]",
                                "graph / loop"], [[e, med(g), med(lp), med(ratio)] for e, g, lp, ratio in _speeds(rep)])
    lever = rp.markdown_table(["scene / actions", "E", f"graph / loop at {then}", "graph / loop now"], lever_rows)
    last = max(big["envs"], key=int)
    topics = big["envs"][last]["graph"][0]["topics"]
    top = rp.markdown_table(["topic", "messages per interaction", "mean size [bytes]"],
                            [[t, fmt(v["per_interaction"], 2), fmt(v["mean_bytes"], 0)]
                             for t, v in sorted(topics.items())])
    n = big["args"]["repeats"]
    def commits(d):
        return (f"commit {d['commit']}" if d.get("commit_at_write", d["commit"]) == d["commit"] else
                f"commit {d['commit']} at its start, {d['commit_at_write']} at its end")
    return (f"`benchmarks/bench_graph.py`, {big['machine']}, {big['date'][:16].replace('T', ' ')} ({commits(big)}) "
            f"and {small['date'][:16].replace('T', ' ')} ({commits(small)}): "
            f"{big['args']['interactions']} interactions (3 objects: {small['args']['interactions']}) of "
            "today's defaults, exploring (`--no-stop-at-full-coverage`), the graph recorded; interactions per "
            "second over the steady part of each run (20 % to 90 % of its interactions), median (min..max) of "
            f"{n} repeats, graph and loop interleaved:\n\n{table}\n\n"
            "**Targets:** " + "; ".join(targets) + ".\n\n"
            f"The same benchmark again on the same code ({rep['date'][:16].replace('T', ' ')}, commit "
            f"{rep['commit']}), 8 objects / 75 actions, E = 4 and 8, median (min..max) of {rep['args']['repeats']}: "
            "the machine's speed moves between runs (the loop alone varies by half), so both runs count:\n\n"
            f"{repeat}\n\n"
            "Before the simulator wrote the bytes of transition and scene_state itself and the learners decoded "
            "them (`plumbing.cdr`), and before the recorder and the runner took their messages every 50 / 100 ms "
            f"instead of waking for each, the same benchmark at {then} (each ratio of one run's interleaved "
            f"repeats):\n\n{lever}\n\n"
            "CPU per interaction of each process of the graph, 8 objects / 75 actions, milliseconds (utime + "
            "stime over the same window, median of the repeats; the loop is one process):\n\n"
            f"{cpu}\n\nWhat crosses each topic at E = {last} (counted in the recording; markers are published "
            f"at a rate, not per interaction):\n\n{top}\n\n"
            + source(GRAPH_ENVS, GRAPH_SMALL, GRAPH_REPEAT, *BEFORE_CDR))
