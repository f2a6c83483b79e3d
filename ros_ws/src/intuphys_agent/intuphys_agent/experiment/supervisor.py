"""The node processes of a run on this host: which nodes its role starts, their parameter file, and
starting, restarting (--respawn) and stopping them."""
from __future__ import annotations

import ctypes
import datetime
import os
import pathlib
import signal
import subprocess
import time

import yaml

from intuphys_agent.nodes.parameters import preset_params, read_sections, section_key
from intuphys_sim.plumbing import envs as environments

RESET_SEED_STRIDE = 1000  # environment k of seed s draws its reset layouts from seed s + 1000 k


NODES = [("intuphys_agent", "recorder"), ("intuphys_sim", "simulator"), ("intuphys_agent", "predictor"),
         ("intuphys_agent", "motivator"), ("intuphys_agent", "actor")]


ROLES = {"all": {name for _, name in NODES}, "learner": {"recorder", "predictor", "motivator", "actor"},
         "simulators": {"simulator"}}


def node_params(args, run_dir: pathlib.Path, recording: pathlib.Path) -> dict:
    """The ROS parameter file of a run, one section per node (what the launch file passes)."""
    ckpt = str(run_dir / "checkpoints")
    agent = {"seed": args.seed, "checkpoint_dir": ckpt}
    # Readers on every topic: the recorder and (--foxglove) the foxglove node. A gate opens on a count of
    # readers, whichever they are, so every reader the run starts must be in it: with the foxglove node
    # left out, it and the recorder opened agent_status before this runner's monitor had matched it.
    everywhere = int(not getattr(args, "no_record", False)) + int(bool(getattr(args, "foxglove", False)))
    params = {
        # The id file: a simulator restarted (--respawn) or resumed (--resume) continues after every id
        # its predecessor may have sent, even one that reached the recorder but not this runner.
        # transition_readers: the predictor, the motivator and the recorder (the runner's monitor reads no
        # transition). A (re)started simulator takes commands only once all have matched its new
        # publisher, so none misses its first transitions. The same count on both hosts of a split graph.
        "simulator": {"scene": args.scene, "mode": args.mode, "id_file": str(run_dir / "state" / "simulator.id"),
                      "transition_readers": 2 + everywhere},
        # The same for every stream topic (intuphys_sim.plumbing.readers): prediction_loss is read by the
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

    def restart(self, name: str, exit_code: int, t_start: float, interactions: int) -> None:
        """Start a dead node again: the same command line and log file (appended), so it resumes
        from its checkpoint (actor, predictor, motivator), continues the bag (recorder) or, a simulator,
        the run's interaction ids from its id_file (written before each transition is published)."""
        cmd = list(self.cmds[name])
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
