"""E parallel environments in the no-ROS loop (issue 14): run_loop_many with one agent.

One environment is today's run_loop exactly; E environments share one coverage, counted once;
parallel_updates 'per_round' trains once a round with all E newest transitions in every batch.
"""
import json
import pathlib

import numpy as np
import pytest

from intuphys_agent.core import ActorBuffer, Agent, AgentConfig, PredictionBuffer, run_loop, run_loop_many

from rosutil import run_script

TINY = {"predictor.hidden": 16, "predictor.relation_dim": 8, "predictor.batch_size": 32,
        "dqn.hidden": 16, "dqn.relation_dim": 8, "dqn.batch_size": 32,
        "buffers.prediction_capacity": 1000, "buffers.actor_capacity": 300, "action_set": "9"}
CAP = 400  # interactions; K = 3 * 2 * 9 = 54, and the tiny agent covers it in about 130 to 220 of them
# train_overlap against one after the other: 80 interactions are 400 DQN steps and 54 to 80 predictor
# steps in each case below, every one of which must come out the same to the bit.
OVERLAP_CAP = 80


@pytest.fixture(scope="module")
def worlds():
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig
    ws = [World(load_scene("three_objects"), WorldConfig(mode="stationary")) for _ in range(3)]
    yield ws
    for w in ws:
        w.close()


def make(world, train_overlap=None, **kw):
    return Agent(AgentConfig.from_dict({**TINY, **kw}), world.initial_position, world.radii, world.masses,
                 train_overlap=train_overlap)


def trace(loop, worlds, agent, cap=CAP):
    infos = []
    res = loop(worlds, agent, cap, True, infos.append)
    return res, infos


def fields(info):
    """A StepInfo as a tuple that compares nan training losses (none yet) as equal."""
    return tuple("nan" if isinstance(x, float) and np.isnan(x) else x for x in info)


@pytest.fixture(scope="module")
def reference(worlds):
    """Today's run_loop with one world, run once for both modes' comparisons."""
    ref = make(worlds[0], seed=3)
    return ref, *trace(run_loop, worlds[0], ref), ref.rng.random()


@pytest.mark.parametrize("mode", ["per_transition", "per_round", "predictor_per_round"])
def test_one_environment_is_run_loop_exactly(worlds, reference, mode):
    ref, res_a, a, next_random = reference
    agent = make(worlds[0], seed=3, parallel_updates=mode)  # for E = 1 the two modes are one
    res_b, b = trace(run_loop_many, [worlds[0]], agent)
    assert res_a.full_at is not None and res_a.full_at == res_b.full_at
    assert res_a.interactions == res_b.interactions and res_a.coverage == res_b.coverage
    assert [fields(i) for i in a] == [fields(i) for i in b]  # same choices, losses, rewards, training losses
    for p, q in zip(list(ref.predictor.net.parameters()) + list(ref.learner.net.parameters()),
                    list(agent.predictor.net.parameters()) + list(agent.learner.net.parameters())):
        assert bool((p == q).all())
    assert next_random == agent.rng.random()  # the same random stream consumed


@pytest.mark.parametrize("mode", ["per_transition", "per_round"])
def test_two_environments_reach_full_coverage_counted_once(worlds, mode):
    agent = make(worlds[0], seed=1, parallel_updates=mode)
    res, infos = trace(run_loop_many, worlds[:2], agent)
    cov = agent.coverage
    assert res.full_at is not None and cov.K <= res.full_at <= res.interactions
    per_env = [sum(i.env == e for i in infos) for e in (0, 1)]
    assert per_env[0] == per_env[1] > 0  # both environments pushed, one each a round
    # One coverage over both: every interaction of either environment counted exactly once.
    assert res.interactions == agent.interactions == sum(per_env) == len(infos)
    assert cov.interactions == int(cov.counts.sum()) == res.interactions
    assert agent.prediction_buffer.total == agent.actor_buffer.total == res.interactions
    assert res.interactions - res.full_at < 2  # stopped at the end of the round that completed it
    # A round's two choices are distinct (one state, so a greedy pair would repeat itself).
    rounds = [(infos[k].choice, infos[k + 1].choice) for k in range(0, len(infos) - 1, 2)]
    assert all(x != y for x, y in rounds)


def spy(obj, name, calls):
    f = getattr(obj, name)

    def wrapped(*args, **kw):
        out = f(*args, **kw)
        calls.append(out)
        return out
    setattr(obj, name, wrapped)


@pytest.mark.parametrize("mode", ["per_round", "per_transition"])
def test_training_per_round_or_per_transition(worlds, mode):
    e = 3
    agent = make(worlds[0], seed=2, parallel_updates=mode)
    run_loop_many(worlds[:e], agent, 30, False)  # ten rounds first: the newest are not all a batch can draw
    pred_idx, act_slots = [], []
    spy(agent.prediction_buffer, "sample_indices", pred_idx)
    spy(agent.actor_buffer, "sample_slots", act_slots)
    updates = [(agent.predictor.updates, agent.learner.updates)]
    for _ in range(3):  # three rounds
        run_loop_many(worlds[:e], agent, agent.interactions + e, False)
        updates.append((agent.predictor.updates, agent.learner.updates))
        newest = agent.prediction_buffer.newest(e)  # the round's three transitions
        newest_exp = agent.actor_buffer.newest(e)
        rounds = 1 if mode == "per_round" else e
        steps = rounds * agent.config.predictor.updates_per_step
        assert len(pred_idx) == steps and len(act_slots) == rounds * agent.config.dqn.updates_per_step
        if mode == "per_round":  # every batch opens with all E newest, newest first
            assert all(idx[:e].tolist() == newest.tolist() for idx in pred_idx)
            assert all(list(zip(o[:e].tolist(), s[:e].tolist())) == newest_exp for o, s in act_slots)
        else:  # each transition trained on as it arrives, its batches holding it (the newest then)
            per = agent.config.dqn.updates_per_step
            for k, idx in enumerate(pred_idx):
                assert idx[0] == newest[e - 1 - k]
            for k, (o, s) in enumerate(act_slots):
                assert (o[0], s[0]) == newest_exp[e - 1 - k // per]
        pred_idx.clear()
        act_slots.clear()
    d = np.diff(np.array(updates), axis=0)  # [rounds, 2] steps per round
    rounds = 1 if mode == "per_round" else e
    assert (d == [rounds * agent.config.predictor.updates_per_step, rounds * agent.config.dqn.updates_per_step]).all()


def test_latest_k_sampling_of_both_buffers():
    rng = np.random.default_rng(0)
    pb = PredictionBuffer(5, 2)
    z = np.zeros((2, 3))
    for _ in range(7):  # wraps: the newest three sit in slots 1, 0, 4
        pb.add(z, z, z, z, 0, 1, np.zeros(3))
    assert pb.newest(3).tolist() == [1, 0, 4]
    assert pb.sample_indices(8, rng, True, latest=3)[:3].tolist() == [1, 0, 4]
    assert pb.sample_indices(8, rng, False, latest=3).shape == (8,)  # without include_latest: uniform
    assert pb.sample_indices(2, rng, True, latest=3).tolist() == [1, 0]  # never more than the batch
    ab = ActorBuffer(30, 3)
    z = np.zeros((3, 3))
    for k in range(5):
        ab.add(z, z, k % 3, (k + 1) % 3, k, 0.5, z, z, False)
    obj, slot = ab.sample_slots(12, rng, True, latest=4)
    assert list(zip(obj[:4].tolist(), slot[:4].tolist())) == [(1, 1), (0, 1), (2, 0), (1, 0)]
    obj1, slot1 = ab.sample_slots(12, rng, True)
    assert (obj1[0], slot1[0]) == ab.last == (1, 1)  # latest = 1: today's include_latest
    state = ab.state_dict()
    del state["recent"]  # a checkpoint from before `recent`: only the newest experience
    fresh = ActorBuffer(30, 3)
    fresh.load_state_dict(state)
    assert fresh.newest(4) == [(1, 1)]


def test_bad_parallel_updates_value_names_the_accepted_ones():
    with pytest.raises(ValueError) as err:
        AgentConfig.from_dict({"parallel_updates": "per_batch"})
    msg = str(err.value)
    assert "parallel_updates" in msg and "'per_transition'" in msg and "'per_round'" in msg and "per_batch" in msg
    # The default with E > 1, by measurement (README); with E = 1 every value is the same run (above).
    assert AgentConfig().parallel_updates == "predictor_per_round"


@pytest.mark.slow
def test_bench_envs_tiny_runs_and_writes_its_json(tmp_path):
    out = tmp_path / "envs.json"
    run_script("benchmarks/bench_envs.py", "--tiny", "--overlap", "workers", "--json", out)
    r = json.loads(out.read_text())
    assert r["benchmark"] == "bench_envs" and r["setting"] == "tiny" and r["machine"]
    variants = {(1, "per_transition"), *((2, m) for m in ("per_transition", "per_round", "predictor_per_round"))}
    overlaps = {(False, None), (True, "thread"), (True, "process")}  # without, the thread worker, the process one
    assert {(x["envs"], x["mode"], x["overlap"], x["overlap_worker"]) for x in r["rows"]} == {
        (*v, *o) for v in variants for o in overlaps}
    assert {(x["overlap"], x["overlap_worker"]) for x in r["runs"]} == overlaps
    assert all(run["interactions"] > 0 and run["interactions_per_s"] > 0 for run in r["runs"])
    # train_overlap changes the speed only: each run's choices (its coverage counts) are its twin's
    twins = {}
    for run in r["runs"]:
        twins.setdefault((run["envs"], run["mode"], run["seed"]), []).append((run["interactions"], run["coverage"]))
    assert all(len(t) == 3 and t[0] == t[1] == t[2] for t in twins.values())
    # milestones: the interaction at which each share of the K triples was first tried, in order, and
    # full coverage's milestone is full_at itself
    for run in r["runs"]:
        m = [run["milestones"][f] for f in sorted(run["milestones"], key=float)]  # by share of the triples
        assert m and m == sorted(m) and m[-1] <= run["interactions"]
        assert run["milestones"].get("1.0") == run["full_at"]
        assert run["milestones"]["0.5"] >= run["K"] / 2  # one new triple per interaction at most
    assert all(row["milestones"]["0.5"]["n"] == row["runs"] for row in r["rows"])


def test_predictor_per_round_trains_the_predictor_once_and_the_dqn_e_times(worlds):
    e = 3
    agent = make(worlds[0], seed=2, parallel_updates="predictor_per_round")
    run_loop_many(worlds[:e], agent, 30, False)
    pred_idx, act_slots = [], []
    spy(agent.prediction_buffer, "sample_indices", pred_idx)
    spy(agent.actor_buffer, "sample_slots", act_slots)
    for _ in range(3):
        p0, d0 = agent.predictor.updates, agent.learner.updates
        run_loop_many(worlds[:e], agent, agent.interactions + e, False)
        assert agent.predictor.updates - p0 == agent.config.predictor.updates_per_step
        assert agent.learner.updates - d0 == e * agent.config.dqn.updates_per_step
        newest, newest_exp = agent.prediction_buffer.newest(e), agent.actor_buffer.newest(e)
        assert all(idx[:e].tolist() == newest.tolist() for idx in pred_idx)  # all E newest, every batch
        assert all(list(zip(o[:e].tolist(), s[:e].tolist())) == newest_exp for o, s in act_slots)
        pred_idx.clear()
        act_slots.clear()


def _record_where(role, log):
    """Make role.train_batches append '<pid> <thread name>' to the file `log` at each call: a forked
    worker's calls cannot be seen in the parent's memory, but they reach the file."""
    import os
    import threading

    f = role.train_batches

    def where(batches):
        with open(log, "a") as out:
            out.write(f"{os.getpid()} {threading.current_thread().name}\n")
        return f(batches)
    role.train_batches = where


def _where(log) -> set:
    return set(pathlib.Path(log).read_text().splitlines()) if pathlib.Path(log).exists() else set()


@pytest.mark.parametrize("worker", ["process", "thread"])
@pytest.mark.parametrize("e, mode, extra", [
    (1, "per_transition", {}),
    (3, "predictor_per_round", {"predictor.updates_per_step": 2}),
    (2, "per_transition", {"predictor.train_objects": "all"}),  # the rollouts preset's predictor options
    (2, "predictor_per_round", {"predictor.prior_damping": True}),
])
def test_train_overlap_gives_what_one_after_the_other_gives(worlds, tmp_path, worker, e, mode, extra):
    import os
    import threading

    import torch

    runs = []
    for overlap in (False, True):
        torch.manual_seed(11)  # the global generator both runs start from (the worker carries it back)
        agent = make(worlds[0], seed=4, parallel_updates=mode, train_overlap=worker if overlap else None, **extra)
        log = tmp_path / f"where_{overlap}.txt"
        _record_where(agent.predictor_role, log)
        infos = []
        res = run_loop_many(worlds[:e], agent, OVERLAP_CAP, False, infos.append)
        runs.append((agent, res, infos, _where(log), torch.get_rng_state()))
    (a, res_a, infos_a, where_a, rng_a), (b, res_b, infos_b, where_b, rng_b) = runs
    main = f"{os.getpid()} {threading.main_thread().name}"
    assert where_a == {main}
    assert where_b and main not in where_b  # the steps ran in the worker
    if worker == "process":
        assert all(int(w.split()[0]) == b._worker.pid != os.getpid() for w in where_b)
    else:
        assert all(int(w.split()[0]) == os.getpid() for w in where_b)
    assert b._worker.kind == worker
    assert res_a.interactions == res_b.interactions == OVERLAP_CAP
    assert [fields(i) for i in infos_a] == [fields(i) for i in infos_b]  # same choices, losses, rewards
    for p, q in zip(list(a.predictor.net.parameters()) + list(a.learner.net.parameters()),
                    list(b.predictor.net.parameters()) + list(b.learner.net.parameters())):
        assert bool((p == q).all())
    # what the worker's steps left is in this process: Adam's moments and steps, the counts, the generator
    for p, q in zip(a.predictor.net.parameters(), b.predictor.net.parameters()):
        sa, sb = a.predictor.optimizer.state[p], b.predictor.optimizer.state[q]
        assert sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)
    assert a.predictor.updates == b.predictor.updates > 0
    assert a.predictor_role.last_train_loss == b.predictor_role.last_train_loss
    assert torch.equal(rng_a, rng_b)
    assert a.rng.random() == b.rng.random()
    b.close()


def test_a_process_worker_resumes_from_a_checkpoint_as_one_after_the_other_does(worlds):
    """load_state_dict gives the optimizer new state tensors: the worker is stopped and the next round
    starts one on the loaded state, so a resumed run is the run without the worker."""
    runs = []
    for overlap in (False, True):
        agent = make(worlds[0], seed=5, parallel_updates="predictor_per_round",
                     train_overlap="process" if overlap else None)
        run_loop_many(worlds[:2], agent, 40, False)
        state = agent.state_dict()
        first = agent._worker
        run_loop_many(worlds[:2], agent, 60, False)  # moves on past the checkpoint
        agent.load_state_dict(state)
        assert agent._worker is None
        infos = []
        run_loop_many(worlds[:2], agent, 80, False, infos.append)
        assert overlap is False or (agent._worker is not first and agent._worker.kind == "process")
        runs.append(([fields(i) for i in infos], [p.detach().clone() for p in agent.predictor.net.parameters()]))
        agent.close()
    assert runs[0][0] == runs[1][0]
    assert all(bool((p == q).all()) for p, q in zip(runs[0][1], runs[1][1]))


def test_a_dead_process_worker_is_one_clear_error_not_a_hang(worlds):
    import os
    import signal

    agent = make(worlds[0], seed=6, parallel_updates="predictor_per_round", train_overlap="process")
    run_loop_many(worlds[:2], agent, 10, False)
    before = [p.detach().clone() for p in agent.predictor.net.parameters()]
    os.kill(agent._worker.pid, signal.SIGKILL)
    agent._worker._proc.join(10)
    with pytest.raises(RuntimeError, match=r"predictor's training process \(pid \d+\) ended without a reply"):
        run_loop_many(worlds[:2], agent, 20, False)
    assert all(bool((p == q).all()) for p, q in zip(before, agent.predictor.net.parameters()))
    agent.close()
    agent.train_overlap = "thread"  # what the message offers: the agent trains on
    run_loop_many(worlds[:2], agent, 20, False)
    assert agent.interactions >= 20 and agent._worker.kind == "thread"
    agent.close()


def test_a_failing_step_in_the_process_worker_is_raised_with_its_traceback(worlds):
    agent = make(worlds[0], seed=6, parallel_updates="predictor_per_round", train_overlap="process")

    def broken(batches):
        raise FloatingPointError("a step that fails")
    agent.predictor_role.train_batches = broken
    with pytest.raises(RuntimeError, match="(?s)failed in its process.*FloatingPointError: a step that fails"):
        run_loop_many(worlds[:2], agent, 10, False)
    agent.close()


@pytest.mark.parametrize("clash", [{"dqn.refresh_reward": True}, {"dqn.encoder": "predictor"}])
def test_train_overlap_refuses_a_dqn_that_reads_the_predictor(worlds, clash):
    with pytest.raises(ValueError) as err:
        make(worlds[0], train_overlap="thread", **clash)
    msg = str(err.value)
    assert "train_overlap" in msg and ("refresh_reward" in msg or "encoder" in msg)
    make(worlds[0], **clash).close()  # either alone is fine
    with pytest.raises(ValueError, match="train_overlap must be one of"):
        make(worlds[0], train_overlap=True)


def _flushed() -> bool:
    """True when this thread flushes denormals: a float32 denormal times 1 is then 0."""
    import torch

    return float(torch.tensor([1e-39]) * 1.0) == 0.0


def test_denormals_are_flushed_only_inside_the_block_and_thread():
    import threading

    from intuphys_agent.core.seeding import denormals_flushed

    assert not _flushed()
    seen, go = [], threading.Event()
    other = threading.Thread(target=lambda: (go.wait(10), seen.append(_flushed())))  # started before the block
    other.start()
    with denormals_flushed(True):
        assert _flushed()
        go.set()
        other.join()  # it checked while this thread flushed: the flag is each thread's own
    assert seen == [False] and not _flushed()
    with denormals_flushed(False):
        assert not _flushed()


@pytest.mark.parametrize("overlap", [False, "thread", "process"])
def test_every_training_step_runs_with_denormals_flushed(worlds, tmp_path, overlap):
    """Denormals flushed in both roles' steps, also in train_overlap's worker thread or process; the
    acting and the loss that makes rewards are left as torch has them. Each step writes what it saw to
    a file, which a forked worker's steps reach too."""
    flush = True
    agent = make(worlds[0], train_overlap=overlap or None, parallel_updates="predictor_per_round")
    log = tmp_path / "flushed.txt"
    for role, obj, name in (("predictor", agent.predictor, "train_step"), ("dqn", agent.learner, "train_step"),
                            ("loss", agent.predictor, "loss")):
        f = getattr(obj, name)

        def spy(*a, f=f, role=role):
            with open(log, "a") as out:
                out.write(f"{role} {_flushed()}\n")
            return f(*a)
        setattr(obj, name, spy)
    run_loop_many(worlds[:2], agent, 20, False)
    seen = {}
    for line in log.read_text().splitlines():
        role, value = line.split()
        seen.setdefault(role, set()).add(value == "True")
    assert seen == {"predictor": {flush}, "dqn": {flush}, "loss": {False}}
    assert not _flushed()
    agent.close()


@pytest.mark.slow
def test_bench_overlap_tiny_times_the_dqn_alone_and_beside_both_workers(tmp_path):
    out = tmp_path / "overlap.json"
    run_script("benchmarks/bench_overlap.py", "--tiny", "--json", out)
    d = json.loads(out.read_text())
    (row,), (summary,) = d["rows"], d["summary"]
    assert row["calls"] == 10 and row["dqn_steps"] == 5 and summary["repeats"] == 1
    assert summary["process_over_alone"]["median"] == row["process_over_alone"]
    assert all(row[f"{k}_ms"] > 0 and len(row[f"{k}_quartiles_ms"]) == 3 for k in ("alone", "thread", "process"))
    assert row["thread_over_alone"] == row["thread_ms"] / row["alone_ms"] and row["predictor_step_ms"] > 0
