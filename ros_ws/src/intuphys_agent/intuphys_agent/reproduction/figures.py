"""The figures of the report (PNG, matplotlib's Agg backend): coverage curves per scene, the
prediction error against the number of focus objects, the non-stationary rollouts."""
from __future__ import annotations

import pathlib

import numpy as np

from .study import PAPER_KIND, PAPER_OWN_KIND, PAPER_TABLE1, SCENE_LABEL, SCENES, K_of


def figures(results: dict, out: pathlib.Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    colors = {"agent": "C0", PAPER_KIND: "C5", PAPER_OWN_KIND: "C6", "epsilon_greedy": "C1", "random": "C2",
              "ucb1": "C3", "sweep": "C4"}
    labels = {"agent": "agent (ours)", PAPER_KIND: "the paper's method", PAPER_OWN_KIND: "paper's method, own encoder",
              "epsilon_greedy": "epsilon-greedy DQN", "random": "uniform random", "ucb1": "UCB1",
              "sweep": "tabular sweep"}
    for scene in SCENES:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for ax, actions in zip(axes, ("27", "75")):
            K = K_of(scene, actions)
            for kind in colors:
                rs = [r for r in results["runs"] if r.get("kind") == kind and r["scene"] == scene
                      and r["actions"] == actions and "curve" in r]
                for j, r in enumerate(rs):
                    c = np.array(r["curve"])
                    ax.plot(c[:, 0], c[:, 1], color=colors[kind], alpha=0.8, lw=1.2,
                            label=f"{labels[kind]} ({len(rs)} seeds)" if j == 0 else None)
            ax.axvline(K, color="k", ls=":", lw=1, label=f"K = {K}")
            p = PAPER_TABLE1[(scene, actions)]
            ax.axvline(p["interactions"], color="grey", ls="--", lw=1, label="paper (Table 1)")
            ax.set_xscale("log")
            ax.set_xlabel("interactions")
            ax.set_ylabel("action coverage")
            ax.set_ylim(-0.02, 1.02)
            ax.set_title(f"{SCENE_LABEL[scene]} scene, {actions} actions")
            ax.legend(fontsize=7, loc="upper left")
        fig.tight_layout()
        name = f"coverage_{scene}.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)
    pe = results["prediction_error"]
    if pe:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for scene, g in pe.items():
            axes[0].errorbar(g["k"], g["pos_err_m"], yerr=g["pos_err_sd_m"], marker="o", capsize=3,
                             label=SCENE_LABEL[scene])
            axes[1].errorbar(g["k"], g["vel_err_ms"], yerr=g["vel_err_sd_ms"], marker="o", capsize=3,
                             label=SCENE_LABEL[scene])
        axes[0].set_ylabel("mean 1-frame position error [m]")
        axes[1].set_ylabel("mean 1-frame velocity error [m/s]")
        for ax in axes:
            ax.set_xlabel("focus objects pushed at once")
            ax.legend()
            ax.grid(alpha=0.3)
        fig.suptitle("Generalization: predictor trained by the agent with one focus object (27 actions)")
        fig.tight_layout()
        fig.savefig(out / "prediction_error.png", dpi=110)
        plt.close(fig)
        names.append("prediction_error.png")
    ns = results.get("nonstationary")
    if ns and "rollout" in ns:
        r = ns["rollout"]
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        axes[0].errorbar(r["horizons"], r["pos_err_m"], yerr=r["pos_err_sd_m"], marker="o", capsize=3,
                         label="all objects")
        axes[0].plot(r["horizons"], r["pos_err_focus_m"], marker="s", label="focus object")
        axes[0].set_xlabel("frames predicted")
        axes[0].set_ylabel("mean position error [m]")
        axes[0].legend()
        axes[0].grid(alpha=0.3)
        axes[1].plot(r["horizons"], r["interpenetration_pred"], marker="o", label="predicted")
        axes[1].plot(r["horizons"], r["interpenetration_true"], marker="s", label="ground truth (pybullet)")
        axes[1].set_xlabel("frames predicted")
        axes[1].set_ylabel(f"fraction of cases interpenetrating (> {r['tolerance_m'] * 1000:.0f} mm)")
        axes[1].set_ylim(-0.02, 1.02)
        axes[1].legend()
        axes[1].grid(alpha=0.3)
        fig.suptitle(f"Non-stationary test: {r['cases']} colliding cases, 9 xy actions, {SCENE_LABEL[ns['scene']]} scene")
        fig.tight_layout()
        fig.savefig(out / "nonstationary.png", dpi=110)
        plt.close(fig)
        names.append("nonstationary.png")
    return names
