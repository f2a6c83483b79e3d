"""Where the sweep's independent runs execute. One small interface, two implementations:

- `PoolExecutor`: a spawn-context multiprocessing pool on this machine (the default; needs nothing).
- `RayExecutor`: the tasks of an existing Ray cluster, when a cluster address is given (`--ray-address`
  or RAY_ADDRESS). Each job is one `ray.remote` task with num_cpus=1 (the runs use one torch thread).

`executor.run(jobs)` submits every job and yields each result as it finishes (in any order); a result
is `jobs.run_job`'s dict, or, where the task itself died (a worker killed, a node lost), the same error
record run_job returns for an exception. `make_executor` picks one and fails early, in one line, where a
Ray address is given but ray is missing or the cluster cannot be reached (ExecutorError).

Code on the cluster: the tasks run `intuphys_agent.reproduction.jobs.run_job`, imported by name. Ray
ships no code here: each task's runtime_env puts the driver's package folders (the folders that hold
`intuphys_agent` and `intuphys_sim`, as this process imported them) first on PYTHONPATH, with
INTUPHYS_SCENE_PATH set to the driver's scene folder. On one machine that is the same workspace; on
several hosts each node needs this repository at the same path, set up by scripts/setup.sh (the same
pinned torch, pybullet and ray) and at the same commit.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import pathlib
import socket
from typing import Iterable, Iterator

from .jobs import run_job

RAY_ADDRESS_FORMS = ("host:port of a running Ray head (`ray start --head`, port 6379 by default), "
                     "ray://host:port (Ray Client), 'auto' (a cluster already running on this machine) "
                     "or 'local' (start a Ray instance here for this run)")


class ExecutorError(RuntimeError):
    """An executor that cannot start: the message is one line, saying what was wrong and what is accepted."""


class PoolExecutor:
    """A spawn-context process pool (fork would copy torch's threads and state into the children)."""

    kind = "pool"

    def __init__(self, workers: int):
        self.workers = int(workers)
        self.parallelism = self.workers

    def describe(self) -> str:
        return f"{self.workers} processes"

    def run(self, jobs: Iterable[dict]) -> Iterator[dict]:
        with mp.get_context("spawn").Pool(self.workers) as pool:
            yield from pool.imap_unordered(run_job, list(jobs))

    def info(self) -> dict | None:
        return None  # results.json stays as it always was for the default

    def close(self) -> None:
        pass


def _ray_task(job: dict) -> dict:
    """One job on a Ray worker: run_job, and which host ran it (coverage counts depend on the CPU model)."""
    from .provenance import cpu_model

    out = run_job(job)
    out["worker"] = {"host": socket.gethostname(), "cpu": cpu_model()}
    return out


def _task_error(job: dict, err: BaseException) -> dict:
    first = str(err).strip().splitlines()[0] if str(err).strip() else ""
    return {**{k: job[k] for k in ("selector", "scene", "actions", "seed")}, "kind": job.get("kind", job["selector"]),
            "error": f"Ray task failed: {type(err).__name__}: {first}"}


def runtime_env() -> dict:
    """What a Ray worker needs to import the jobs: the driver's package folders first on PYTHONPATH and
    its scene folder (see the module's docstring)."""
    import intuphys_agent
    import intuphys_sim
    from intuphys_sim import scenes

    paths = [str(pathlib.Path(m.__file__).resolve().parent.parent) for m in (intuphys_agent, intuphys_sim)]
    paths += [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p not in paths]
    env = {"PYTHONPATH": os.pathsep.join(dict.fromkeys(paths))}
    dirs = [str(d) for d in scenes.default_scene_dirs()]  # the driver's lookup order
    if dirs:
        env["INTUPHYS_SCENE_PATH"] = os.pathsep.join(dirs)
    return {"env_vars": env}


def _check_reachable(address: str) -> None:
    """A TCP connect to host:port first: ray.init on an address nobody listens on retries for a long
    time before it says so."""
    target = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = target.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ExecutorError(f"Ray address {address!r} is not one of: {RAY_ADDRESS_FORMS}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=5).close()
    except OSError as err:
        raise ExecutorError(f"cannot reach a Ray cluster at {address!r} ({type(err).__name__}: {err}); "
                            f"--ray-address / RAY_ADDRESS takes the {RAY_ADDRESS_FORMS}") from None


def _is_loopback(address: str) -> bool:
    target = address[len("ray://"):] if address.startswith("ray://") else address
    host = target.rpartition(":")[0].strip("[]")
    return host in ("localhost", "::1") or host.startswith("127.")


class RayExecutor:
    kind = "ray"

    def __init__(self, address: str, local_cpus: int | None = None):
        try:
            import ray
            from ray._private import ray_constants
        except ImportError:
            raise ExecutorError(f"a Ray address was given ({address!r}, from --ray-address or RAY_ADDRESS) but ray is "
                                "not installed in this Python (requirements.txt pins it: scripts/setup.sh "
                                "installs it); without an address the runs go to a local process pool") from None
        self.ray, self.address = ray, address
        self._restore = (ray_constants, ray_constants.ENABLE_RAY_CLUSTER,
                         os.environ.get("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"))
        if address == "local" or _is_loopback(address):
            # A cluster of this host only. Ray would take this host's network address as the node's (and
            # turn 127.0.0.1 into it, then fail to find the head there); as on macOS, the loopback address
            # instead: a private instance ('local') binds every Ray server to 127.0.0.1, and a driver reaches
            # a head on 127.0.0.1 (one started with the same variable, or a plain `ray start --head`). The
            # variable for the processes Ray starts, the constant for this one (ray reads it at import).
            os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
            ray_constants.ENABLE_RAY_CLUSTER = False
        if address == "local":
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        if address not in ("auto", "local"):
            try:
                _check_reachable(address)
            except ExecutorError:
                self._undo()
                raise
        kw = {"num_cpus": local_cpus, "include_dashboard": False} if address == "local" else {}
        try:
            ray.init(address=address, runtime_env=runtime_env(), log_to_driver=False, logging_level="ERROR", **kw)
        except Exception as err:  # noqa: BLE001 - one line, whatever ray raised
            self._undo()
            first = str(err).strip().splitlines()[0] if str(err).strip() else ""
            raise ExecutorError(f"ray.init(address={address!r}) failed ({type(err).__name__}: {first}); "
                                f"--ray-address / RAY_ADDRESS takes the {RAY_ADDRESS_FORMS}") from None
        self.parallelism = max(1, int(ray.cluster_resources().get("CPU", 1)))

    def describe(self) -> str:
        return f"the Ray cluster at {self.address} ({self.parallelism} CPUs)"

    def run(self, jobs: Iterable[dict]) -> Iterator[dict]:
        ray = self.ray
        task = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
        pending = {task.remote(j): j for j in jobs}  # submitted in the given order (longest first)
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                job = pending.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as err:  # noqa: BLE001 - the task died: reported as the run's error
                    yield _task_error(job, err)

    def info(self) -> dict:
        nodes = [n for n in self.ray.nodes() if n.get("Alive")]
        return {"kind": "ray", "address": self.address, "cpus": self.parallelism, "nodes": len(nodes)}

    def close(self) -> None:
        self.ray.shutdown()
        self._undo()

    def _undo(self) -> None:
        constants, enabled, env = self._restore  # this process as it was (the tests go on in it)
        constants.ENABLE_RAY_CLUSTER = enabled
        if env is None:
            os.environ.pop("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", None)
        else:
            os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = env


def make_executor(ray_address: str | None, workers: int, local_cpus: int | None = None):
    """Ray where an address is given (the argument, else RAY_ADDRESS), else the local process pool."""
    address = ray_address or os.environ.get("RAY_ADDRESS") or None
    if address:
        return RayExecutor(address, local_cpus=local_cpus or workers)
    return PoolExecutor(workers)
