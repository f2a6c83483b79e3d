"""A run folder's outputs: metrics.csv, losses.csv, summary.json, coverage.png, loss.png, report.md."""
from __future__ import annotations

import csv
import json
import pathlib

from .monitor import Monitor, rate


def write_outputs(run_dir: pathlib.Path, args, monitor: Monitor, wall: float, outcome: str,
                  restarts: list | None = None, lost: list | None = None, recording: dict | None = None) -> dict:
    restarts = list(restarts or [])
    rows = [{"wall_time": t, "interactions": s.interactions, "action_coverage": s.action_coverage,
             "triples_tried": s.triples_tried, "mean_loss": s.mean_loss, "mean_reward": s.mean_reward,
             "full_coverage_at": s.full_coverage_at} for t, s in monitor.status]
    mode = "a" if args.resume and (run_dir / "metrics.csv").exists() else "w"
    if rows:
        with open(run_dir / "metrics.csv", mode, newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            if mode == "w":
                w.writeheader()
            w.writerows(rows)
    with open(run_dir / "losses.csv", mode, newline="") as f:
        w = csv.writer(f)
        if mode == "w":
            w.writerow(["interaction_id", "loss", "position_error", "velocity_error"]
                       + (["env"] if getattr(args, "envs", 1) > 1 else []))
        w.writerows(monitor.losses)
    all_rows = []
    if (run_dir / "metrics.csv").exists():
        with open(run_dir / "metrics.csv", newline="") as f:
            all_rows = list(csv.DictReader(f))
    last = all_rows[-1] if all_rows else {}
    # What no agent_status told is unknown, not 0: null in summary.json, with a "<key>_reason".
    reasons = {}
    no_status = "no agent_status arrived in any session of this run (metrics.csv has no row)"

    def measured(key, column, cast):
        value = last.get(column, "")
        if value in ("", None):
            reasons[f"{key}_reason"] = no_status
            return None
        return cast(value)

    K = lower_bound_K(args, monitor, reasons)
    full_at = measured("full_coverage_at", "full_coverage_at", int)
    if full_at == 0:  # AgentStatus says 0 for "not reached": the summary says so in words, not as a count
        full_at = None
        reasons["full_coverage_at_reason"] = ("full action coverage not reached in the "
                                              f"{measured('interactions', 'interactions', int)} "
                                              "interactions of this run")
    summary = {
        "scene": args.scene, "actions": args.actions, "mode": args.mode, "seed": args.seed,
        "outcome": outcome, "interactions": measured("interactions", "interactions", int),
        "action_coverage": measured("action_coverage", "action_coverage", float),
        "triples_tried": measured("triples_tried", "triples_tried", float),
        "full_coverage_at": full_at, "lower_bound_K": K,
        "ratio_to_K": (full_at / K) if (full_at and K) else None,
        "final_mean_loss": measured("final_mean_loss", "mean_loss", float),
        "wall_seconds_this_session": round(wall, 1),
        "interactions_per_second": rate(monitor.status),
        "composed": args.composed,
        "preset": args.preset,
        "reset_jitter": getattr(args, "reset_jitter", 0.0),  # > 0: a new layout at each reset, not the paper's world
        "restarts": restarts,
        "envs": getattr(args, "envs", 1),
        "role": getattr(args, "role", "all"),
        "environments_lost": list(lost or []),
        # Whether the recorder confirmed every message of the run's end (wait_for_recording); null
        # without a recorder, or when the run ended otherwise (Ctrl-C, a death, the time limit).
        "recording": recording,
    }
    if summary["interactions_per_second"] is None:
        reasons["interactions_per_second_reason"] = (f"{len(monitor.status)} agent_status in this session "
                                                     "(a rate needs two)")
    summary.update(reasons)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    plots(run_dir, all_rows)
    report(run_dir, summary)
    return summary


def lower_bound_K(args, monitor: Monitor, reasons: dict) -> int | None:
    """K = N (N-1) |A| of the scene the actor reported, else of the scene and action set asked for."""
    if monitor.status:
        s = monitor.status[-1][1]
        return s.num_objects * (s.num_objects - 1) * s.num_actions
    from intuphys_sim.scenes import SceneError, load_scene

    try:
        n = load_scene(args.scene).num_objects
    except SceneError as err:
        reasons["lower_bound_K_reason"] = f"no agent_status in this session and {err}"
        return None
    return n * (n - 1) * int(args.actions)


def plots(run_dir: pathlib.Path, rows) -> None:
    if not rows:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [int(r["interactions"]) for r in rows]
    for name, keys, ylabel in (("coverage", ("action_coverage", "triples_tried"), "fraction"),
                               ("loss", ("mean_loss",), "mean prediction loss [m + m/s]")):
        fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
        for k in keys:
            ax.plot(x, [float(r[k]) for r in rows], label=k.replace("_", " "))
        ax.set_xlabel("interactions")
        ax.set_ylabel(ylabel)
        if name == "loss":
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend()
        ax.set_title(run_dir.name, fontsize=8)
        fig.tight_layout()
        fig.savefig(run_dir / f"{name}.png")
        plt.close(fig)


def offline_fits(s: dict) -> str:
    """report.md's lines for --fit-offline ('' without it)."""
    lines = []
    for f in s.get("offline_fits") or ():
        if "checkpoint" in f:
            # train_offline's figures (fit_summary): the held-out recording's error beside the generated set's
            if f.get("val_position_error_m") is None:
                val = (f"{f['epochs_run']} epochs, the fixed budget: {f.get('distinct')} distinct transitions, too few "
                       "to hold any out, no validation error")
            else:
                val = (f"kept epoch {f['kept_epoch']} of {f['epochs_run']}; validation 1-frame error "
                       f"{f['val_position_error_m']:.5f} m, {f['val_velocity_error_ms']:.4f} m/s"
                       + (f" on the held-out recording ({f['val_distinct']} of {f['distinct']} distinct transitions, "
                          "never trained on)" if "val_distinct" in f else ""))
            if f.get("box_pushed_position_error_m") is not None:
                pushed = f.get("val_pushed_position_error_m")
                val += ("; pushed sphere " + (f"{1000 * pushed:.3f} mm held out against " if pushed is not None else "")
                        + f"{1000 * f['box_pushed_position_error_m']:.3f} mm on {f['box_pushes']} generated box "
                        "pushes (generalization)")
            lines.append(f"- fitted offline, `--preset {f['preset']}`: `{pathlib.Path(f['checkpoint']).name}` "
                         f"({f['transitions']} transitions, {val}; predictor node: `-p initial_checkpoint:=...`)")
        else:
            lines.append(f"- fitted offline, `--preset {f['preset']}`: **none** ({f.get('error') or f.get('skipped')})")
    return "".join("\n" + line for line in lines)


def report(run_dir: pathlib.Path, s: dict) -> None:
    def num(key, spec):  # a number, or what summary.json says about its absence
        return "n/a (" + s.get(f"{key}_reason", "unknown") + ")" if s[key] is None else format(s[key], spec)

    ratio = f"{s['ratio_to_K']:.2f} x K" if s["ratio_to_K"] else "-"
    restarts = "; ".join(f"{r['node']} at {r['seconds']} s ({r['time']}, exit {r['exit_code']}, "
                         f"{r['interactions']} interactions)" for r in s.get("restarts", [])) or "none"
    reached = (f"full action coverage after **{s['full_coverage_at']}** interactions ({ratio}, "
               f"lower bound K = N(N-1)|A| = {s['lower_bound_K']})" if s["full_coverage_at"]
               else f"action coverage {num('action_coverage', '.1%')} (not full) after "
                    f"{num('interactions', 'd')} interactions")
    rec = s.get("recording")
    recording = ("not checked (" + (rec["reason"] if rec else "no recorder, or the run did not end at full coverage "
                                    "or the cap") + ")" if not rec or rec["confirmed"] is None
                 else f"the recorder confirmed every message ({rec['waited_seconds']} s of waiting)" if rec["confirmed"]
                 else f"**incomplete**: {rec['reason']}; it lacks "
                      + ", ".join(f"{n} {t}" for t, n in rec.get("missing", {}).items()))
    jitter = s.get("reset_jitter") or 0.0
    layout = (f"\n- world: a new layout at each reset (`reset_jitter` {jitter} m), not the paper's fixed layout, "
              f"so its coverage is not a Table 1 figure" if jitter else "")
    composed = ", composed" if s["composed"] else ""
    text = f"""# Run {run_dir.name}

- scene `{s['scene']}`, {s['actions']} actions, {s['mode']}, seed {s['seed']}{composed}{layout}
- outcome: {s['outcome']}
- reached: {reached}
- triples (focus, relation, action) tried: {num('triples_tried', '.1%')}
- final mean prediction loss (last window): {num('final_mean_loss', '.5f')}
- wall time of this session: {s['wall_seconds_this_session']} s
- nodes restarted (--respawn): {restarts}
- recording: {recording}{offline_fits(s)}

Paper (Choi & Yoon, Table 1) for comparison: 3 objects / 27 actions 770 +- 188 interactions,
3/75 2506 +- 402, 6/27 7311 +- 2182, 6/75 25959 +- 3609, 8/27 22836 +- 2225, 8/75 coverage 0.8 at 75000.

![coverage](coverage.png)
![loss](loss.png)

Files: `params.yaml` (ROS parameters of every node), `checkpoints/`, `recording*/` (rosbag2 MCAP),
`metrics.csv` (agent_status), `losses.csv` (prediction_loss), `logs/`, `summary.json`.
"""
    (run_dir / "report.md").write_text(text)
