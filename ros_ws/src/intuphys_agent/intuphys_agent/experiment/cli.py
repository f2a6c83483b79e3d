"""`experiment`'s command line and its main loop: start the graph (supervisor), follow it (monitor),
stop it, write the run folder (outputs), then the offline fits."""
from __future__ import annotations

import argparse
import datetime
import json
import os
import pathlib
import signal
import sys
import time

import yaml

from intuphys_agent.core.actions import NAMES as ACTION_SETS
from intuphys_agent.core.config import MODES, ExperimentConfig
from intuphys_agent.core.presets import PRESETS
from intuphys_agent.nodes.parameters import read_sections
from intuphys_sim.plumbing import envs as environments

from .monitor import Monitor, TensorBoardLog, progress_line, wait_for_recording
from .outputs import report, write_outputs
from .supervisor import ROLES, Graph, node_params


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="experiment", description=__doc__.splitlines()[0])
    run = ExperimentConfig()  # the one default of each setting below (the stopping rule too)
    agent = run.agent
    ap.add_argument("--scene", default=agent.scene, help=f"scene name (intuphys_sim scenes) [{agent.scene}]")
    ap.add_argument("--actions", default=agent.action_set, choices=ACTION_SETS, help=f"action set [{agent.action_set}]")
    ap.add_argument("--mode", default=agent.mode, choices=MODES, help=f"[{agent.mode}]")
    ap.add_argument("--seed", type=int, default=agent.seed, help=f"[{agent.seed}]")
    ap.add_argument("--reset-jitter", type=float, default=0.0, metavar="M",
                    help="the simulator's reset_jitter: a new layout at each reset, each sphere moved by up to M "
                         "in x and y [m] (0: the paper's fixed layout) [0]")
    ap.add_argument("--max-interactions", type=int, default=run.max_interactions,
                    help=f"interaction cap [{run.max_interactions}, the paper's]")
    ap.add_argument("--no-stop-at-full-coverage", action="store_true",
                    help="run to the cap (the paper's protocol) instead of stopping at full coverage")
    ap.add_argument("--preset", default="none", choices=["none", *PRESETS],
                    help="none | paper: the paper's method (core/presets.py; the graph keeps the DQN's own "
                         "encoder) | rollouts: our opt-in options for long rollouts | transfer: ours for other "
                         "object counts (see --fit-offline); applied before --params [none]")
    ap.add_argument("--fit-offline", action="append", default=[], choices=["none", *PRESETS], metavar="PRESET",
                    help="after the run, fit a new predictor on its recording with train_offline's defaults and "
                         "this preset's predictor options (none: the default options; transfer: other object "
                         "counts; rollouts: long rollouts), so the exploration stays the default's: "
                         "<run>/predictor_offline_<PRESET>.pt; repeatable")
    ap.add_argument("--params", type=pathlib.Path,
                    help="extra ROS parameter file (/**/node: ros__parameters: ...; a bare `node:` key too)")
    ap.add_argument("--envs", type=int, default=1, metavar="E",
                    help="parallel environments: E simulators in namespaces /env0 .. /env{E-1}, one learner [1]")
    ap.add_argument("--role", default="all", choices=sorted(ROLES),
                    help="which nodes this host starts: all | learner (predictor, motivator, actor, recorder, "
                         "foxglove) | simulators (the E simulators); give both hosts the same --envs, "
                         "--no-record and --foxglove [all]")
    ap.add_argument("--runs-dir", type=pathlib.Path, default=pathlib.Path("runs"))
    ap.add_argument("--resume", type=pathlib.Path, metavar="RUN_DIR", help="continue a run from its checkpoints")
    ap.add_argument("--composed", action="store_true", help="all nodes in one process on one executor")
    ap.add_argument("--no-record", action="store_true", help="do not start the recorder")
    ap.add_argument("--record-wait", type=float, default=30.0, metavar="S",
                    help="at full coverage or the cap, wait up to S seconds for the recorder to confirm the run's "
                         "last messages before stopping the nodes (a lagging recorder would lose them) [30]")
    ap.add_argument("--timeout", type=float, default=0.0, help="wall-clock limit [s] (0: none)")
    ap.add_argument("--respawn", type=int, default=0, metavar="N",
                    help="restart a node that dies, up to N times per node, and go on [0: a death stops the run]")
    ap.add_argument("--quiet", action="store_true", help="no live progress line")
    ap.add_argument("--foxglove", action="store_true",
                    help="also start the foxglove node: the topics live at ws://127.0.0.1:8765")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.fit_offline and args.no_record:
        sys.exit("experiment: --fit-offline fits on the run's recording; it cannot with --no-record")
    if args.resume:
        run_dir = args.resume
        if not run_dir.is_dir() or not (run_dir / "params.yaml").is_file():
            sys.exit(f"experiment: --resume {run_dir}: no params.yaml there; is it a run folder?")
        saved = json.loads((run_dir / "args.json").read_text())
        for k in ("scene", "actions", "mode", "seed"):
            setattr(args, k, saved[k])
        args.envs = saved.get("envs", 1)  # the checkpoints' learners serve that many environments
        args.reset_jitter = saved.get("reset_jitter", 0.0)  # the run's world, as it was
        args.role = saved.get("role", "all")  # a run folder is one host's part of the graph
    else:
        from intuphys_sim.scenes import SceneError, load_scene

        try:  # fail here, in one line, rather than as a dead simulator process
            load_scene(args.scene)
        except SceneError as err:
            sys.exit(f"experiment: {err}")
        if args.max_interactions < 1:
            sys.exit(f"experiment: --max-interactions must be >= 1, got {args.max_interactions}")
        if args.record_wait < 0:
            sys.exit(f"experiment: --record-wait must be >= 0 seconds, got {args.record_wait}")
        if args.respawn < 0:
            sys.exit(f"experiment: --respawn must be >= 0, got {args.respawn}")
        if not 1 <= args.envs <= environments.MAX_ENVS:
            sys.exit(f"experiment: --envs must be in [1, {environments.MAX_ENVS}], got {args.envs}")
        if args.envs > 1 and args.composed:
            sys.exit("experiment: --envs > 1 runs each simulator as its own process; --composed cannot")
        if args.role != "all" and args.composed:
            sys.exit(f"experiment: --role {args.role} starts part of the graph; --composed starts all of it in one "
                     "process")
        if args.role == "simulators" and (args.fit_offline or args.foxglove):
            sys.exit("experiment: --role simulators starts only the simulators; --fit-offline and --foxglove "
                     "belong to the learner's host (--role learner)")
        if args.reset_jitter:  # the simulator's own check (range, and room in the scene), in one line here
            from intuphys_sim.world import World, WorldConfig

            try:
                World(load_scene(args.scene), WorldConfig(reset_jitter=args.reset_jitter)).close()
            except ValueError as err:
                sys.exit(f"experiment: --reset-jitter: {err}")
        stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
        run_dir = args.runs_dir / f"{args.scene}__{args.actions}__{args.seed}__{stamp}"
        run_dir.mkdir(parents=True, exist_ok=False)
        (run_dir / "args.json").write_text(json.dumps({k: str(v) if isinstance(v, pathlib.Path) else v
                                                       for k, v in vars(args).items()}, indent=2))
    session = len(list(run_dir.glob("recording*")))
    recording = run_dir / (f"recording_{session}" if session else "recording")
    params = node_params(args, run_dir, recording)
    params_file = run_dir / ("params.yaml" if not session else f"params_{session}.yaml")
    params_file.write_text(yaml.safe_dump(params, sort_keys=False))

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    # Ctrl-C must reach this loop as KeyboardInterrupt (not shut rclpy down under it), so the
    # runner can stop the nodes in order and still write the run folder.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    monitor = Monitor(args.envs)
    tensorboard = TensorBoardLog(run_dir / "tensorboard")
    print(f"experiment: {args.scene}, {args.actions} actions, {args.mode}, seed {args.seed}; "
          f"{'composed' if args.composed else 'separate processes'}; run folder {run_dir}", flush=True)
    record = not args.no_record and args.role != "simulators"  # the recorder is the learner's
    graph = Graph(run_dir, params_file, args.composed, record, args.envs, args.role)
    if args.role != "all":
        other = "simulators" if args.role == "learner" else "learner (predictor, motivator, actor)"
        print(f"experiment: role {args.role}: waiting for the {other} of another host, as long as it takes "
              f"(ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID', '0')}, ROS_DISCOVERY_SERVER "
              f"{os.environ.get('ROS_DISCOVERY_SERVER') or 'unset'})", flush=True)
    lost: list[dict] = []  # simulators the run went on without (--envs > 1)
    if args.foxglove:
        graph.start("foxglove", graph.exe("intuphys_agent", "foxglove"), None, None, params_file)
        fox = read_sections(params).get("foxglove", {})  # keyed /**/foxglove, or bare in a user's file
        print(f"Foxglove: ws://{fox.get('host', '127.0.0.1')}:{fox.get('port', 8765)}", flush=True)
    t_start = time.time()
    outcome = "stopped"
    record_check = None  # what wait_for_recording found (summary.json's "recording")

    signalled = []

    def on_signal(signum, frame):
        signalled.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    try:
        n0, t0 = None, None
        while True:
            monitor.spin(0.5)
            tensorboard.update(monitor)
            dead = graph.dead()
            gone = [(n, code) for n, code in dead if graph.restarts_of(n) >= args.respawn]
            # With several environments a simulator's death is one environment less, not the end,
            # while another simulator still runs.
            for n, code in list(gone):
                alive = [s for s in graph.simulators if s in graph.procs and s != n and graph.procs[s].poll() is None]
                if args.envs > 1 and n in graph.simulators and alive:
                    monitor.spin(0.1)
                    interactions = monitor.status[-1][1].interactions if monitor.status else 0
                    lost.append({"node": n, "exit_code": code, "seconds": round(time.time() - t_start, 1),
                                 "interactions": interactions})
                    graph.forget(n)
                    gone.remove((n, code))
                    dead.remove((n, code))
                    print(f"\nexperiment: {n} exited with {code}; going on with {len(alive)} environment(s)",
                          flush=True)
            if gone:
                outcome = (f"node died: {', '.join(f'{n} (exit {code})' for n, code in gone)}"
                           + (f" after {args.respawn} restart(s)" if args.respawn else "")
                           + f" (see {run_dir / 'logs'})")
                break
            for name, code in dead:
                monitor.spin(0.2)  # what the dead node sent last (a simulator's id_file keeps ids unique)
                n = monitor.status[-1][1].interactions if monitor.status else 0
                graph.restart(name, code, t_start, n)
                print(f"\nexperiment: {name} exited with {code}; restarted it "
                      f"({graph.restarts_of(name)} of {args.respawn})", flush=True)
            if monitor.status:
                t, s = monitor.status[-1]
                if n0 is None:
                    n0, t0 = s.interactions, t
                if not args.quiet:
                    print("\r" + progress_line(monitor.status[-1], t0, n0), end="", flush=True)
                if s.full_coverage_at and not args.no_stop_at_full_coverage:
                    outcome = "full coverage"
                    break
                if s.interactions >= args.max_interactions:
                    outcome = "interaction cap"
                    break
            if args.timeout and time.time() - t_start > args.timeout:
                outcome = f"wall-clock limit {args.timeout} s"
                break
        if record and outcome in ("full coverage", "interaction cap"):
            rec = "graph" if args.composed else "recorder"
            if graph.restarts_of(rec):
                # Its counts start again with each new file, and what came while none ran is not
                # in any: comparing them with the monitor's would wait for what cannot come.
                record_check = {"confirmed": None, "reason": "the recorder was restarted in this session"}
            else:
                try:
                    record_check = wait_for_recording(monitor, lambda: graph.procs[rec].poll() is None,
                                                      args.record_wait)
                except KeyboardInterrupt:  # Ctrl-C while waiting: stop now, the outcome stays
                    record_check = {"confirmed": False, "reason": "interrupted while waiting for the recorder"}
    except (KeyboardInterrupt, ExternalShutdownException):
        outcome = "interrupted"
    except Exception:
        # A KeyboardInterrupt raised inside rclpy's wait can surface as another error on its way
        # out; after a signal it is still the interruption that was asked for.
        if not signalled:
            raise
        outcome = "interrupted"
    finally:
        print(flush=True)
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the clean stop short
        graph.stop()
        if rclpy.ok():
            monitor.spin(0.2)
        tensorboard.update(monitor)
        tensorboard.close()
        summary = write_outputs(run_dir, args, monitor, time.time() - t_start, outcome, graph.restarts, lost,
                                record_check)
        monitor.node.destroy_node()
        rclpy.shutdown()
    done = "unknown" if summary["interactions"] is None else summary["interactions"]
    coverage = "unknown" if summary["action_coverage"] is None else f"{summary['action_coverage']:.1%}"
    print(f"experiment: {outcome}; {done} interactions, coverage {coverage}"
          + (f", full at {summary['full_coverage_at']} ({summary['ratio_to_K']:.2f} x K)"
             if summary["ratio_to_K"] else "")
          + (f"; {len(graph.restarts)} restart(s)" if graph.restarts else "")
          + f"\nreport: {run_dir / 'report.md'}")
    fits = fit_offline(run_dir, args, outcome)
    if fits:
        summary["offline_fits"] = fits
        (run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
        report(run_dir, summary)
    failed = [f for f in fits if f.get("error", "interrupted") != "interrupted"]  # Ctrl-C is asked for, not a failure
    return 0 if not outcome.startswith("node died") and not failed else 1


def fit_offline(run_dir: pathlib.Path, args, outcome: str) -> list[dict]:
    """--fit-offline: train_offline.fit_run for each preset asked for, after the run (its outputs are
    already written, so a failed or interrupted fit loses nothing of the run). One dict per preset:
    the checkpoint and its validation errors, or why there is none."""
    if not getattr(args, "fit_offline", None):
        return []

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    # The stop ignored a second Ctrl-C; a fit can take minutes, and Ctrl-C (or SIGTERM) must end it.
    old = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _fit_each(run_dir, args, outcome)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _fit_each(run_dir: pathlib.Path, args, outcome: str) -> list[dict]:
    from intuphys_agent import offline
    from intuphys_agent.recording import McapError

    fits = []
    for name in dict.fromkeys(args.fit_offline):
        if outcome == "interrupted" or any(f.get("error") == "interrupted" for f in fits):
            fits.append({"preset": name, "skipped": "interrupted (Ctrl-C); fit it later with train_offline "
                                                    f"--bag {run_dir} --preset {name}"})
            continue
        print(f"experiment: fitting a predictor offline on the recording, --preset {name}", flush=True)
        try:
            r = offline.fit_run(run_dir, name, args.seed, progress=not args.quiet)
        except KeyboardInterrupt:
            fits.append({"preset": name, "error": "interrupted"})
            continue
        except (McapError, offline.OfflineDataError) as err:
            print(f"experiment: --fit-offline {name}: {err}", file=sys.stderr, flush=True)
            fits.append({"preset": name, "error": str(err)})
            continue
        fits.append({"preset": name, "checkpoint": r["out"], **offline.fit_summary(r),
                     "seconds": round(r["seconds"], 1)})
    return fits


if __name__ == "__main__":
    sys.exit(main())
