"""The graph under load and over time: reproducibility, floods of bad messages, a 20,000-interaction soak, the live
view's cost, and offline training against the online predictor."""

from __future__ import annotations

from intuphys_agent import reproduction as rp

from .common import fmt, load, source


def block_graph_repro() -> str:
    rel = "docs/bench/graph_repro.json"
    d = load(rel)
    runs = d["runs"]
    each = "; ".join(
        f"{r['interactions']} interactions, full at {r['full_coverage_at']}, final mean loss {r['final_mean_loss']!r}"
        for r in runs
    )
    if d["same_count"] and d["same_curve"] and d["same_final_loss"]:
        verdict = (
            "they agree exactly: the same count, the same coverage curve and the same final mean loss to the "
            "last digit. On one machine, with the same seed, the graph is reproducible; across machines it "
            "is not (Table 1's seeds differ between CPUs)"
        )
    elif d["same_count"]:
        verdict = "they agree in the interaction counts but not in every figure"
    else:
        verdict = "they differ"
    return (
        f"`benchmarks/bench_graph_repro.py` ran `experiment --seed {d['args']['seed']}` {len(runs)} times "
        f"({d['machine']}, {d['date'][:10]}): {each}; {verdict}.\n\n" + source(rel)
    )


def block_soak() -> str:
    rel = "docs/bench/soak.json"
    d = load(rel)
    s = d["summary"]
    rows = []
    for proc, rss in s["rss_mb"].items():
        rows.append(
            [proc]
            + [fmt(rss[k], 1) for k in ("10%", "50%", "90%", "100%")]
            + [fmt(s["slope_mb_per_1000_interactions"][proc], 2)]
        )
    rate = ", ".join(fmt(x, 1) for x in s["rate_per_10pct_segment"])
    return (
        f"Measured ({d['machine']}, {d['date'][:10]}, "
        f"recorder {'off' if d['args'].get('no_record') in (True, 'True') else 'on'}): "
        f"{d['interactions']} interactions in {fmt(d['loop_seconds'])} s "
        f"({fmt(d['interactions'] / d['loop_seconds'], 1)} interactions/s).\n\n"
        + rp.markdown_table(
            ["process", "RSS at 10 % [MB]", "50 %", "90 %", "100 %", "slope [MB per 1000 interactions]"], rows
        )
        + f"\n\nInteractions/s per 10 % segment: {rate}.\n\n"
        + source(rel)
    )


def block_live() -> str:
    rel = "docs/bench/live.json"
    d = load(rel)
    c = d["cases"]
    frames = [x["client_frames"] for x in c["foxglove + client"]["runs"] if x["client_frames"]]
    return (
        f"`benchmarks/bench_live.py` ({d['repeats']} interleaved repeats of {d['interactions']} interactions, "
        f"recorder on; {d['machine']}, {d['when']}): median (min..max) interactions/s without the foxglove node "
        f"{fmt(c['no foxglove']['median'], 1)} ({fmt(c['no foxglove']['min'], 1)}..{fmt(c['no foxglove']['max'], 1)}), "
        f"with it and no client {fmt(c['foxglove, no client']['median'], 1)} "
        f"({fmt(c['foxglove, no client']['min'], 1)}..{fmt(c['foxglove, no client']['max'], 1)}), with it and a "
        f"client subscribed to every topic {fmt(c['foxglove + client']['median'], 1)} "
        f"({fmt(c['foxglove + client']['min'], 1)}..{fmt(c['foxglove + client']['max'], 1)}; the client got "
        f"{min(frames)}-{max(frames)} frames a run).\n\n" + source(rel)
    )


def block_flood() -> str:
    rel = "docs/bench/flood.json"
    d = load(rel)
    runs = d["runs"]

    def span(key, digits=None):
        v = [x[key] for x in runs]
        return f"{fmt(min(v), digits)}-{fmt(max(v), digits)}" if min(v) != max(v) else fmt(v[0], digits)

    return (
        f"Floods: `benchmarks/bench_flood.py` ({d['machine']}) sends {span('flood')} bad commands in "
        f"{span('sent_seconds', 2)} s into a running 3-object graph, {len(runs)} runs: the loop ran at "
        f"{span('rate_before', 1)} interactions/s in the 5 s before and {span('rate_during', 1)} in the 5 s from "
        f"the flood's start; the simulator counted {span('counted')} refusals and wrote {span('warn_lines')} log "
        "lines.\n\n" + source(rel)
    )


def block_offline() -> str:
    rel = "docs/bench/offline.json"
    d = load(rel)

    def one(k):
        e = d[k]
        return f"{fmt(e['pushed_pos_m'] * 1000, 3)} mm / {fmt(e['pushed_vel_ms'], 4)} m/s"

    o = d["offline_default"]
    return (
        f"`benchmarks/bench_offline.py` ({d['machine']}, {d['date'][:10]}): a {d['interactions']}-interaction "
        f"recording of the graph (3 objects, 27 actions, seed 0); pushed sphere, 1-frame error on the validation "
        f"split: online predictor {one('online')}; train_offline's defaults {one('offline_default')} (kept epoch "
        f"{o['kept_epoch']} of {o['epochs_run']}, stopped by {o['stopped']}, {fmt(o['wall_s'])} s); 30 fixed epochs "
        f"{one('offline_30_fixed')}.\n\n" + source(rel)
    )


def block_offline_heldout() -> str:
    """train_offline's held-out validation against the box pushes, seed by seed, and where the difference is:
    the held-out pushes split into those where no other sphere moved and those with a contact (issue 42)."""
    rel = "docs/bench/offline_heldout.json"
    d = load(rel)
    rows, within, free_within = [], 0, 0

    def mean(pushes):  # the pushed sphere's error, each distinct push weighted by its copies [mm]
        n = sum(p["copies"] for p in pushes)
        return sum(p["pos_err_mm"] * p["copies"] for p in pushes) / n if n else float("nan")

    for r in d["defaults"]:
        box = r["box_pushed_position_error_m"] * 1000
        free = [p for p in r["val_pushes"] if p["others_moved_mm"] == 0]
        contact = [p for p in r["val_pushes"] if p["others_moved_mm"] > 0]
        ratio, free_ratio = r["val_to_box"]["pos"], mean(free) / box
        within += ratio <= 2
        free_within += free_ratio <= 2
        rows.append([str(r["seed"]), f"{r['train_distinct']} / {r['val_distinct']}", str(r["kept_epoch"]),
                     fmt(r["val_pushed_position_error_m"] * 1000, 3), fmt(box, 3), fmt(ratio, 3),
                     f"{len(free)}: {fmt(mean(free), 3)} ({fmt(free_ratio, 3)}x)",
                     f"{len(contact)}: {fmt(mean(contact), 3)}"])
    n = len(rows)
    head = ["seed", "distinct pushes, training / held out", "kept epoch", "held-out error [mm]",
            "box error [mm]", "held out / box", "held-out pushes with no contact: count, error [mm] (/ box)",
            "with a contact: count, error [mm]"]
    rec = d["recording"]
    return (
        f"`benchmarks/bench_offline_heldout.py` ({d['machine']}, {d['date'][:10]}, commit {d['commit']}): "
        f"train_offline's defaults on one recording of the graph ({rec.get('transitions', '')} transitions, "
        f"3 objects / 27 actions), one training per seed; the pushed sphere's 1-frame position error on the "
        f"held-out distinct pushes and on {d['constants']['BOX_PUSHES']} box pushes (the transfer benchmark's, "
        f"forces drawn inside the action set's box) with the same checkpoint:\n\n"
        + rp.markdown_table(head, rows)
        + f"\n\n**Target** (held-out error within 2x of the box error): {within} of {n} seeds, **not met**. "
        f"On the held-out pushes where no other sphere moved, {free_within} of {n} seeds are within 2x: "
        f"the excess is the few held-out pushes with a contact (another sphere moved); each distinct push's "
        f"error is weighted by its copies.\n\n" + source(rel)
    )
