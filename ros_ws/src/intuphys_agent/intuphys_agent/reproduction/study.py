"""What the reproduction compares: the scenes and action sets, the paper's numbers, the profiles
(seeds, caps and budgets of each kind of run) and the variants run beside our agent (the paper's
method, the one-change ablations, the non-stationary targets)."""
from __future__ import annotations

SCENES = {"three_objects": 3, "six_objects": 6, "eight_objects": 8}
CONFIGS = [(s, a) for s in SCENES for a in ("27", "75")]
NUM_ACTIONS = {"27": 27, "75": 75, "9": 9}
SCENE_LABEL = {"three_objects": "3-object", "six_objects": "6-object", "eight_objects": "8-object"}

# The paper's Table 1 (Choi & Yoon 2019, "Stationary state Action Coverage"): interactions to full
# coverage, mean +- sd over "two or more trials", training stopped at 75000 interactions.
PAPER_SOURCE = "Choi & Yoon (2019), Table 1 (stationary state action coverage)"
PAPER_TABLE1 = {
    ("three_objects", "27"): {"interactions": 770.38, "sd": 187.914, "coverage": "1.0"},
    ("three_objects", "75"): {"interactions": 2505.6, "sd": 401.968, "coverage": "1.0"},
    ("six_objects", "27"): {"interactions": 7311.0, "sd": 2181.74, "coverage": "1.0"},
    ("six_objects", "75"): {"interactions": 25958.67, "sd": 3609.25, "coverage": "1.0"},
    ("eight_objects", "27"): {"interactions": 22836.0, "sd": 2225.0, "coverage": "1.0"},
    ("eight_objects", "75"): {"interactions": 75000.0, "sd": None, "coverage": "0.8 +- 0.107"},
}
PAPER_PRED = ("Choi & Yoon (2019), Sec. Experiments, Prediction Error: 1-frame position errors within 0.002 m "
              "and velocity errors within 0.15 m/s in all scenes (figure 'losses', no values tabulated)")
PAPER_NS = ("Choi & Yoon (2019), Sec. Non-stationary State: errors negligibly small at 1, 2, 4 frames, large from "
            "10 frames on; predicted spheres pass through one another (Limitation); no values tabulated")

def K_of(scene: str, actions: str) -> int:
    n = SCENES[scene]
    return n * (n - 1) * NUM_ACTIONS[actions]


# The paper's method's U (core/presets.py, `motivator.fixed_value`; a test keeps the two equal): the rule of
# issue 41, the largest U for which no run's rewards are all read as 0 by the DQN (float32, denormals
# flushed), from the loss scale measured by benchmarks/bench_paper_u.py (docs/bench/paper_u_rule.json).
PAPER_U = 2.71e38
U_INFINITY = 1.7976931348623157e308  # the largest float64: R = loss / U rounds to exactly 0 in float32


def _u_label(u: float) -> str:
    return f"{u:.3g}".replace("e+", "e")


# Profiles. *_caps: interaction cap per (scene, actions) (never above 75000, the paper's); *_seeds: seeds
# per (scene, actions) (a list: the same for every configuration); run_budget_s: wall-clock guard of one
# run (a run it stops is reported as such, with the coverage it had; None: no guard, so a run paused for
# hours by another engineer's SIGSTOP is not cut short). u_*: the U-sensitivity runs of the paper's method,
# silence_*: the paper's method with one silence filled the other way, ns_paper_*: its non-stationary
# coverage (gamma both ways). The full profile runs the paper's method to the paper's stopping rule (75000
# or full coverage) in every configuration; only epsilon-greedy and the ablations have lower caps.
THREE = [("three_objects", "27"), ("three_objects", "75")]
PROFILES = {
    "tiny": dict(
        seeds=[0], agent_caps={c: 12 for c in CONFIGS}, eps_seeds=[0], eps_caps={c: 8 for c in CONFIGS},
        paper_seeds=[0], paper_caps={c: 8 for c in CONFIGS}, paper_own_seeds=[0], paper_own_caps={c: 8 for c in THREE},
        ablation_seeds=[0], ablation_caps={c: 8 for c in THREE[:1]},
        u_seeds=[0], u_caps={c: 8 for c in THREE[:1]}, silence_seeds=[0], silence_caps={c: 8 for c in THREE[:1]},
        ns_paper_seeds=[0], ns_paper_cap=10,
        baseline_seeds=[0, 1], baseline_cap=75000, run_budget_s=60, gen_count=10, gen_seed=1234,
        ns_interactions=20, ns_cases=4, ns_seed=4321, ns_scene="three_objects", ns_cov_seeds=[0], ns_cov_cap=10,
        graph=0, offline_epochs=2, workers=2, expected_min=1),
    "quick": dict(
        seeds=[0, 1, 2],
        agent_caps={("three_objects", "27"): 75000, ("three_objects", "75"): 400, ("six_objects", "27"): 400,
                    ("six_objects", "75"): 300, ("eight_objects", "27"): 200, ("eight_objects", "75"): 150},
        quick_single_seed=True, eps_seeds=[0],
        eps_caps={("three_objects", "27"): 600, ("three_objects", "75"): 200, ("six_objects", "27"): 150,
                  ("six_objects", "75"): 100, ("eight_objects", "27"): 80, ("eight_objects", "75"): 60},
        paper_seeds=[0], paper_caps={**{c: 300 for c in CONFIGS}, ("three_objects", "27"): 3000},
        paper_own_seeds=[0], paper_own_caps={("three_objects", "27"): 3000},
        ablation_seeds=[0], ablation_caps={("three_objects", "27"): 600},
        u_seeds=[0], u_caps={("three_objects", "27"): 1500}, silence_seeds=[0],
        silence_caps={("three_objects", "27"): 1500}, ns_paper_seeds=[0], ns_paper_cap=1000,
        baseline_seeds=[0, 1, 2, 3, 4], baseline_cap=75000, run_budget_s=150, gen_count=100, gen_seed=1234,
        ns_interactions=400, ns_cases=51, ns_seed=4321, ns_scene="three_objects", ns_cov_seeds=[0, 1], ns_cov_cap=1000,
        graph=300, offline_epochs=20, workers=2, expected_min=12),
    "full": dict(
        seeds=[0, 1, 2, 3, 4],
        agent_caps={c: 75000 for c in CONFIGS},
        eps_seeds=[0],
        eps_caps={("three_objects", "27"): 1500, ("three_objects", "75"): 1500, ("six_objects", "27"): 1000,
                  ("six_objects", "75"): 1000, ("eight_objects", "27"): 600, ("eight_objects", "75"): 600},
        # The paper's method to the paper's rule everywhere: 5 seeds on 3 objects, 3 on 6 and 8.
        paper_seeds={**{c: [0, 1, 2, 3, 4] for c in THREE}, **{c: [0, 1, 2] for c in CONFIGS if c not in THREE}},
        paper_caps={c: 75000 for c in CONFIGS},
        paper_own_seeds=[0, 1, 2, 3, 4], paper_own_caps={c: 75000 for c in THREE},
        ablation_seeds=[0, 1, 2, 3, 4], ablation_caps={("three_objects", "27"): 2500, ("three_objects", "75"): 4000},
        u_seeds=[0, 1, 2, 3, 4], u_caps={c: 75000 for c in THREE},
        silence_seeds=[0, 1, 2, 3, 4], silence_caps={c: 75000 for c in THREE},
        ns_paper_seeds=[0, 1, 2, 3, 4], ns_paper_cap=10000,
        baseline_seeds=[0, 1, 2, 3, 4], baseline_cap=75000, run_budget_s=None, gen_count=100, gen_seed=1234,
        ns_interactions=1500, ns_cases=51, ns_seed=4321, ns_scene="three_objects", ns_cov_seeds=[0, 1, 2, 3, 4],
        ns_cov_cap=1500, graph=300, offline_epochs=3000, workers=2, expected_min=300),  # 8-14 CPU hours
}
# CPU time per interaction measured here (benchmarks/bench_paper_cost.py, docs/bench/paper_cost.json: Intel
# Xeon, one torch thread, process CPU time), for the run-time estimate; wall time is this over the share of
# a core a worker gets.
CPU_S = {"three_objects": 0.024, "six_objects": 0.040, "eight_objects": 0.055}  # ours (5 DQN updates)
PAPER_CPU_S = {"three_objects": 0.013, "six_objects": 0.016, "eight_objects": 0.020}  # the paper's method
SPEED = {s: 1 / v for s, v in CPU_S.items()}  # interactions per CPU second (bench_table1 reads it)
PAPER_SPEEDUP = 2.5  # older reports' guess of the paper's method against ours, kept for bench_table1


# What runs beside our agent. The paper's method is the `paper` preset (core/presets.py); the graph can
# only run it with the DQN's own encoder, which is the second paper column. Each ablation is our agent
# with exactly one change (one idea: two fields where one idea needs both), named by its label.
PAPER_KIND = "paper_method"
PAPER_OWN_KIND = "paper_method_own_encoder"
ABLATION = "agent_relu_no_penalty"  # the name older reports used for the same ablation
ABLATIONS = {
    "abl_softmax": ("the paper's softmax: over each (i, r)'s |A| actions, no factor n",
                    {"dqn.normalize": "action", "dqn.scale_by_count": False}),
    "abl_fixed_u": (f"U fixed at {_u_label(PAPER_U)} (the paper preset's) instead of the running max",
                    {"motivator.upper_bound": "fixed", "motivator.fixed_value": PAPER_U}),
    "abl_one_update": ("1 DQN update per interaction instead of 5", {"dqn.updates_per_step": 1}),
    "abl_uniform": ("uniform batches: no newest sample in every batch",
                    {"dqn.include_latest": False, "predictor.include_latest": False}),
    ABLATION: ("ReLU and no logit penalty (the two guards against a stuck softmax off)",
               {"dqn.logit_penalty": 0.0, "dqn.activation": "relu"}),
    "abl_init": ("Q head initialised at PyTorch's default (std 1 x) instead of zero", {"dqn.init_logit_std": 1.0}),
    "abl_encoder": ("the DQN on the predictor's relation encoder (the paper's)", {"dqn.encoder": "predictor"}),
    "abl_train_loss": ("predictor trained on the paper's loss in physical units", {"predictor.train_loss": "paper"}),
    "abl_prior": ("no free-flight prior: the decoders predict the whole change (the paper's)",
                  {"predictor.prior": "none"}),
    "abl_contact": ("no contact features: the paper's decoder inputs", {"predictor.contact": "none"}),
    "abl_spin": ("the prior's spheres start each frame rolling instead of the carried spin",
                 {"predictor.prior_spin": "rolling"}),
    "abl_grad_clip": ("no gradient clipping of the predictor (none is mentioned)", {"predictor.grad_clip": 0.0}),
}
# The U-sensitivity of the paper's method (issue 41): the preset with U fixed at each value, and U as the
# plain running max of the loss; the preset's own U is the PAPER_KIND row.
U_KINDS = {
    "paper_u10": ("U = 10", 10.0), "paper_u100": ("U = 100 (the preset's before issue 41)", 100.0),
    "paper_u1e3": ("U = 1e3", 1e3), "paper_u1e4": ("U = 1e4", 1e4), "paper_u1e5": ("U = 1e5", 1e5),
    "paper_u_inf": ("U = the largest float64 (every R is exactly 0 in float32)", U_INFINITY),
    "paper_u_running_max": ("U = the running max of the loss (no outlier cap)", None),
}


def u_overrides(kind: str) -> dict:
    """The paper preset's overrides for a U-sensitivity kind (on top of paper_overrides)."""
    u = U_KINDS[kind][1]
    return {"motivator.upper_bound": "running_max"} if u is None else {"motivator.upper_bound": "fixed",
                                                                       "motivator.fixed_value": u}


# The paper's silences filled the other way, each one change from the preset (3-object configurations).
# A value is the overrides, or a function of the object count N for those that scale with it.
SILENCES = {
    "paper_batch_per_object": ("DQN batch 1024 per object (1024 N in total) instead of 1024 in total, split over "
                               "the objects", lambda n: {"dqn.batch_size": 1024 * n}),
    "paper_buffer_2p5e6": ("prediction buffer 2.5e6 (the paper's) instead of 200,000 as run",
                           {"buffers.prediction_capacity": 2_500_000}),
    "paper_dqn_lr": ("DQN learning rate 1e-4 instead of 1e-3", {"dqn.lr": 1e-4}),
}


def silence_overrides(kind: str, n: int) -> dict:
    v = SILENCES[kind][1]
    return v(n) if callable(v) else dict(v)


NS_KINDS = {"ns_saturating": ("ours: saturating target", {}),
            "ns_clipped": ("the paper's clipped target min(1, R + gamma max Q')", {"dqn.ns_target": "clipped"})}
# The paper's method in the non-stationary problem, gamma as the preset takes it (0.9) and as the DQN paper it
# cites does (0.99, Mnih et al. 2015); overrides on top of paper_overrides.
NS_PAPER_KINDS = {"ns_paper": ("the paper's method, gamma 0.9 (the preset)", {}),
                  "ns_paper_gamma": ("the paper's method, gamma 0.99", {"dqn.gamma": 0.99})}
NS_ALL = {**NS_KINDS, **NS_PAPER_KINDS}
NS_ROLLOUT_KINDS = ("nonstationary", "nonstationary_paper")  # the rollout test: ours, the paper's method
TABLE_KINDS = ("agent", PAPER_KIND, PAPER_OWN_KIND, "epsilon_greedy", "random", "ucb1", "sweep", *ABLATIONS,
               *U_KINDS, *SILENCES)
LOOP_KINDS = ("agent", PAPER_KIND, PAPER_OWN_KIND, "epsilon_greedy", *ABLATIONS, *U_KINDS, *SILENCES, *NS_ALL,
              *NS_ROLLOUT_KINDS)  # full learning loop


def paper_overrides(graph: bool = False) -> dict:
    from intuphys_agent.core.presets import preset_overrides

    out = preset_overrides("paper", graph=graph)
    # 200,000 as run (agent_job): never reached below 75000 interactions (one transition each), and the draws
    # are those of 2.5e6 (uniform over the filled part); the silence paper_buffer_2p5e6 runs the paper's size.
    out.pop("buffers.prediction_capacity")  # agent_job's 200,000 instead
    return out
