"""Aggregation: the per-run results of a sweep into the summaries every table reads (results.json's
`table1`, `ns_coverage` and `prediction_error`)."""
from __future__ import annotations

import numpy as np

from .study import CONFIGS, NS_ALL, PAPER_KIND, PAPER_TABLE1, SCENES, TABLE_KINDS, K_of


def summarize(runs: list[dict], K: int) -> dict:
    """Interactions to full coverage over the runs that reached it (mean +- sample sd), and, on the
    paper's metric, where each run that did not reach it stopped. Aggregates of the failures are
    over the failed seeds only."""
    ok = sorted((r for r in runs if "error" not in r), key=lambda r: r["seed"])
    reached = [r["full_at"] for r in ok if r["full_at"] is not None]
    failed = [r for r in ok if r["full_at"] is None]
    s = {"seeds": [r["seed"] for r in ok], "n": len(ok), "reached": len(reached), "full_at": reached,
         "coverage": [r["coverage"] for r in ok], "triple_fraction": [r["triple_fraction"] for r in ok],
         "stopped_at": [r["interactions"] for r in ok], "stopped": [r["stopped"] for r in ok],
         "failed": [{"seed": r["seed"], "interactions": r["interactions"], "coverage": r["coverage"],
                     "triple_fraction": r["triple_fraction"], "stopped": r["stopped"]} for r in failed],
         "errors": [r["error"] for r in runs if "error" in r]}
    s["mean"] = float(np.mean(reached)) if reached else None
    s["sd"] = float(np.std(reached, ddof=1)) if len(reached) > 1 else (0.0 if reached else None)
    s["ratio"] = s["mean"] / K if reached else None
    s["coverage_mean"] = float(np.mean(s["coverage"])) if ok else None
    s["coverage_sd"] = float(np.std(s["coverage"], ddof=1)) if len(ok) > 1 else (0.0 if ok else None)
    s["triples_mean"] = float(np.mean(s["triple_fraction"])) if ok else None
    s["failed_coverage_mean"] = float(np.mean([f["coverage"] for f in s["failed"]])) if failed else None
    s["failed_triples_mean"] = float(np.mean([f["triple_fraction"] for f in s["failed"]])) if failed else None
    return s



def aggregate(results: dict) -> None:
    runs = results["runs"]
    table = {}
    for key in CONFIGS:
        K = K_of(*key)
        sel = lambda kind: [r for r in runs if r.get("kind") == kind and (r["scene"], r["actions"]) == key]  # noqa: E731
        table[f"{key[0]}/{key[1]}"] = {"K": K, "paper": PAPER_TABLE1[key],
                                       **{kind: summarize(sel(kind), K)
                                          for kind in TABLE_KINDS}}
    results["table1"] = table
    results["ns_coverage"] = {kind: summarize([r for r in runs if r.get("kind") == kind], K_of("three_objects", "9"))
                              for kind in NS_ALL}
    results["prediction_error"] = prediction_error(runs, "agent")
    results["prediction_error_paper"] = prediction_error(runs, PAPER_KIND)


def prediction_error(runs: list[dict], kind: str) -> dict:
    """The 1-frame errors against the number of focus objects of the 27-action predictors of `kind`, per scene:
    the mean over predictors (and its sd) of each error."""
    pe = {}
    for scene in SCENES:
        mine = [r for r in runs if r.get("kind") == kind and r["scene"] == scene and r["actions"] == "27"
                and "generalization" in r]
        if not mine:
            continue
        gens = [r["generalization"] for r in mine]
        ks = [g["k"] for g in gens[0]]
        arr = lambda name: np.array([[g[i][name] for i in range(len(ks))] for g in gens])  # noqa: E731
        pe[scene] = {"k": ks, "n_predictors": len(gens), "seeds": [r["seed"] for r in mine],
                     "interactions": [r["interactions"] for r in mine]}
        for name in ("pos_err_m", "vel_err_ms", "pos_err_pushed_m", "vel_err_pushed_ms"):
            pe[scene][name] = arr(name).mean(0).tolist()
        pe[scene]["pos_err_sd_m"] = arr("pos_err_m").std(0).tolist()
        pe[scene]["vel_err_sd_ms"] = arr("vel_err_ms").std(0).tolist()
    return pe
