"""The command line: run a profile's sweep on an executor, the graph check, and render the report.

    python scripts/reproduce.py [--quick | --tiny | --render DIR | --resume DIR] [--out DIR] [--workers N]
                                [--ray-address ADDR] [--no-graph]
    python -m intuphys_agent.reproduction ...   (the same)

A sweep writes DIR/sweep.json (what it is: profile, machine, the commit of each part) first and appends
every finished run to DIR/runs.partial.jsonl, in the order of jobs.PRIORITY. `--resume DIR` goes on where
a sweep stopped (killed, or the session ended): the runs already in the partial file are kept (a line a
kill cut short is dropped, a run that ended in an error is run again), the rest run as a new part. Every
part's wall time is recorded; the report gives their sum and each part. `--render DIR` on a folder whose
sweep has not finished renders what is in it so far, marked partial, with the runs still missing.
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
from .jobs import expected_seconds, graph_check, job_key, job_seconds, jobs_of
from .provenance import ROOT, cpu_model, git_info, jsonable, machine
from .report import TABLE1_COLUMNS, markdown_table, render, table1_rows
from .study import (
    ABLATIONS,
    LOOP_KINDS,
    NS_ALL,
    NS_ROLLOUT_KINDS,
    PAPER_NS,
    PAPER_PRED,
    PAPER_SOURCE,
    PAPER_TABLE1,
    PROFILES,
    SILENCES,
    U_KINDS,
    paper_overrides,
    silence_overrides,
    u_overrides,
)


def _settings(prof: dict) -> dict:
    def keyed(v):
        return {f"{s}/{a}": x for (s, a), x in v.items()} if isinstance(v, dict) else v
    return {k: keyed(v) for k, v in prof.items()}


def _variants() -> dict:
    return {"paper_preset": paper_overrides(), "paper_preset_graph": paper_overrides(graph=True),
            "ablations": {k: {"label": v[0], "overrides": v[1]} for k, v in ABLATIONS.items()},
            "u": {k: {"label": v[0], "U": v[1], "overrides": u_overrides(k)} for k, v in U_KINDS.items()},
            "silences": {k: {"label": v[0], "overrides": {f"{n} objects": silence_overrides(k, n) for n in (3, 6, 8)}}
                         for k, v in SILENCES.items()},
            "ns": {k: {"label": v[0], "overrides": v[1]} for k, v in NS_ALL.items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="reproduce.py", description=PACKAGE_DOC,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="the quick profile (minutes)")
    g.add_argument("--tiny", action="store_true", help="the test profile (under a minute, numbers meaningless)")
    g.add_argument("--render", type=pathlib.Path, metavar="DIR",
                   help="rerun no experiment: re-aggregate DIR/results.json (or, for a sweep not finished, "
                        "DIR/sweep.json and DIR/runs.partial.jsonl) and rewrite DIR's report and figures")
    g.add_argument("--resume", type=pathlib.Path, metavar="DIR",
                   help="go on with the sweep in DIR (its sweep.json and runs.partial.jsonl): run what is missing")
    ap.add_argument("--out", type=pathlib.Path, help="output folder [reports/<date>]")
    ap.add_argument("--workers", type=int, help="parallel processes of the local pool [2]")
    ap.add_argument("--ray-address", metavar="ADDR",
                    help="run the independent runs as tasks of this Ray cluster [$RAY_ADDRESS; unset: the local "
                         f"process pool]: the {RAY_ADDRESS_FORMS}")
    ap.add_argument("--no-graph", action="store_true", help="skip the real ROS graph check")
    args = ap.parse_args(argv)
    if args.render:
        if (args.render / "results.json").is_file():
            results = json.loads((args.render / "results.json").read_text())
            what = "its results.json"
        else:
            results = partial_results(args.render)
            what = f"its partial sweep ({results['partial']['done']} of {results['partial']['jobs']} runs)"
        render(results, args.render)
        print(f"reproduce: rendered {args.render / 'REPORT.md'} from {what}", flush=True)
        return 0
    if args.resume:
        if not (args.resume / "runs.partial.jsonl").is_file():
            print(f"reproduce: {args.resume} holds no sweep to go on with (no runs.partial.jsonl"
                  f"{'; its results.json is a finished one' if (args.resume / 'results.json').is_file() else ''})",
                  file=sys.stderr, flush=True)
            return 2
        header = json.loads((args.resume / "sweep.json").read_text())
        name = header["profile"]
        if cpu_model() != header["machine"]["cpu"]:  # coverage counts depend on the CPU model
            print(f"reproduce: {args.resume} was run on {header['machine']['cpu']}, this is {cpu_model()}: "
                  "start a new sweep instead", file=sys.stderr, flush=True)
            return 2
    else:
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


def _read_partial(path: pathlib.Path) -> list[dict]:
    """The runs of a partial file; a last line cut short by a kill is dropped."""
    runs = []
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                runs.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return runs


def _command(argv) -> str:
    return " ".join(["scripts/reproduce.py", *(argv if argv is not None else sys.argv[1:])])


def _sweep(name: str, prof: dict, executor, args, argv) -> int:
    started = datetime.datetime.now()
    out = args.resume or args.out or ROOT / "reports" / started.strftime("%Y-%m-%d")
    out.mkdir(parents=True, exist_ok=True)
    jobs = jobs_of(prof)
    git_start = git_info()  # the workers import the core now: this is the code the tables ran
    part = {"started": started.isoformat(timespec="seconds"), "command": _command(argv), "git": git_start,
            "workers": prof["workers"], "executor": executor.describe()}
    if args.resume:
        header = json.loads((out / "sweep.json").read_text())
        kept = [r for r in _read_partial(out / "runs.partial.jsonl") if "error" not in r]
        retried = [r for r in _read_partial(out / "runs.partial.jsonl") if "error" in r]
        header.setdefault("retried_errors", []).extend(
            {k: r.get(k) for k in ("kind", "scene", "actions", "seed", "error", "part")} for r in retried)
    else:
        header = {"profile": name, "command": _command(argv), "started": part["started"], "machine": machine(),
                  "git": git_start, "parts": []}
        kept = []
    header["settings"] = _settings(prof)  # the profile of the latest part (its job list)
    header["variants"] = _variants()
    header["parts"].append(part)
    index = len(header["parts"]) - 1
    _write_json(out / "sweep.json", header)
    done = {job_key(r) for r in kept}
    todo = [j for j in jobs if job_key(j) not in done]
    est = expected_seconds(prof, todo, executor.parallelism)
    print(f"reproduce: {name} profile, part {index + 1}: {len(todo)} of {len(jobs)} jobs to run on "
          f"{executor.describe()}; expected run time about {est / 60:.0f} min with each worker on a core of its own "
          f"(profile budget ~{prof['expected_min']} min); output {out}", flush=True)
    t0 = time.perf_counter()
    # By priority (jobs.PRIORITY), longest first within one, so the workers finish a priority together.
    order = sorted(todo, key=lambda j: (j.get("priority", 9), -job_seconds(j)))
    # Each run as it ends: a run that breaks the pipeline later loses nothing already computed; the kept
    # runs are written again first (the errors to rerun dropped), so the file is always the sweep so far.
    tmp = out / "runs.partial.jsonl.tmp"
    tmp.write_text("".join(json.dumps(r, default=jsonable) + "\n" for r in kept))
    tmp.replace(out / "runs.partial.jsonl")
    runs = list(kept)
    with open(out / "runs.partial.jsonl", "a") as partial:
        for r in executor.run(order):
            r["part"], r["ended"] = index, datetime.datetime.now().isoformat(timespec="seconds")
            runs.append(r)
            partial.write(json.dumps(r, default=jsonable) + "\n")
            partial.flush()
            if r["kind"] in LOOP_KINDS or "error" in r:
                what = r.get("error") or (f"{r['stopped']} at {r['interactions']} interactions, coverage "
                                          f"{r['coverage']:.3f}, {r['seconds']:.0f} s")
                print(f"  [{time.perf_counter() - t0:6.0f} s] {r['kind']} {r['scene']}/{r['actions']} "
                      f"seed {r['seed']}: {what}", flush=True)
    graph = None
    if prof["graph"]:
        graph_file = out / "graph_check.json"
        if graph_file.is_file():
            graph = json.loads(graph_file.read_text())
        else:
            print("  graph check: the real ROS graph and train_offline", flush=True)
            graph = graph_check(prof["graph"], out, prof["offline_epochs"])
            _write_json(graph_file, graph)
    part["finished"] = datetime.datetime.now().isoformat(timespec="seconds")
    part["wall_s"] = time.perf_counter() - t0
    part["git_end"] = git_info()
    _write_json(out / "sweep.json", header)
    results = _assemble(header, runs, executor.info())
    if graph is not None:
        results["graph"] = graph
    (out / "results.json").write_text(json.dumps(results, indent=1, default=jsonable))  # raw, before rendering
    (out / "runs.partial.jsonl").unlink()
    (out / "graph_check.json").unlink(missing_ok=True)
    (out / "results.partial.json").unlink(missing_ok=True)  # a --render of the sweep before it finished
    render(results, out)
    print(f"reproduce: done in {results['wall_s'] / 60:.1f} min; report {out / 'REPORT.md'}", flush=True)
    print(markdown_table(TABLE1_COLUMNS, table1_rows(results)), flush=True)
    return 0


def _write_json(path: pathlib.Path, data: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, default=jsonable))
    tmp.replace(path)


def _assemble(header: dict, runs: list[dict], executor_info=None) -> dict:
    """results.json's dict from a sweep's header and its runs (the finished sweep or a partial one)."""
    runs = sorted(runs, key=lambda r: (r["kind"], r["scene"], r["actions"], r["seed"], r.get("mode", "")))
    parts = header["parts"]
    for i, p in enumerate(parts):  # a part killed (or still running): its runs, its wall time to its last run
        mine = [r for r in runs if r.get("part") == i]
        p.setdefault("runs", len(mine))
        if "wall_s" not in p:
            ends = [datetime.datetime.fromisoformat(r["ended"]) for r in mine if "ended" in r]
            p["wall_s_so_far"] = ((max(ends) - datetime.datetime.fromisoformat(p["started"])).total_seconds()
                                  if ends else 0.0)
    results = {"profile": header["profile"], "command": header["command"], "started": header["started"],
               "machine": header["machine"], "git": header["git"],
               "git_end": parts[-1].get("git_end") or git_info(), "settings": header["settings"],
               "variants": header["variants"],
               "paper": {"source": PAPER_SOURCE, "table1": {f"{s}/{a}": v for (s, a), v in PAPER_TABLE1.items()},
                         "prediction_error": PAPER_PRED, "nonstationary": PAPER_NS},
               "runs": [r for r in runs if r["kind"] not in NS_ROLLOUT_KINDS],
               "parts": parts, "retried_errors": header.get("retried_errors", []),
               "finished": parts[-1].get("finished") or datetime.datetime.now().isoformat(timespec="seconds"),
               "wall_s": sum(p.get("wall_s", p.get("wall_s_so_far", 0.0)) for p in parts),
               "cpu_s": sum(r.get("cpu_s", 0.0) for r in runs)}
    if executor_info:  # only where the runs went elsewhere than the local pool (each Ray run names its host)
        results["executor"] = executor_info
    for kind, key in (("nonstationary", "nonstationary"), ("nonstationary_paper", "nonstationary_paper")):
        mine = [r for r in runs if r["kind"] == kind]
        if mine:
            r = mine[0]
            results[key] = {"scene": r["scene"], "seed": r["seed"], "interactions": r.get("interactions"),
                            "seconds": r.get("seconds"), "config": r.get("config"),
                            **({"rollout": r["rollout"]} if "rollout" in r else {"error": r.get("error")})}
    return results


def partial_results(out: pathlib.Path) -> dict:
    """A sweep not finished, as results: what runs.partial.jsonl holds, and which runs of the latest part's
    profile are still missing (results['partial'])."""
    header = json.loads((out / "sweep.json").read_text())
    runs = [r for r in _read_partial(out / "runs.partial.jsonl")]
    prof = dict(PROFILES[header["profile"]])
    done = {job_key(r) for r in runs if "error" not in r}
    missing = [j for j in jobs_of(prof) if job_key(j) not in done]
    results = _assemble(header, runs)
    results["partial"] = {"done": len(done), "jobs": len(done) + len(missing),
                          "missing": [list(job_key(j)) for j in sorted(missing, key=lambda j: j.get("priority", 9))]}
    if (out / "graph_check.json").is_file():
        results["graph"] = json.loads((out / "graph_check.json").read_text())
    return results
