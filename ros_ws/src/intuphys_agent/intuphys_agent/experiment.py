"""The one-command experiment: the node graph as separate processes, live progress, a run folder.

    make run ARGS="--scene six_objects --actions 75 --seed 3"
    ros2 run intuphys_agent experiment --scene three_objects --max-interactions 2000
    ros2 run intuphys_agent experiment --resume runs/three_objects__27__0__20261214-210000

It starts what `launch/intuphys.launch.py` starts (simulator, predictor,
motivator, actor, recorder), each its own process, or all of them in one process
on one executor with `--composed`; shows interactions, coverage, loss and
interactions per second; stops every process at full coverage, at the cap, on
Ctrl-C or when a node dies (with `--respawn N` it restarts a dead node instead, up
to N times per node, and goes on); and writes `runs/<scene>__<actions>__<seed>__<time>/`:
params.yaml (the ROS parameters used), checkpoints/, the rosbag2/MCAP recording,
metrics.csv, coverage.png, loss.png, report.md and tensorboard/ (`tensorboard --logdir runs`).
With `--foxglove` the foxglove node serves every topic live (the runner prints its address).

With `--role learner` it starts only the predictor, motivator, actor and recorder (and the foxglove
node), with `--role simulators` only the E simulators: one host each, found through a Fast DDS
Discovery Server (README, several hosts). Each side waits for the other as long as it takes, and
both runners follow the run and stop at full coverage or the cap alike.

With `--envs E` (E > 1) it starts E simulators, each its own process in namespace
/env0 .. /env{E-1} (intuphys_sim.envs), for one actor, predictor and motivator; only
env0's simulator publishes /clock. A simulator that dies then does not stop the run:
the actor goes on with the others (a death is in summary.json's environments_lost),
and only when every simulator is dead does the run stop. With --respawn a dead one is
restarted instead, continuing its own interaction ids.
"""
from __future__ import annotations

import argparse
import csv
import ctypes
import datetime
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import yaml

from intuphys_sim import envs as environments

from .core.config import ExperimentConfig
from .core.presets import PRESETS
from .ros_params import preset_params, read_sections, section_key

RECORDER_STATUS = "intuphys: /recorder"  # the recorder's DiagnosticStatus name (intuphys_sim.health)
RESET_SEED_STRIDE = 1000  # environment k of seed s draws its reset layouts from seed s + 1000 k
NODES = [("intuphys_agent", "recorder"), ("intuphys_sim", "simulator"), ("intuphys_agent", "predictor"),
         ("intuphys_agent", "motivator"), ("intuphys_agent", "actor")]
ROLES = {"all": {name for _, name in NODES}, "learner": {"recorder", "predictor", "motivator", "actor"},
         "simulators": {"simulator"}}


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="experiment", description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="three_objects", help="scene name (intuphys_sim scenes) [three_objects]")
    ap.add_argument("--actions", default="27", choices=["27", "75", "9"], help="action set [27]")
    ap.add_argument("--mode", default="stationary", choices=["stationary", "non_stationary"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reset-jitter", type=float, default=0.0, metavar="M",
                    help="the simulator's reset_jitter: a new layout at each reset, each sphere moved by up to M "
                         "in x and y [m] (0: the paper's fixed layout) [0]")
    stop = ExperimentConfig()  # the one stopping default of every entry point
    ap.add_argument("--max-interactions", type=int, default=stop.max_interactions,
                    help=f"interaction cap [{stop.max_interactions}, the paper's]")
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


def node_params(args, run_dir: pathlib.Path, recording: pathlib.Path) -> dict:
    """The ROS parameter file of a run, one section per node (what the launch file passes)."""
    ckpt = str(run_dir / "checkpoints")
    agent = {"seed": args.seed, "checkpoint_dir": ckpt}
    # Readers on every topic: the recorder and (--foxglove) the foxglove node. A gate opens on a count of
    # readers, whichever they are, so every reader the run starts must be in it: with the foxglove node
    # left out, it and the recorder opened agent_status before this runner's monitor had matched it.
    everywhere = int(not getattr(args, "no_record", False)) + int(bool(getattr(args, "foxglove", False)))
    # With the graph split over two hosts, each runner's monitor reads transition: the simulators' side
    # counts the learner's runner and its own (intuphys_sim.readers waits for every reader it counts).
    monitors = 2 if getattr(args, "role", "all") == "simulators" else 1
    params = {
        # The id file: a simulator restarted (--respawn) or resumed (--resume) continues after every id
        # its predecessor may have sent, even one that reached the recorder but not this runner.
        # transition_readers: the predictor, the motivator, this runner's monitor and the recorder. A
        # (re)started simulator takes commands only once all have matched its new publisher, so none
        # misses its first transitions.
        "simulator": {"scene": args.scene, "mode": args.mode, "id_file": str(run_dir / "state" / "simulator.id"),
                      "transition_readers": 2 + monitors + everywhere},
        # The same for every stream topic (intuphys_sim.readers): prediction_loss is read by the
        # motivator, the monitor and the recorder; intrinsic_reward by the actor and the recorder;
        # force_command by the simulator and the recorder; agent_status by the monitor and the recorder.
        "predictor": {**agent, "loss_readers": 2 + everywhere},
        "motivator": {"checkpoint_dir": ckpt, "reward_readers": 1 + everywhere},
        "actor": {**agent, "action_set": args.actions, "mode": args.mode, "max_interactions": args.max_interactions,
                  "stop_at_full_coverage": not args.no_stop_at_full_coverage,
                  "command_readers": 1 + everywhere, "status_readers": 1 + everywhere},
        # The recording folder is this session's own: a recorder restarted on it (--respawn) adds
        # a file to it even if the one before had closed it cleanly.
        "recorder": {"output": str(recording), "append": True},
    }
    # The actor's own writer: dqn/loss is on no topic the runner could read.
    params["actor"]["tensorboard_dir"] = str(run_dir / "tensorboard" / "actor")
    jitter = getattr(args, "reset_jitter", 0.0)
    if jitter:  # the run's seed draws the layouts too (each environment its own stream below)
        params["simulator"].update(reset_jitter=float(jitter), reset_seed=args.seed)
    envs = getattr(args, "envs", 1)
    if envs > 1:
        for node in ("predictor", "motivator", "actor", "recorder"):
            params[node]["envs"] = envs
        params["foxglove"] = {"envs": envs}  # read only if --foxglove starts it
    for node, section in preset_params(args.preset).items() if args.preset != "none" else ():
        params[node].update(section)
    if args.params:
        for node, section in read_sections(yaml.safe_load(args.params.read_text())).items():
            params.setdefault(node, {}).update(section)
    # Keyed /**/<node>: a section applies in any namespace (a bare `simulator:` would not reach
    # /env0/simulator). The per-environment sections come after, so they win (rcl: the later
    # section of a file wins for a node both match).
    out = {section_key(node) if not node.startswith("/") else node: {"ros__parameters": p}
           for node, p in params.items()}
    if envs > 1:
        for k in range(envs):
            # One /clock: env0's (the rounds keep the environments' sim times together).
            ns = environments.namespace(envs, k)
            out[f"/{ns}/simulator"] = {"ros__parameters": {"publish_clock": k == 0,
                                                           "id_file": str(run_dir / "state" / f"{ns}_simulator.id")}}
            if jitter:  # E simulators of one seed must not draw the same layouts
                out[f"/{ns}/simulator"]["ros__parameters"]["reset_seed"] = args.seed + RESET_SEED_STRIDE * k
    return out


def _die_with_parent():
    """Child processes get SIGTERM if this runner dies, even by SIGKILL: none is left behind."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass
    os.setpgrp()


class Graph:
    """The node processes of a run."""

    def __init__(self, run_dir: pathlib.Path, params_file: pathlib.Path, composed: bool, record: bool, envs: int = 1,
                 role: str = "all"):
        self.logs = run_dir / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, subprocess.Popen] = {}
        self.cmds: dict[str, list[str]] = {}
        self.restarts: list[dict] = []  # {node, time, seconds, exit_code, interactions}
        # Given to a restarted simulator, so that it continues the run's interaction count.
        self.respawn_params = params_file.with_name(params_file.stem + "_respawn.yaml")
        self.envs = envs
        self.simulators: list[str] = []  # their names here: simulator, or env0/simulator, env1/simulator, ...
        nodes = [n for n in NODES if (record or n[1] != "recorder") and n[1] in ROLES[role]]
        if composed:
            names = ",".join(name for _, name in nodes)
            self.start("graph", self.exe("intuphys_agent", "graph"), "--nodes", names, params_file)
        else:
            for pkg, name in nodes:
                if name != "simulator":
                    self.start(name, self.exe(pkg, name), None, None, params_file)
                    continue
                for k in range(envs):
                    ns = environments.namespace(envs, k)
                    self.simulators.append(f"{ns}/simulator" if ns else "simulator")
                    self.start(self.simulators[-1], self.exe(pkg, name), None, None, params_file,
                               ros_args=["-r", f"__ns:=/{ns}"] if ns else [])

    @staticmethod
    def exe(pkg: str, name: str) -> str:
        from ament_index_python.packages import get_package_prefix

        return str(pathlib.Path(get_package_prefix(pkg)) / "lib" / pkg / name)

    def start(self, name, exe, flag, value, params_file, ros_args=()):
        self.cmds[name] = ([exe] + ([flag, value] if flag else []) + ["--ros-args", *ros_args,
                                                                       "--params-file", str(params_file)])
        self.spawn(name, self.cmds[name])

    def log_path(self, name) -> pathlib.Path:
        return self.logs / f"{name.replace('/', '_')}.log"  # env0/simulator: logs/env0_simulator.log

    def spawn(self, name, cmd):
        with open(self.log_path(name), "ab") as log:  # the child keeps its own descriptor
            self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                                preexec_fn=_die_with_parent)

    def dead(self) -> list[tuple[str, int]]:
        return [(n, p.returncode) for n, p in self.procs.items() if p.poll() is not None]

    def restarts_of(self, name: str) -> int:
        return sum(r["node"] == name for r in self.restarts)

    def restart(self, name: str, exit_code: int, t_start: float, next_interaction: int, interactions: int) -> None:
        """Start a dead node again: the same command line and log file (appended), so it resumes
        from its checkpoint (actor, predictor, motivator) or continues the bag (recorder); the
        simulator also gets the run's next interaction id, so no id is used twice in a run."""
        cmd = list(self.cmds[name])
        if name in ("graph", *self.simulators):
            key = "/" + name if name.startswith("env") else section_key("simulator")
            path = (self.respawn_params if name in ("simulator", "graph") else
                    self.respawn_params.with_name(f"{self.respawn_params.stem}_{name.split('/')[0]}.yaml"))
            path.write_text(yaml.safe_dump({key: {"ros__parameters": {"first_interaction": int(next_interaction)}}}))
            cmd += ["--params-file", str(path)]
        now = time.time()
        with open(self.log_path(name), "ab") as log:
            log.write(f"\n--- experiment: {name} exited with {exit_code}; restarted "
                      f"{datetime.datetime.fromtimestamp(now).isoformat(timespec='seconds')} ---\n".encode())
        self.spawn(name, cmd)
        self.restarts.append({"node": name, "time": datetime.datetime.fromtimestamp(now).isoformat(timespec="seconds"),
                              "seconds": round(now - t_start, 1), "exit_code": exit_code,
                              "interactions": interactions})

    def forget(self, name: str) -> None:
        """A dead process the run goes on without (a simulator of several): no longer watched."""
        self.procs.pop(name)

    def stop(self, timeout: float = 15.0) -> None:
        # The actor first (it checkpoints), the recorder last (it records the end).
        order = sorted(self.procs, key=lambda n: {"actor": 0, "recorder": 2}.get(n, 1))
        for group in ([n for n in order if n == "actor"], [n for n in order if n not in ("actor", "recorder")],
                      [n for n in order if n == "recorder"]):
            for n in group:
                if self.procs[n].poll() is None:
                    self.procs[n].send_signal(signal.SIGINT)
            deadline = time.monotonic() + timeout
            for n in group:
                try:
                    self.procs[n].wait(max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    self.procs[n].kill()
                    self.procs[n].wait()


def recorded_counts(values) -> dict | None:
    """{topic: count} from the recorder's diagnostics (key, value) pairs ("recorded /transition [count]":
    "400"); None if a count is not a plain decimal number (str.isdigit would pass '²', which int refuses)."""
    counts = {}
    for key, value in values:
        if key.startswith("recorded ") and key.endswith(" [count]"):
            if not (value.isascii() and value.isdigit()):
                return None
            counts[key[len("recorded "):-len(" [count]")]] = int(value)
    return counts


def unrecorded(received: dict, recorded: dict | None, envs: int = 1) -> dict:
    """{topic: (recorded, at least)} for each topic the recorder has fewer messages of than it must.

    `received`: what this runner's monitor received per topic (transition, prediction_loss,
    agent_status); the recorder must have at least as many. Each transition answers a command, and
    each loss gets a reward, so force_command has at least the transitions' count and
    intrinsic_reward the losses'. A topic the recorder does not report it does not record (its
    `topics` parameter): not waited for. No report yet (None): everything received is missing."""
    want = dict(received)
    for k in range(envs):
        t = lambda name: "/" + environments.topic(envs, k, name)  # noqa: E731
        want[t("force_command")] = max(want.get(t("force_command"), 0), received.get(t("transition"), 0))
        want[t("intrinsic_reward")] = max(want.get(t("intrinsic_reward"), 0), received.get(t("prediction_loss"), 0))
    if recorded is None:
        return {t: (0, n) for t, n in want.items() if n}
    return {t: (recorded[t], n) for t, n in want.items() if t in recorded and recorded[t] < n}


def wait_for_recording(monitor, recorder_alive, timeout: float) -> dict:
    """At a run's quiet end (full coverage or the cap: the actor acts no more), spin until the
    recorder's /diagnostics counts reach what the graph published, at most `timeout` seconds.

    The recorder is outside the lockstep: a recorder that lags or stalls (a slow disk, a starved
    process) is behind by what the writers still hold for it (intuphys_sim.qos: depth 1000), and
    that is lost once the nodes exit; waiting here costs one diagnostics period (1 s) at most when
    it has kept up. Returns what summary.json's `recording` says."""
    t0 = time.monotonic()
    told = False
    while True:
        missing = unrecorded(monitor.received, monitor.recorder_counts, monitor.envs)
        waited = time.monotonic() - t0
        if not missing or waited >= timeout or not recorder_alive():
            break
        if waited > 2.0 and not told:
            told = True
            print("\nexperiment: waiting for the recorder: it has recorded "
                  + ", ".join(f"{t} {r} of {n}" for t, (r, n) in sorted(missing.items())), flush=True)
        monitor.spin(0.1)
    out = {"confirmed": not missing, "waited_seconds": round(waited, 1)}
    if missing:
        out["missing"] = {t: n - r for t, (r, n) in sorted(missing.items())}
        why = "the recorder exited" if not recorder_alive() else f"it did not catch up within {timeout:g} s"
        out["reason"] = why
        print(f"\nexperiment: {why}; the recording lacks "
              + ", ".join(f"{n} {t}" for t, n in out["missing"].items()), flush=True)
    elif told:
        print(f"experiment: the recorder caught up after {waited:.1f} s", flush=True)
    return out


class Monitor:
    """An rclpy node in the runner that follows agent_status and prediction_loss."""

    def __init__(self, envs: int = 1):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from intuphys_msgs.msg import AgentStatus, PredictionLoss
        from rclpy.node import Node

        self.rclpy = rclpy
        from intuphys_msgs.msg import SceneState, Transition
        from intuphys_sim.qos import LATCHED, STREAM

        from intuphys_sim import validation as v

        self.v = v
        self.node = Node("experiment_monitor")
        self.status = []  # (wall time, AgentStatus)
        self.losses = []  # (interaction_id, loss, position_error, velocity_error)
        self.rejected = 0  # messages refused (malformed: they must not stop the run or set its ids)
        self.envs = envs
        # Per environment (its simulator's ids): no id below this one may be used again (a restarted
        # simulator's first). The same gate as the predictor's: a rogue transition with id 10^15
        # would otherwise become the first id of a respawned simulator.
        self.next_ids = [0] * envs
        self.gates = [v.TransitionGate() for _ in range(envs)]
        # Messages received per topic (before validation: the recorder records rogue ones too), and the
        # recorder's own counts from its /diagnostics: what wait_for_recording compares.
        self.received: dict[str, int] = {}
        self.recorder_counts: dict[str, int] | None = None
        self.node.create_subscription(AgentStatus, "agent_status", self.on_status, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, STREAM)
        for k in range(envs):
            topic = lambda name, k=k: environments.topic(envs, k, name)  # noqa: E731
            self.node.create_subscription(PredictionLoss, topic("prediction_loss"),
                                          lambda m, k=k: self.on_loss(m, k), 100)
            self.node.create_subscription(SceneState, topic("scene_state"), lambda m, k=k: self.on_state(m, k),
                                          LATCHED)
            self.node.create_subscription(Transition, topic("transition"), lambda m, k=k: self.on_transition(m, k),
                                          STREAM)

    @property
    def next_interaction(self) -> int:
        return self.next_ids[0]

    def count(self, topic: str) -> None:
        name = self.node.resolve_topic_name(topic)
        self.received[name] = self.received.get(name, 0) + 1

    def on_diagnostics(self, m) -> None:
        # Only the recorder's status: anything else on /diagnostics is some other node's and is not
        # this runner's concern. One with a malformed count is refused whole (a rogue publisher's).
        for st in m.status:
            if st.name != RECORDER_STATUS:
                continue
            counts = recorded_counts((kv.key, kv.value) for kv in st.values)
            if counts is None:
                self.rejected += 1
            else:
                self.recorder_counts = counts

    def on_status(self, m) -> None:
        self.count("agent_status")
        v = self.v
        if (v.check_unit(coverage=m.action_coverage, triples=m.triples_tried, mean_reward=m.mean_reward,
                         last_reward=m.last_reward) or v.check_nonnegative(mean_loss=m.mean_loss)
                or m.full_coverage_at > m.interactions or not 2 <= m.num_objects <= v.MAX_OBJECTS):
            self.rejected += 1
            return
        self.status.append((time.time(), m))

    def on_loss(self, m, k: int = 0) -> None:
        self.count(environments.topic(self.envs, k, "prediction_loss"))
        if self.v.check_nonnegative(loss=m.loss, position_error=m.position_error, velocity_error=m.velocity_error):
            self.rejected += 1
            return
        # With several environments each row also names its environment (ids are per simulator).
        self.losses.append((m.interaction_id, m.loss, m.position_error, m.velocity_error)
                           + ((k,) if self.envs > 1 else ()))

    def on_state(self, m, k: int = 0) -> None:
        from intuphys_sim.conversions import arrays

        problem, scene, _ = self.v.read_scene_state(m, arrays)
        if problem:
            self.rejected += 1
            return
        self.gates[k].on_state(scene, m.interaction_id, m.max_force)
        self.next_ids[k] = max(self.next_ids[k], m.interaction_id)
        self.on_verdicts(self.gates[k].release(arrays), k)

    def on_transition(self, m, k: int = 0) -> None:
        from intuphys_sim.conversions import arrays

        self.count(environments.topic(self.envs, k, "transition"))

        self.on_verdicts(self.gates[k].offer(m, arrays), k)

    def on_verdicts(self, verdicts, k: int = 0) -> None:
        for msg, problem, _, _ in verdicts:
            if problem:
                self.rejected += 1
            else:
                self.next_ids[k] = max(self.next_ids[k], msg.interaction_id + 1)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=max(0.0, end - time.monotonic()))


class TensorBoardLog:
    """What the Monitor has received, as TensorBoard scalars in <run_dir>/tensorboard (the
    tags of core/tensorboard_log.py; step = interaction count), written as it comes in."""

    def __init__(self, log_dir: pathlib.Path):
        from .core import tensorboard_log

        self.tb = tensorboard_log
        self.w = tensorboard_log.writer(log_dir)
        self.rate = tensorboard_log.Rate()
        self.seen_status = self.seen_losses = 0

    def update(self, monitor: Monitor) -> None:
        add = self.tb.add
        for t, s in monitor.status[self.seen_status:]:
            n = s.interactions
            add(self.w, "coverage/action_coverage", s.action_coverage, n)
            add(self.w, "coverage/triples_tried", s.triples_tried, n)
            add(self.w, "loss/mean_prediction", s.mean_loss, n)
            add(self.w, "reward/mean", s.mean_reward, n)
            add(self.w, "reward/intrinsic", s.last_reward, n)
            self.rate(self.w, n, t)
        self.seen_status = len(monitor.status)
        # Interaction ids count from 0: id + 1 is the interaction count agent_status gives. With
        # several environments (ids per simulator) the step is the loss's place in the run instead.
        for n, (i, loss, pos, vel, *env) in enumerate(monitor.losses[self.seen_losses:], self.seen_losses + 1):
            step = n if env else i + 1
            add(self.w, "loss/prediction", loss, step)
            add(self.w, "error/position", pos, step)
            add(self.w, "error/velocity", vel, step)
        self.seen_losses = len(monitor.losses)

    def close(self) -> None:
        self.w.close()


def progress_line(status, t0: float, n0: int) -> str:
    t, s = status
    rate = (s.interactions - n0) / max(1e-9, t - t0)
    return (f"interactions {s.interactions:6d} | coverage {s.action_coverage:6.1%} | triples {s.triples_tried:6.1%} "
            f"| loss {s.mean_loss:8.4f} | reward {s.mean_reward:5.3f} | {rate:6.1f} it/s")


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
        reasons["full_coverage_at_reason"] = (f"full action coverage not reached in the "
                                              f"{measured('interactions', 'interactions', int)} interactions of this run")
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


def rate(status) -> float | None:
    """Interactions per second of this session, first to last status (startup excluded)."""
    if len(status) < 2:
        return None
    top = max(s.interactions for _, s in status)
    (t0, s0), (t1, s1) = status[0], next(x for x in status if x[1].interactions == top)
    return round((s1.interactions - s0.interactions) / max(1e-9, t1 - t0), 2)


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
    text = f"""# Run {run_dir.name}

- scene `{s['scene']}`, {s['actions']} actions, {s['mode']}, seed {s['seed']}{', composed' if s['composed'] else ''}{layout}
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
                k = graph.simulators.index(name) if name in graph.simulators else 0
                graph.restart(name, code, t_start, monitor.next_ids[k], n)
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
          + (f", full at {summary['full_coverage_at']} ({summary['ratio_to_K']:.2f} x K)" if summary["ratio_to_K"] else "")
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
    from . import train_offline
    from .mcap_log import McapError

    fits = []
    for name in dict.fromkeys(args.fit_offline):
        if outcome == "interrupted" or any(f.get("error") == "interrupted" for f in fits):
            fits.append({"preset": name, "skipped": "interrupted (Ctrl-C); fit it later with train_offline "
                                                    f"--bag {run_dir} --preset {name}"})
            continue
        print(f"experiment: fitting a predictor offline on the recording, --preset {name}", flush=True)
        try:
            r = train_offline.fit_run(run_dir, name, args.seed, progress=not args.quiet)
        except KeyboardInterrupt:
            fits.append({"preset": name, "error": "interrupted"})
            continue
        except (McapError, train_offline.OfflineDataError) as err:
            print(f"experiment: --fit-offline {name}: {err}", file=sys.stderr, flush=True)
            fits.append({"preset": name, "error": str(err)})
            continue
        fits.append({"preset": name, "checkpoint": r["out"], **train_offline.fit_summary(r),
                     "seconds": round(r["seconds"], 1)})
    return fits


if __name__ == "__main__":
    sys.exit(main())
