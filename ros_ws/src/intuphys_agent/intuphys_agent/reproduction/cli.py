"""The command line: run a profile's sweep on an executor, the graph check, and render the report.

    python scripts/reproduce.py [--quick | --tiny | --render DIR] [--out DIR] [--workers N]
                                [--ray-address ADDR] [--no-graph]
    python -m intuphys_agent.reproduction ...   (the same)
"""
from __future__ import annotations

import argparse
import datetime
import json
import pathlib
import sys
import time

from . import __doc__ as PACKAGE_DOC
from .executor import RAY_ADDRESS_FORMS, ExecutorError, make_executor
from .jobs import expected_seconds, graph_check, job_seconds, jobs_of
from .provenance import ROOT, git_info, jsonable, machine
from .report import TABLE1_COLUMNS, markdown_table, render, table1_rows
from .study import ABLATIONS, LOOP_KINDS, NS_KINDS, PAPER_NS, PAPER_PRED, PAPER_SOURCE, PAPER_TABLE1, PROFILES, \
    paper_overrides


def _settings(prof: dict) -> dict:
    def keyed(v):
        return {f"{s}/{a}": x for (s, a), x in v.items()} if isinstance(v, dict) else v
    return {k: keyed(v) for k, v in prof.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="reproduce.py", description=PACKAGE_DOC,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="the quick profile (minutes)")
    g.add_argument("--tiny", action="store_true", help="the test profile (under a minute, numbers meaningless)")
    g.add_argument("--render", type=pathlib.Path, metavar="DIR",
                   help="rerun no experiment: re-aggregate DIR/results.json and rewrite DIR's report and figures")
    ap.add_argument("--out", type=pathlib.Path, help="output folder [reports/<date>]")
    ap.add_argument("--workers", type=int, help="parallel processes of the local pool [2]")
    ap.add_argument("--ray-address", metavar="ADDR",
                    help="run the independent runs as tasks of this Ray cluster [$RAY_ADDRESS; unset: the local "
                         f"process pool]: the {RAY_ADDRESS_FORMS}")
    ap.add_argument("--no-graph", action="store_true", help="skip the real ROS graph check")
    args = ap.parse_args(argv)
    if args.render:
        results = json.loads((args.render / "results.json").read_text())
        render(results, args.render)
        print(f"reproduce: rendered {args.render / 'REPORT.md'} from its results.json", flush=True)
        return 0
    name = "tiny" if args.tiny else "quick" if args.quick else "full"
    prof = dict(PROFILES[name])
    if args.workers:
        prof["workers"] = args.workers
    if args.no_graph:
        prof["graph"] = 0
    try:  # before anything is written: a bad address fails here, in one line
        executor = make_executor(args.ray_address, prof["workers"])
    except ExecutorError as err:
        print(f"reproduce: {err}", file=sys.stderr, flush=True)
        return 2
    try:
        return _sweep(name, prof, executor, args, argv)
    finally:
        executor.close()


def _sweep(name: str, prof: dict, executor, args, argv) -> int:
    started = datetime.datetime.now()
    out = args.out or ROOT / "reports" / started.strftime("%Y-%m-%d")
    out.mkdir(parents=True, exist_ok=True)
    jobs = jobs_of(prof)
    git_start = git_info()  # the workers import the core now: this is the code the tables ran
    est = expected_seconds(prof, jobs, executor.parallelism)
    print(f"reproduce: {name} profile, {len(jobs)} jobs on {executor.describe()}; expected run time about "
          f"{est / 60:.0f} min on a 2-vCPU machine (profile budget ~{prof['expected_min']} min); output {out}",
          flush=True)
    t0 = time.perf_counter()
    # Longest first, so the workers finish together.
    order = sorted(jobs, key=lambda j: -job_seconds(j))
    runs = []
    # Each run as it ends: a run that breaks the pipeline later loses nothing already computed.
    partial = open(out / "runs.partial.jsonl", "w")
    for r in executor.run(order):
        runs.append(r)
        partial.write(json.dumps(r, default=jsonable) + "\n")
        partial.flush()
        if r["kind"] in LOOP_KINDS or "error" in r:
            what = r.get("error") or (f"{r['stopped']} at {r['interactions']} interactions, coverage "
                                      f"{r['coverage']:.3f}, {r['seconds']:.0f} s")
            print(f"  [{time.perf_counter() - t0:6.0f} s] {r['kind']} {r['scene']}/{r['actions']} "
                  f"seed {r['seed']}: {what}", flush=True)
    partial.close()
    runs.sort(key=lambda r: (r["kind"], r["scene"], r["actions"], r["seed"], r.get("mode", "")))
    ns_runs = [r for r in runs if r["kind"] == "nonstationary"]
    table_runs = [r for r in runs if r["kind"] != "nonstationary"]
    results = {"profile": name, "command": " ".join(["scripts/reproduce.py", *(argv if argv is not None
                                                                               else sys.argv[1:])]),
               "started": started.isoformat(timespec="seconds"), "machine": machine(), "git": git_start,
               "git_end": git_info(), "settings": _settings(prof),
               "variants": {"paper_preset": paper_overrides(), "paper_preset_graph": paper_overrides(graph=True),
                            "ablations": {k: {"label": v[0], "overrides": v[1]} for k, v in ABLATIONS.items()},
                            "ns": {k: {"label": v[0], "overrides": v[1]} for k, v in NS_KINDS.items()}},
               "paper": {"source": PAPER_SOURCE, "table1": {f"{s}/{a}": v for (s, a), v in PAPER_TABLE1.items()},
                         "prediction_error": PAPER_PRED, "nonstationary": PAPER_NS},
               "runs": table_runs}
    if executor.info():  # only where the runs went elsewhere than the local pool (each Ray run names its host)
        results["executor"] = executor.info()
    if ns_runs:
        r = ns_runs[0]
        results["nonstationary"] = {"scene": r["scene"], "seed": r["seed"], "interactions": r.get("interactions"),
                                    "seconds": r.get("seconds"), "config": r.get("config"),
                                    **({"rollout": r["rollout"]} if "rollout" in r else {"error": r.get("error")})}
    if prof["graph"]:
        print("  graph check: the real ROS graph and train_offline", flush=True)
        results["graph"] = graph_check(prof["graph"], out, prof["offline_epochs"])
    results["finished"] = datetime.datetime.now().isoformat(timespec="seconds")
    results["wall_s"] = time.perf_counter() - t0
    (out / "results.json").write_text(json.dumps(results, indent=1, default=jsonable))  # raw, before rendering
    (out / "runs.partial.jsonl").unlink()
    render(results, out)
    print(f"reproduce: done in {results['wall_s'] / 60:.1f} min; report {out / 'REPORT.md'}", flush=True)
    print(markdown_table(TABLE1_COLUMNS, table1_rows(results)), flush=True)
    return 0
