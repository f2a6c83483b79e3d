"""train_overlap's worker (core.agent.Agent(..., train_overlap='process' or 'thread')): the predictor's
training steps of an interaction or round, run beside the DQN's steps on the second core.

Why a process and not a thread: both networks' steps are chains of small torch calls, and every call
releases and takes back the GIL. Beside the predictor's steps in a thread of the same process, a 3-object
interaction's DQN steps took 1.81x their time alone, beside them in another process 1.16x (on 8 objects
both about 1.6x: there the two share the cache and memory; benchmarks/bench_overlap.py, README *The worker
is a process*). So the process worker forks a child that holds the
same PredictorRole. The predictor's parameters and Adam moments are in shared memory, so the child's steps
update the very tensors the parent evaluates, saves and checkpoints. Each job carries its batches (drawn
by the parent, in the order of one-after-the-other training) and torch's generator state (a step that
draws from it would draw there), and the reply carries the generator back. So the parent sees exactly what a
step in its own thread would have left: the same bits (tests/core/test_parallel_envs.py).

The parent must not read the predictor between submit and result; Agent.train does not (neither network
reads the other during its step, checked when the Agent is made). A loaded optimizer state is new tensors:
Agent.load_state_dict closes the worker, and the next round starts one on the loaded state.
"""
from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import signal
import traceback
import weakref

import torch


def share_predictor(predictor) -> None:
    """Move the predictor's parameters, buffers and Adam state into shared memory, in place (the same tensor
    objects, so the optimiser, its fused-step cache and every holder of them keep working). The Adam state
    is made now if no step has made it yet, as Adam would make it at its first step."""
    from .adam import _init_state, _plain_fused_group

    predictor.net.share_memory()
    opt = predictor.optimizer
    group = _plain_fused_group(opt)
    if group is None:
        raise ValueError("train_overlap 'process' shares the predictor's fused Adam; this optimizer is not one")
    _init_state(opt, group)
    for p in group["params"]:
        for value in opt.state[p].values():
            if isinstance(value, torch.Tensor):
                value.share_memory_()


def _serve(role, conn) -> None:
    """The child: train on each job's batches until the parent sends None or goes away."""
    # Ctrl-C goes to the terminal's whole process group; the parent handles it and then closes the pipe.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        batches, rng = job
        try:
            torch.set_rng_state(rng)
            loss = role.train_batches(batches)
            conn.send(("ok", loss, torch.get_rng_state()))
        except BaseException:  # noqa: BLE001 - the parent raises it, with the child's traceback
            conn.send(("error", traceback.format_exc(), None))


def _stop(conn, proc) -> None:
    try:
        conn.send(None)
    except (OSError, ValueError):
        pass
    proc.join(5)
    if proc.is_alive():
        proc.kill()
        proc.join(5)
    conn.close()


class ProcessWorker:
    """PredictorRole.train_batches in a forked child on the role's shared predictor (see the module doc)."""

    kind = "process"

    def __init__(self, role):
        share_predictor(role.predictor)
        self.role = role
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(role, child), name="predictor-train", daemon=True)
        self._proc.start()
        child.close()  # the parent keeps one end only, so the child's death reads as EOF here
        self._jobs = 0  # batches of the job in flight (0: none)
        self._finalizer = weakref.finalize(self, _stop, self._conn, self._proc)

    @property
    def pid(self) -> int:
        return self._proc.pid

    def submit(self, batches) -> None:
        try:
            self._conn.send((batches, torch.get_rng_state()))
        except OSError as err:  # BrokenPipeError: the child is gone
            raise self._gone() from err
        self._jobs = len(batches)

    def _gone(self) -> RuntimeError:
        self._proc.join(1)
        return RuntimeError(f"train_overlap: the predictor's training process (pid {self._proc.pid}) ended without "
                            f"a reply (exit code {self._proc.exitcode}); the predictor's weights are those of its last "
                            "finished step (or part of the next, if it died inside one). Make the Agent with "
                            "train_overlap 'thread', or None to train in this process")

    def result(self) -> float:
        """The job's last loss; the parent's role then holds what the step left (loss, update count, generator)."""
        try:
            status, value, rng = self._conn.recv()
        except (EOFError, OSError) as err:
            raise self._gone() from err
        jobs, self._jobs = self._jobs, 0
        if status != "ok":
            raise RuntimeError(f"train_overlap: the predictor's training step failed in its process:\n{value}")
        torch.set_rng_state(rng)
        self.role.last_train_loss = value
        self.role.predictor.updates += jobs
        return value

    def close(self) -> None:
        self._finalizer()


class ThreadWorker:
    """PredictorRole.train_batches in a worker thread (train_overlap 'thread', and where fork is missing)."""

    kind = "thread"

    def __init__(self, role):
        self.role = role
        self._pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="predictor-train")
        self._job = None

    def submit(self, batches) -> None:
        self._job = self._pool.submit(self.role.train_batches, batches)

    def result(self) -> float:
        job, self._job = self._job, None
        return job.result()  # a failure in the worker is raised here

    def close(self) -> None:
        self._pool.shutdown(wait=True)


def make_worker(role, kind: str):
    """The worker of Agent's train_overlap: 'process' where the platform forks (Linux) and this process
    may have children (a daemonic one, as in a multiprocessing.Pool, may not), else a thread."""
    forks = "fork" in multiprocessing.get_all_start_methods() and os.name == "posix"
    if kind == "process" and forks and not multiprocessing.current_process().daemon:
        return ProcessWorker(role)
    return ThreadWorker(role)
