#!/usr/bin/env python3
"""Does what the predictor learns transfer? The generalization benchmark of issue 10.

    . scripts/env.sh && python benchmarks/bench_transfer.py            # full setting (~25 min, 2 workers)
    python benchmarks/bench_transfer.py --quick                        # a few minutes
    python benchmarks/bench_transfer.py --tiny --out /tmp/t.json       # seconds (tests; numbers meaningless)

The command line of intuphys_agent.evaluation.transfer (what is trained, on which sets, how it is evaluated:
its docstring) and transfer_results (the medians, targets and tables). Predictors are trained by the agent in
the no-ROS loop for fixed interaction budgets and evaluated on sets pybullet generates, never drawn from any
training buffer: forces on the scene file's layout, new layouts, other object counts, the non-stationary
rollouts, beside reference models; the exploration policy (the agent's curiosity, uniform random, the count
sweep) is the variable.

Figures: the pushed sphere and all spheres, position [mm] and velocity [m/s] errors, absolute and relative to
the true motion (sum of errors / sum of true changes), median and spread (min..max) over seeds. Everything,
with each trained predictor's configuration, the machine and the git commit, goes to the JSON (--out).
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys

from intuphys_agent.core.config import parse_overrides
from intuphys_agent.evaluation.transfer import PROFILES, SELECTORS, run
from intuphys_agent.evaluation.transfer_results import compact, report
from intuphys_agent.reproduction.provenance import jsonable

ROOT = pathlib.Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="the quick setting (a few minutes)")
    g.add_argument("--tiny", action="store_true", help="the test setting (seconds, in this process)")
    ap.add_argument("--out", type=pathlib.Path, help="JSON artefact [docs/bench/transfer.json; --quick/--tiny: "
                                                      "/tmp/bench_transfer_<setting>.json]")
    ap.add_argument("--workers", type=int, help="worker processes (0: in this process) [2]")
    ap.add_argument("--seeds", type=int, nargs="+", help="seeds of the 3-object runs")
    ap.add_argument("--budgets", type=int, nargs="+", help="interaction budgets of the 3-object runs")
    ap.add_argument("--ns-budgets", type=int, nargs="+", help="interaction budgets of the non-stationary runs")
    ap.add_argument("--ns-seeds", type=int, nargs="+", help="seeds of the non-stationary runs")
    ap.add_argument("--count-seeds", type=int, nargs="+", help="seeds of the 6- and 8-object runs")
    ap.add_argument("--selectors", nargs="+", choices=SELECTORS, help="exploration policies of the 3-object runs "
                                                                      "[agent random sweep]")
    ap.add_argument("--ns-selectors", nargs="+", choices=SELECTORS, help="exploration policies of the "
                                                                         "non-stationary runs [agent]")
    ap.add_argument("--action-sets", nargs="+", choices=("75",), help="also train the 3-object agent with these "
                                                                      "action sets (its seeds and budgets) [none]")
    ap.add_argument("--action-set-selectors", nargs="+", choices=SELECTORS, help="exploration policies of the "
                                                                               "--action-sets runs [agent]")
    ap.add_argument("--skip", nargs="+", choices=("counts", "ns", "three"), default=[],
                    help="leave out the 6/8-object runs ('counts'), the non-stationary runs ('ns') or the 3-object "
                         "stationary runs ('three': no targets but the rollouts')")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a core config override for every trained predictor (dotted key, YAML value), e.g. "
                         "predictor.hidden=256; repeatable")
    ap.add_argument("--offline-set", action="append", metavar="predictor.KEY=VALUE",
                    help="evaluate, at each budget, a new predictor with these options trained offline "
                         "(train_offline's defaults) on the run's transitions, instead of the run's own (which "
                         "still drives its rewards, so the exploration is the run's); repeatable; "
                         "'--offline-set none': offline with no option changed")
    ap.add_argument("--reset-jitter", type=float, default=0.0, metavar="M",
                    help="train in a world that draws a new layout at each reset, each sphere moved by up to M in "
                         "x and y [m] (WorldConfig.reset_jitter; issue 10's richer experience) [0: the scene's]")
    ap.add_argument("--render", type=pathlib.Path, metavar="JSON",
                    help="run nothing: print the tables of a JSON artefact this script wrote")
    args = ap.parse_args(argv)
    if args.render:
        r = json.loads(args.render.read_text())
        print(report(r))
        print(compact(r))
        return 0
    name = "tiny" if args.tiny else "quick" if args.quick else "full"
    prof = json.loads(json.dumps(PROFILES[name]))
    if args.workers is not None:
        prof["workers"] = args.workers
    if args.seeds:
        prof["seeds"] = args.seeds
    if args.budgets:
        prof["budgets"], prof["agent_budgets"] = args.budgets, []
    if args.selectors:
        prof["selectors"] = args.selectors
    if args.ns_budgets:
        prof["ns_budgets"] = args.ns_budgets
    if args.ns_seeds:
        prof["ns_seeds"] = args.ns_seeds
    if args.ns_selectors:
        prof["ns_selectors"] = args.ns_selectors
    if args.action_sets:
        prof["action_sets"] = args.action_sets
    if args.action_set_selectors:
        if not args.action_sets:
            ap.error("--action-set-selectors needs --action-sets (the action sets those policies train with)")
        prof["action_set_selectors"] = args.action_set_selectors
    if args.count_seeds:
        prof["count_seeds"] = args.count_seeds
    if "counts" in args.skip:
        prof["count_seeds"] = []
    if "ns" in args.skip:
        prof["ns_seeds"] = []
    if "three" in args.skip:  # the 3-object stationary runs (agent, other selectors, other action sets)
        prof["seeds"] = []
    if args.offline_set:
        from intuphys_agent.offline import predictor_overrides

        try:
            prof["offline"] = predictor_overrides([kv for kv in args.offline_set if kv != "none"])
        except ValueError as err:
            ap.error(str(err))
    if args.reset_jitter:
        from intuphys_sim.world import WorldConfig

        try:
            WorldConfig(reset_jitter=args.reset_jitter).validate()
        except ValueError as err:
            ap.error(str(err))
        prof["reset_jitter"] = args.reset_jitter
    if args.set:
        try:
            prof["overrides"].update(parse_overrides(args.set))
        except ValueError as err:
            ap.error(str(err))
    out = args.out or (ROOT / "docs" / "bench" / "transfer.json" if name == "full"
                       else pathlib.Path(f"/tmp/bench_transfer_{name}.json"))
    results = run(prof, name, " ".join(["benchmarks/bench_transfer.py", *(argv if argv is not None else sys.argv[1:])]),
                  log=lambda line: print(line, flush=True))
    runs = results["runs"]
    print(report(results), flush=True)
    print(f"bench_transfer: done in {results['wall_s'] / 60:.1f} min ({len(runs)} runs, "
          f"{sum('error' in r for r in runs)} failed); wrote {out}", flush=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1, default=jsonable))
    return 1 if any("error" in r for r in runs) else 0


if __name__ == "__main__":
    sys.exit(main())
