"""Issue 10: the transfer benchmark's sets come from the simulator, never from a training buffer; the
simulator's ground truth turns and moves with the scene; a predictor runs on another object count and
moves with a translated scene; the benchmark's runs (evaluation.transfer) and results (transfer_results);
benchmarks/bench_transfer.py --tiny, its command line, runs end to end in seconds."""
import json

import numpy as np
import pytest

from intuphys_agent import evaluation as ev
from intuphys_agent.core import action_set
from intuphys_agent.evaluation import transfer as tr
from intuphys_agent.evaluation.transfer_results import aggregate, geometric_mean, report
from intuphys_sim.scenes import load_scene
from intuphys_sim.world import World, WorldConfig

from rosutil import run_script

QUIET = dict(log=lambda line: None)


@pytest.fixture(scope="module")
def force_sets():
    return ev.force_sets("three_objects", count=40, seed=7)


def test_off_set_forces_are_not_actions_and_lie_where_their_set_says(force_sets):
    acts = action_set("27")
    for kind in ("box", "down", "magnitude", "cube"):
        (s,) = force_sets[kind]
        f = s.forces[np.arange(len(s)), s.focus]  # [B, 3]: the pushed sphere's force
        assert len(s) == 40 and np.all(np.count_nonzero(np.any(s.forces != 0, -1), axis=1) == 1)
        assert ev.distance_to_action_set(f).min() > 1.0, kind  # none of them is (near) an action
        assert np.all(np.abs(f) <= 400.0)
        if kind == "box":
            assert np.all(f[:, 2] >= 0)
        if kind == "down":
            assert np.all(f[:, 2] < 0)
        if kind == "magnitude":
            assert np.all((np.linalg.norm(f, axis=1) >= 20.0) & (np.linalg.norm(f, axis=1) <= 400.0))
    (s,) = force_sets["action_set"]
    f = s.forces[np.arange(len(s)), s.focus]
    assert len(s) == 3 * 27 and ev.distance_to_action_set(f).max() == 0.0
    assert {tuple(x) for x in f} == {tuple(a) for a in acts}


def test_every_case_is_what_a_fresh_world_does(force_sets):
    """Each push's before/after is World.push from the scene's resting state, bit for bit."""
    scene = load_scene("three_objects")
    with World(scene, WorldConfig()) as w:
        for kind, (s,) in force_sets.items():
            assert np.array_equal(s.initial_position, w.initial_position)
            for b in range(0, len(s), 7):
                r = w.push(int(s.focus[b]), s.forces[b, s.focus[b]])
                assert np.array_equal(r.before_position, s.before_pos[b]), kind
                assert np.array_equal(r.after_position, s.after_pos[b]) and np.array_equal(r.after_velocity,
                                                                                          s.after_vel[b]), kind


@pytest.mark.parametrize("angle,mirror,shift", [(0.0, False, (0.37, -0.21)), (90.0, False, (0.0, 0.0)),
                                                (30.0, False, (0.0, 0.0)), (135.0, True, (1.0, 2.0))])
def test_turned_and_moved_scene_gives_turned_and_moved_ground_truth(angle, mirror, shift):
    scene = load_scene("three_objects")
    focus, force = ev.force_samples("action_set", 3, 0, None)
    base = ev.push_set(scene, focus, force)
    rot = ev.rotation_z(angle, mirror)
    moved = ev.push_set(ev.rotated_scene(scene, angle, mirror, shift), focus, force @ rot.T, max_force=600.0)
    c = np.r_[base.initial_position[:, :2].mean(0), 0.0]
    t = np.r_[shift, 0.0]
    assert np.allclose(moved.initial_position, (base.initial_position - c) @ rot.T + c + t, atol=1e-12)
    tol = (1e-12, 1e-12) if angle == 0 and not mirror else (1e-5, 1e-3)  # turns: pybullet's rounding only
    assert np.abs(moved.after_pos - ((base.after_pos - c) @ rot.T + c + t)).max() < tol[0]
    assert np.abs(moved.after_vel - base.after_vel @ rot.T).max() < tol[1]


def test_layouts_are_new_and_valid():
    sets = ev.layout_sets("three_objects", layouts=2, seed=3, jitters=(0.03,), angles=(30.0,),
                          mirrors=((True, 0.0),))
    scene = load_scene("three_objects")
    xy0 = np.array([o.position for o in scene.objects])
    for s in sets["jitter_3cm"]:
        d = s.initial_position[:, :2] - xy0
        assert 0 < np.abs(d).max() <= 0.03 + 1e-3
    for s in sets["masses_radii"]:
        assert set(s.masses) <= set(ev.PAPER_MASSES) and set(s.radii) <= set(ev.PAPER_RADII)
        assert (list(s.masses), list(s.radii)) != ([1.0, 0.75, 0.5], [0.075, 0.05, 0.075])
        assert np.allclose(s.initial_position[:, 2], s.radii, atol=2e-3)  # resting on the floor
    assert sets["rotated"][0].transform == {"angle_deg": 30.0, "mirror": False, "shift_m": [0.0, 0.0]}


def _predictor(scene="three_objects", seed=0):
    import torch

    from intuphys_agent.core import Featurizer, Predictor

    torch.manual_seed(seed)
    with World(load_scene(scene), WorldConfig()) as w:
        return Predictor(Featurizer(w.initial_position, w.radii, w.masses))


def test_predictor_runs_on_other_counts_with_the_same_weights():
    p3 = _predictor()
    for scene, n in (("six_objects", 6), ("eight_objects", 8)):
        (s,) = ev.force_sets(scene, count=4, seed=1, kinds=("box",))["box"]
        p = ev.model_for_set(p3, s)
        assert p.num_objects == n
        for (k, a), b in zip(p3.net.state_dict().items(), p.net.state_dict().values()):
            assert torch_equal(a, b), k
        pos, vel = p.predict(s.before_pos, s.before_vel, s.forces)
        assert pos.shape == (4, n, 3) and np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))
        e = ev.transfer_errors(p3, [s])
        assert e["pushes"] == 4 and np.isfinite(e["pos_pushed_m"])
    # the trained origin keeps the predictor's own featurizer, which needs its own count
    with pytest.raises(ValueError):
        ev.model_for_set(p3, s, origin="trained")


def torch_equal(a, b):
    import torch

    return torch.equal(a, b)


def test_predictor_moves_with_a_translated_scene():
    """With the Featurizer of the scene it predicts (origin 'scene'), a translated scene gets the
    translated prediction: features are relative to each sphere's resting position and pairwise."""
    p = _predictor(seed=3)
    scene = load_scene("three_objects")
    focus, force = ev.force_samples("box", 3, 10, np.random.default_rng(0))
    base = ev.push_set(scene, focus, force)
    moved = ev.push_set(ev.rotated_scene(scene, 0.0, False, (0.4, -0.3)), focus, force)
    pb, vb = ev.model_for_set(p, base).predict(base.before_pos, base.before_vel, base.forces)
    pm, vm = ev.model_for_set(p, moved).predict(moved.before_pos, moved.before_vel, moved.forces)
    assert np.abs(pm - (pb + [0.4, -0.3, 0.0])).max() < 1e-5
    assert np.abs(vm - vb).max() < 1e-5


def test_reference_models():
    (s,) = ev.force_sets("three_objects", count=30, seed=2, kinds=("box",))["box"]
    e0 = ev.transfer_errors(ev.NoChange(), [s])
    assert e0["pos_pushed_rel"] == pytest.approx(1.0) and e0["vel_all_rel"] == pytest.approx(1.0)
    ef = ev.transfer_errors(ev.FreeFlight(), [s])
    assert ef["pos_pushed_m"] < 0.1 * e0["pos_pushed_m"]  # impulse / mass explains most of a push


class Tripwire:
    """Stands in for the training buffer while the benchmark evaluates: any use fails the test."""

    def __getattr__(self, name):
        raise AssertionError(f"the benchmark touched the training buffer ({name}) while evaluating")

    def __len__(self):
        raise AssertionError("the benchmark touched the training buffer (len) while evaluating")


@pytest.fixture(scope="module")
def tiny_sets():
    return tr.make_sets(tr.PROFILES["tiny"])


def test_evaluating_never_touches_the_training_buffer(tiny_sets, monkeypatch):
    seen = {}
    real = tr.run_loop

    def guarded(world, agent, cap, stop, callback):
        def cb(info):
            seen["buffer"] = buf = agent.predictor_role.buffer
            snapshot = buf.before_pos[:len(buf)].copy(), buf.force[:len(buf)].copy()
            agent.predictor_role.buffer = Tripwire()
            try:
                callback(info)
            finally:
                agent.predictor_role.buffer = buf
            assert np.array_equal(buf.before_pos[:len(buf)], snapshot[0])
            assert np.array_equal(buf.force[:len(buf)], snapshot[1])
        return real(world, agent, cap, stop, cb)

    monkeypatch.setattr(tr, "run_loop", guarded)
    tr._init(tiny_sets)
    prof = tr.PROFILES["tiny"]
    job = {"scene": "three_objects", "actions": "27", "mode": "stationary", "selector": "agent", "seed": 0,
           "budgets": prof["budgets"], "overrides": prof["overrides"]}
    r = tr.run_job(job)
    assert "error" not in r, r.get("traceback")
    assert [e["budget"] for e in r["evals"]] == prof["budgets"]
    buf = seen["buffer"]
    # the box set's pushes are none of the agent's: its forces are all actions
    trained = {tuple(f) for f in buf.force[:len(buf)].astype(np.float64)}
    assert trained <= {tuple(a) for a in action_set("27")}
    (box,) = tiny_sets["groups"]["three_objects/box"]
    assert not {tuple(f) for f in box.forces[np.arange(len(box)), box.focus]} & trained
    # what was evaluated is what a fresh generation gives (nothing put in from training)
    fresh = tr.make_sets(prof)
    for name, group in fresh["groups"].items():
        for a, b in zip(group, tr._SETS["groups"][name]):
            assert np.array_equal(a.after_pos, b.after_pos) and np.array_equal(a.forces, b.forces), name
    assert np.array_equal(fresh["cases"].true_pos, tr._SETS["cases"].true_pos)


@pytest.mark.slow
def test_bench_tiny_runs_end_to_end(tmp_path):
    out = tmp_path / "transfer.json"
    run_script("benchmarks/bench_transfer.py", "--tiny", "--out", out, "--action-sets", "75")
    r = json.loads(out.read_text())
    assert r["wall_s"] < 60  # the sets, the references and every run
    assert r["setting"] == "tiny" and r["git"]["commit"] and r["machine"]["cpu"]
    keys = {run["key"] for run in r["runs"]}
    assert {f"three_objects/stationary/27/{s}" for s in ("agent", "random", "sweep")} <= keys
    assert "three_objects/non_stationary/9/agent" in keys and "six_objects/stationary/27/agent" in keys
    assert "three_objects/stationary/75/agent" in keys  # --action-sets 75: the agent on the paper's other set
    key75 = "three_objects/stationary/75/agent"
    assert {run["config"]["action_set"] for run in r["runs"] if run["key"] == key75} == {"75"}
    for run in r["runs"]:
        assert run["config"]["buffers"]["prediction_capacity"] == 200_000 and run["config"]["seed"] == run["seed"]
    a = r["aggregate"]["three_objects/stationary/27/agent"]["16"]
    assert a["scene"]["three_objects/box"]["pos_pushed_m"]["n"] == 1
    assert len(a["rollout"]["pos_err_m"]) == len(ev.HORIZONS)
    for part in ("first_frame_only_pos_err_m", "after_first_frame_pos_err_m"):  # ev.rollout_parts, per seed
        assert len(a["rollout"][part]) == len(ev.HORIZONS) and a["rollout"][part][-1]["n"] == 1
    assert set(r["references"]) == {"no change", "free flight", "free flight, damped"}
    refs_ns = {k: v["rollout"]["pos_err_m"][-1] for k, v in r["references"].items()}  # 45 frames [m]
    assert refs_ns["free flight, damped"] < refs_ns["free flight"]  # pybullet's damping is part of free motion
    assert r["references"]["no change"]["scene"]["three_objects/box"]["pos_pushed_rel"] == pytest.approx(1.0)
    assert "box_pushed_mm" in r["targets"] and "random_over_agent" in r["targets"]
    t75 = r["targets"]["box_pushed_ms_75_actions"]
    box75 = r["aggregate"]["three_objects/stationary/75/agent"]["16"]["scene"]["three_objects/box"]
    assert t75["value"] == box75["vel_pushed_ms"]["median"] and t75["value"] != r["targets"]["box_pushed_ms"]["value"]


def test_offline_set_evaluates_a_new_predictor_on_the_runs_own_exploration(tiny_sets):
    """--offline-set: at each budget a new predictor with the options is fitted offline on what the run
    stored; the run's exploration is the same as without it, and what is evaluated is the new predictor."""
    tr._init(tiny_sets)
    prof = tr.PROFILES["tiny"]
    job = {"scene": "three_objects", "actions": "27", "mode": "stationary", "selector": "agent", "seed": 0,
           "budgets": prof["budgets"], "overrides": prof["overrides"]}
    online = tr.run_job(job)
    offline = tr.run_job({**job, "offline": {"predictor.frame": "pair", "predictor.reach": 0.23},
                          "offline_epochs": prof["offline_epochs"]})
    assert "error" not in offline, offline.get("traceback")
    for a, b in zip(online["evals"], offline["evals"]):
        assert (a["budget"], a["coverage"], a["triple_fraction"], a["full_at"]) == (
            b["budget"], b["coverage"], b["triple_fraction"], b["full_at"])
        assert "offline" not in a
        fit = b["offline"]
        assert fit["transitions"] == b["budget"] and fit["config"]["frame"] == "pair" and fit["config"]["reach"] == 0.23
        assert fit["kept_epoch"] <= fit["epochs_run"]
        box = "three_objects/box"
        assert a["scene"][box]["pos_pushed_m"] != b["scene"][box]["pos_pushed_m"]
    agg = aggregate([offline])["three_objects/stationary/27/agent"]["16"]
    assert agg["offline"]["transitions"]["median"] == 16


def test_reset_jitter_trains_on_a_new_layout_per_episode_and_never_on_a_sets_layout(tiny_sets, monkeypatch):
    """--reset-jitter: the run's world draws each episode's layout from the run's seed, so its buffer
    starts from as many layouts as episodes (one in the scene file's world), none of them a set's."""
    agents = []
    real = tr.run_loop
    monkeypatch.setattr(tr, "run_loop",
                        lambda world, agent, *a: (agents.append((world, agent)), real(world, agent, *a))[1])
    tr._init(tiny_sets)
    prof = tr.PROFILES["tiny"]
    job = {"scene": "three_objects", "actions": "27", "mode": "stationary", "selector": "random", "seed": 3,
           "budgets": prof["budgets"], "overrides": prof["overrides"]}
    for jitter in (0.0, 0.03):
        r = tr.run_job({**job, "reset_jitter": jitter})
        assert "error" not in r, r.get("traceback")
    starts = []
    for world, agent in agents:
        buf = agent.predictor_role.buffer
        starts.append({b.tobytes() for b in buf.before_pos[:len(buf)]})
        assert world.config.reset_seed == 3
    assert len(starts[0]) == 1 and len(starts[1]) == prof["budgets"][-1]  # 16 pushes, 16 layouts
    world = agents[1][0]
    trained_xy = np.array([world.reset_layout(k)[:, :2] for k in range(1, 16)])  # [15, 3, 2] m
    for name in ("three_objects/jitter_1cm",):
        for s in tiny_sets["groups"][name]:
            assert np.abs(trained_xy - s.initial_position[None, :, :2]).max(axis=(1, 2)).min() > 1e-4


@pytest.mark.parametrize("args, why", [
    (("--reset-jitter", "0.7"), "reset_jitter must be a number in [0, 0.5] m"),
    (("--action-set-selectors", "random"), "--action-set-selectors needs --action-sets")])
def test_bench_refuses_arguments_that_cannot_run(args, why):
    out = run_script("benchmarks/bench_transfer.py", "--tiny", *args, check=False)
    assert out.returncode == 2 and why in out.stderr, out.stderr


@pytest.mark.slow
def test_stationary_transitions_are_a_function_of_the_push(tmp_path):
    """bench_distinct's premise: from the reset layout a push always gives the same transition, so
    the distinct transitions are the distinct pushes (at most N x |A|); in the non-stationary problem
    the start states differ."""
    out = tmp_path / "d.json"
    run_script("benchmarks/bench_distinct.py", "--tiny", "--out", out)
    runs = json.loads(out.read_text())["runs"]
    stationary = [r for run in runs if run["mode"] == "stationary" for r in run["rows"]]
    assert stationary and all(r["distinct_transitions"] == r["distinct_pushes"] <= 81 for r in stationary)
    assert all(r["distinct_start_states"] == 1 for r in stationary)
    ns = [r for run in runs if run["mode"] == "non_stationary" for r in run["rows"]]
    assert ns and all(r["distinct_start_states"] > r["interactions"] // 2 for r in ns)


def test_ns_selectors_train_the_non_stationary_predictor_on_each_policys_data():
    """--ns-selectors: the exploration policy as the variable in the non-stationary problem, and other / agent
    from the medians of the artefact (transfer sets, action set, rollouts at 10 and 45 frames)."""
    # bench_transfer --tiny --skip counts three --ns-selectors agent random
    prof = {**tr.PROFILES["tiny"], "count_seeds": [], "seeds": [], "ns_selectors": ["agent", "random"]}
    r = tr.run(prof, "tiny", "test", **QUIET)
    assert {run["key"] for run in r["runs"]} == {"three_objects/non_stationary/9/agent",
                                                 "three_objects/non_stationary/9/random"}
    assert {run["config"]["selector"] for run in r["runs"]} == {"agent", "random"}
    cell = r["ns_ratios"]["random/agent"]["8"]
    agg = r["aggregate"]
    a, o = (agg[f"three_objects/non_stationary/9/{s}"]["8"] for s in ("agent", "random"))
    box = "three_objects/box"
    assert cell["per_set"][box] == pytest.approx(o["scene"][box]["pos_pushed_m"]["median"]
                                                 / a["scene"][box]["pos_pushed_m"]["median"])
    k = ev.HORIZONS.index(45)
    assert cell["rollout_h45"] == pytest.approx(o["rollout"]["pos_err_m"][k]["median"]
                                                / a["rollout"]["pos_err_m"][k]["median"])
    sets = [g for g in tr.TRANSFER_SETS if g in a["scene"]]
    assert len(sets) >= 5 and cell["transfer_sets"] == pytest.approx(geometric_mean(cell["per_set"][g] for g in sets))
    assert "sweep/agent" not in r["ns_ratios"]


def test_action_set_selectors_train_each_policy_on_the_other_action_set():
    """--action-set-selectors: the exploration policy as the variable with the 75 actions too, and
    other / agent from the medians of those runs alone (not the 27-action ones)."""
    # bench_transfer --tiny --skip counts ns --selectors agent --action-sets 75 --action-set-selectors agent random
    prof = {**tr.PROFILES["tiny"], "count_seeds": [], "ns_seeds": [], "selectors": ["agent"], "action_sets": ["75"],
            "action_set_selectors": ["agent", "random"]}
    r = tr.run(prof, "tiny", "test", **QUIET)
    assert {run["key"] for run in r["runs"]} == {"three_objects/stationary/27/agent",
                                                 "three_objects/stationary/75/agent",
                                                 "three_objects/stationary/75/random"}
    assert {run["config"]["action_set"] for run in r["runs"] if "/75/" in run["key"]} == {"75"}
    per = r["action_set_ratios"]["75"]["random/agent"]["16"]
    agg = r["aggregate"]
    a, o = (agg[f"three_objects/stationary/75/{s}"]["16"]["scene"] for s in ("agent", "random"))
    box = "three_objects/box"
    assert per[box] == o[box]["pos_pushed_m"]["median"] / a[box]["pos_pushed_m"]["median"]
    assert "random/agent" not in r["ratios"]  # no random run on the 27 actions
    assert "75 actions, random/agent" in report(r)
