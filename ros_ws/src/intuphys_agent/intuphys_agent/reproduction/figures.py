"""The figures of the report (PNG, matplotlib's Agg backend): coverage curves per scene, the
prediction error against the number of focus objects, the non-stationary rollouts."""
from __future__ import annotations

import pathlib

import numpy as np

from .study import PAPER_KIND, PAPER_OWN_KIND, PAPER_TABLE1, SCENE_LABEL, SCENES, THREE, U_KINDS, K_of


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
    styles = (("prediction_error", "-", "o", "ours"), ("prediction_error_paper", "--", "s", "the paper's method"))
    if any(results.get(key) for key, *_ in styles):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for key, ls, marker, who in styles:
            for j, (scene, g) in enumerate(results.get(key, {}).items()):
                for ax, name, sd in ((axes[0], "pos_err_m", "pos_err_sd_m"), (axes[1], "vel_err_ms", "vel_err_sd_ms")):
                    ax.errorbar(g["k"], g[name], yerr=g[sd], marker=marker, ls=ls, capsize=3, color=f"C{j}",
                                label=f"{SCENE_LABEL[scene]}, {who}")
        axes[0].set_ylabel("mean 1-frame position error [m]")
        axes[1].set_ylabel("mean 1-frame velocity error [m/s]")
        for ax in axes:
            ax.set_xlabel("focus objects pushed at once")
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
        fig.suptitle("Generalization: predictors trained with one focus object (27 actions); solid ours, dashed the "
                     "paper's method")
        fig.tight_layout()
        fig.savefig(out / "prediction_error.png", dpi=110)
        plt.close(fig)
        names.append("prediction_error.png")
    runs = [(key, who) for key, who in (("nonstationary", "ours"), ("nonstationary_paper", "the paper's method"))
            if results.get(key) and "rollout" in results[key]]
    if runs:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for j, (key, who) in enumerate(runs):
            r = results[key]["rollout"]
            axes[0].errorbar(r["horizons"], r["pos_err_m"], yerr=r["pos_err_sd_m"], marker="o", capsize=3,
                             color=f"C{j}", label=f"{who}: all objects")
            axes[0].plot(r["horizons"], r["pos_err_focus_m"], marker="s", ls="--", color=f"C{j}",
                         label=f"{who}: focus object")
            axes[1].plot(r["horizons"], r["interpenetration_pred"], marker="o", color=f"C{j}",
                         label=f"{who}: predicted")
        axes[1].plot(r["horizons"], r["interpenetration_true"], marker="s", color="k", label="ground truth (pybullet)")
        axes[0].set_xlabel("frames predicted")
        axes[0].set_ylabel("mean position error [m]")
        axes[0].legend(fontsize=7)
        axes[0].grid(alpha=0.3)
        axes[1].set_xlabel("frames predicted")
        axes[1].set_ylabel(f"fraction of cases interpenetrating (> {r['tolerance_m'] * 1000:.0f} mm)")
        axes[1].set_ylim(-0.02, 1.02)
        axes[1].legend(fontsize=7)
        axes[1].grid(alpha=0.3)
        ns = results[runs[0][0]]
        fig.suptitle(f"Non-stationary test: {r['cases']} colliding cases, 9 xy actions, "
                     f"{SCENE_LABEL[ns['scene']]} scene")
        fig.tight_layout()
        fig.savefig(out / "nonstationary.png", dpi=110)
        plt.close(fig)
        names.append("nonstationary.png")
    # The paper's method's coverage for each U (issue 41's sensitivity table), one colour per U.
    kinds = [PAPER_KIND, *U_KINDS]
    if any(r.get("kind") in U_KINDS for r in results["runs"]):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for ax, (scene, actions) in zip(axes, THREE):
            for j, kind in enumerate(kinds):
                rs = [r for r in results["runs"] if r.get("kind") == kind and r["scene"] == scene
                      and r["actions"] == actions and "curve" in r]
                label = "the preset (the rule's U)" if kind == PAPER_KIND else U_KINDS[kind][0]
                for i, r in enumerate(rs):
                    c = np.array(r["curve"])
                    ax.plot(c[:, 0], c[:, 1], color=f"C{j}", alpha=0.7, lw=1,
                            label=f"{label} ({len(rs)} seeds)" if i == 0 else None)
            ax.set_xscale("log")
            ax.set_xlabel("interactions")
            ax.set_ylabel("action coverage")
            ax.set_ylim(-0.02, 1.02)
            ax.set_title(f"the paper's method, {SCENE_LABEL[scene]} scene, {actions} actions")
            ax.legend(fontsize=6, loc="upper left")
        fig.tight_layout()
        fig.savefig(out / "u_sensitivity.png", dpi=110)
        plt.close(fig)
        names.append("u_sensitivity.png")
    return names
