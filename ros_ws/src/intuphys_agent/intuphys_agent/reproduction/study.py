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


# Profiles. *_caps: interaction cap per (scene, actions) (never above 75000, the paper's); *_seeds: seeds
# per (scene, actions) (a list: the same for every configuration); run_budget_s: wall-clock guard of one
# run (a run it stops is reported as such, with the coverage it had). The full profile runs our agent and
# the paper's method to the paper's cap where a 2-vCPU machine allows; the other loop runs get caps sized
# for it, and their cells say so.
THREE = [("three_objects", "27"), ("three_objects", "75")]
PROFILES = {
    "tiny": dict(
        seeds=[0], agent_caps={c: 12 for c in CONFIGS}, eps_seeds=[0], eps_caps={c: 8 for c in CONFIGS},
        paper_seeds=[0], paper_caps={c: 8 for c in CONFIGS}, paper_own_seeds=[0], paper_own_caps={c: 8 for c in THREE},
        ablation_seeds=[0], ablation_caps={c: 8 for c in THREE[:1]},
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
        baseline_seeds=[0, 1, 2, 3, 4], baseline_cap=75000, run_budget_s=150, gen_count=100, gen_seed=1234,
        ns_interactions=400, ns_cases=51, ns_seed=4321, ns_scene="three_objects", ns_cov_seeds=[0, 1], ns_cov_cap=1000,
        graph=300, offline_epochs=20, workers=2, expected_min=8),
    "full": dict(
        seeds=[0, 1, 2, 3, 4],
        agent_caps={c: 75000 for c in CONFIGS},
        eps_seeds=[0],
        eps_caps={("three_objects", "27"): 1500, ("three_objects", "75"): 1500, ("six_objects", "27"): 1000,
                  ("six_objects", "75"): 1000, ("eight_objects", "27"): 600, ("eight_objects", "75"): 600},
        # The paper's method: 5 seeds to the paper's cap on 3 objects; 3 seeds, capped, on 6 and 8
        # (it runs faster per interaction than ours, but needs many times the interactions).
        paper_seeds={**{c: [0, 1, 2, 3, 4] for c in THREE}, **{c: [0, 1, 2] for c in CONFIGS if c not in THREE}},
        paper_caps={**{c: 75000 for c in THREE}, ("six_objects", "27"): 10000, ("six_objects", "75"): 10000,
                    ("eight_objects", "27"): 6000, ("eight_objects", "75"): 6000},
        paper_own_seeds=[0, 1, 2, 3, 4], paper_own_caps={c: 75000 for c in THREE},
        ablation_seeds=[0, 1, 2, 3, 4], ablation_caps={("three_objects", "27"): 2500, ("three_objects", "75"): 4000},
        baseline_seeds=[0, 1, 2, 3, 4], baseline_cap=75000, run_budget_s=1800, gen_count=100, gen_seed=1234,
        ns_interactions=1500, ns_cases=51, ns_seed=4321, ns_scene="three_objects", ns_cov_seeds=[0, 1, 2, 3, 4],
        ns_cov_cap=1500, graph=300, offline_epochs=3000, workers=2, expected_min=90),  # 87 min, 2026-12-15b
}
# Interactions per second measured here (2 vCPUs, two runs side by side: 2026-12-14, AMD EPYC, 3-object
# 27-action 65/s, 6-object 35/s, 8-object 75-action 17/s; 2026-12-15, Intel Xeon, the paper's method
# ~125/s on 3 objects and ~43/s on 6 and 8), for the run-time estimate.
SPEED = {"three_objects": 50.0, "six_objects": 25.0, "eight_objects": 16.0}
PAPER_SPEEDUP = 2.5  # the paper's method: one DQN update per interaction instead of five


# What runs beside our agent. The paper's method is the `paper` preset (core/presets.py); the graph can
# only run it with the DQN's own encoder, which is the second paper column. Each ablation is our agent
# with exactly one change (one idea: two fields where one idea needs both), named by its label.
PAPER_KIND = "paper_method"
PAPER_OWN_KIND = "paper_method_own_encoder"
ABLATION = "agent_relu_no_penalty"  # the name older reports used for the same ablation
ABLATIONS = {
    "abl_softmax": ("the paper's softmax: over each (i, r)'s |A| actions, no factor n",
                    {"dqn.normalize": "action", "dqn.scale_by_count": False}),
    "abl_fixed_u": ("U fixed at 100 instead of the running max", {"motivator.upper_bound": "fixed",
                                                                  "motivator.fixed_value": 100.0}),
    "abl_one_update": ("1 DQN update per interaction instead of 5", {"dqn.updates_per_step": 1}),
    "abl_uniform": ("uniform batches: no newest sample in every batch",
                    {"dqn.include_latest": False, "predictor.include_latest": False}),
    ABLATION: ("ReLU and no logit penalty (the two guards against a stuck softmax off)",
               {"dqn.logit_penalty": 0.0, "dqn.activation": "relu"}),
    "abl_init": ("Q head initialised at PyTorch's default (std 1 x) instead of zero", {"dqn.init_logit_std": 1.0}),
    "abl_encoder": ("the DQN on the predictor's relation encoder (the paper's)", {"dqn.encoder": "predictor"}),
    "abl_train_loss": ("predictor trained on the paper's loss in physical units", {"predictor.train_loss": "paper"}),
}
NS_KINDS = {"ns_saturating": ("ours: saturating target", {}),
            "ns_clipped": ("the paper's clipped target min(1, R + gamma max Q')", {"dqn.ns_target": "clipped"})}
TABLE_KINDS = ("agent", PAPER_KIND, PAPER_OWN_KIND, "epsilon_greedy", "random", "ucb1", "sweep", *ABLATIONS)
LOOP_KINDS = ("agent", PAPER_KIND, PAPER_OWN_KIND, "epsilon_greedy", *ABLATIONS, *NS_KINDS)  # full learning loop


def paper_overrides(graph: bool = False) -> dict:
    from intuphys_agent.core.presets import preset_overrides

    out = preset_overrides("paper", graph=graph)
    out.pop("buffers.prediction_capacity")  # the runs' buffer size below (memory), never reached
    return out
