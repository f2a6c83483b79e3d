"""A predictor's errors on those sets: one frame, rollouts over many frames, the parts of a
rollout's error, and the transfer residuals, beside two baselines (no change, free flight)."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from intuphys_agent.core import physics

from .sets import HORIZONS, EvalSet, RolloutCases, TransferSet, pybullet_frames, spin_to_roll


def one_frame_errors(predictor, evalset: EvalSet) -> dict:
    """Mean 1-frame errors of a core.predictor.Predictor on an EvalSet.

    pos_err_m / vel_err_ms: mean over experiments and over every object of the scene of
    ||predicted - true|| (position [m], velocity [m/s]); *_pushed: over the objects given a non-zero
    force only (the 27 and 9 action sets contain the zero force, so a focus object may be left still)."""
    ppos, pvel = predictor.predict(evalset.before_pos, evalset.before_vel, evalset.forces, frames=1)
    ep = np.linalg.norm(ppos - evalset.after_pos, axis=-1)  # [B, N]
    ev = np.linalg.norm(pvel - evalset.after_vel, axis=-1)
    pushed = np.any(evalset.forces != 0, axis=-1)
    return {"pos_err_m": float(ep.mean()), "vel_err_ms": float(ev.mean()),
            "pos_err_pushed_m": float(ep[pushed].mean()), "vel_err_pushed_ms": float(ev[pushed].mean()),
            "pos_err_sd_m": float(ep.mean(1).std()), "vel_err_sd_ms": float(ev.mean(1).std()),
            "experiments": len(evalset)}


def batch_errors(predictor, batch) -> dict:
    """Mean 1-frame errors on a PredictionBatch of single-focus transitions (e.g. a validation split):
    the paper's loss terms (focus and relation objects, Predictor.loss), every object (rollout), and the
    pushed sphere (the focus object of the transitions with a non-zero force: transfer_errors' *_pushed
    figure, so the two compare like with like; None when every force is zero)."""
    info = predictor.loss(batch)
    b = np.arange(len(batch.focus))
    forces = np.zeros_like(batch.before_pos)
    forces[b, batch.focus] = batch.force
    # one frame from the transitions' own start spins (PredictionBatch.before_roll; prior_spin 'carried')
    ppos, pvel = (a[:, 0] for a in predictor.rollout(batch.before_pos, batch.before_vel, forces, 1,
                                                      batch.before_roll))
    ep = np.linalg.norm(ppos - batch.after_pos, axis=-1)  # [B, N]
    ev = np.linalg.norm(pvel - batch.after_vel, axis=-1)
    pushed = np.any(np.asarray(batch.force) != 0, axis=-1)  # the 27 and 9 action sets hold the zero force
    return {"pos_err_m": float(info.pos_err.mean()), "vel_err_ms": float(info.vel_err.mean()),
            "pos_err_all_m": float(ep.mean()), "vel_err_all_ms": float(ev.mean()),
            "pos_err_pushed_m": float(ep[b, batch.focus][pushed].mean()) if pushed.any() else None,
            "vel_err_pushed_ms": float(ev[b, batch.focus][pushed].mean()) if pushed.any() else None,
            "pushed": int(pushed.sum()), "loss": float(info.loss.mean()), "transitions": int(len(batch.focus))}


def interpenetrating(pos: np.ndarray, radii: np.ndarray, tolerance: float) -> np.ndarray:
    """[...] bool: any pair of spheres with centre distance < r_i + r_j - tolerance (pos [..., N, 3])."""
    d = np.linalg.norm(pos[..., :, None, :] - pos[..., None, :, :], axis=-1)  # [..., N, N]
    limit = radii[:, None] + radii[None, :] - tolerance
    n = len(radii)
    iu = np.triu_indices(n, 1)
    return np.any(d[..., iu[0], iu[1]] < limit[iu], axis=-1)


def rollout_errors(predictor, cases: RolloutCases, horizons: Sequence[int] = HORIZONS,
                   tolerance: float = 0.005) -> dict:
    """Roll the predictor out from each case (push in frame 1 only, as Predictor.predict does) and
    compare with the ground truth at each horizon; plus interpenetration rates."""
    t_max = max(horizons)
    pos, vel = cases.start_pos.copy(), cases.start_vel.copy()
    if hasattr(predictor, "rollout"):  # a core Predictor: its own rollout, which carries the prior's spin
        pred_p, pred_v = predictor.rollout(pos, vel, cases.forces, t_max)  # [C, T, N, 3] each
    else:  # a reference model: frame by frame
        zero = np.zeros_like(cases.forces)
        pred_p, pred_v = [], []
        for t in range(t_max):
            pos, vel = predictor.predict(pos, vel, cases.forces if t == 0 else zero, frames=1)
            pred_p.append(pos)
            pred_v.append(vel)
        pred_p = np.stack(pred_p, 1)  # [C, T, N, 3]
        pred_v = np.stack(pred_v, 1)
    tp, tv = cases.true_pos[:, :t_max], cases.true_vel[:, :t_max]
    ep = np.linalg.norm(pred_p - tp, axis=-1)  # [C, T, N]
    ev = np.linalg.norm(pred_v - tv, axis=-1)
    focus = np.argmax(np.any(cases.forces != 0, axis=-1), axis=-1)  # [C]
    c = np.arange(len(cases))
    pred_pen = interpenetrating(pred_p, cases.radii, tolerance)  # [C, T]
    true_pen = interpenetrating(tp, cases.radii, tolerance)
    out = {"horizons": list(map(int, horizons)), "cases": len(cases), "tolerance_m": tolerance,
           "pos_err_m": [], "pos_err_sd_m": [], "vel_err_ms": [], "pos_err_focus_m": [],
           "interpenetration_pred": [], "interpenetration_true": []}
    for h in horizons:
        e = ep[:, h - 1].mean(1)  # per case, mean over objects
        out["pos_err_m"].append(float(e.mean()))
        out["pos_err_sd_m"].append(float(e.std()))
        out["vel_err_ms"].append(float(ev[:, h - 1].mean()))
        out["pos_err_focus_m"].append(float(ep[c, h - 1, focus].mean()))
        out["interpenetration_pred"].append(float(pred_pen[:, h - 1].mean()))
        out["interpenetration_true"].append(float(true_pen[:, h - 1].mean()))
    out["interpenetration_pred_all_frames"] = float(pred_pen.mean())
    out["interpenetration_true_all_frames"] = float(true_pen.mean())
    out["cases_with_pred_interpenetration"] = float(pred_pen.any(1).mean())
    return out


def _mean_pos_err(pred_p, true_p, horizons) -> list[float]:
    e = np.linalg.norm(pred_p - true_p, axis=-1).mean(-1)  # [C, T]: mean over the spheres
    return [float(e[:, h - 1].mean()) for h in horizons]


def rollout_parts(predictor, cases: RolloutCases, horizons: Sequence[int] = HORIZONS) -> dict:
    """Where a core Predictor's rollout error comes from, on the cases rollout_errors uses (all spheres,
    position [m], mean over spheres and cases, at each horizon):
    'first_frame_only': pybullet continued from the predictor's frame-1 state (with pybullet's own spin
    at frame 1): the error if only the push's frame, where the collision starts, were predicted;
    'after_first_frame': the predictor rolled out from pybullet's frame-1 state, carrying pybullet's spin
    there (prior_spin 'carried'; the others read no spin): the error of the later frames alone.
    The two need not add up to the whole rollout's error; each is 0 where its part is exact."""
    t_max = max(horizons)
    _, _, spin1 = pybullet_frames(cases.scene, cases.start_pos, cases.start_vel, cases.start_spin, cases.forces, 1)
    spin1 = spin1[:, 0]  # [C, N, 3] rad/s: the true spin after the push's frame
    pred_p, pred_v = predictor.rollout(cases.start_pos, cases.start_vel, cases.forces, 1)  # [C, 1, N, 3] each
    cont_p, _, _ = pybullet_frames(cases.scene, pred_p[:, 0], pred_v[:, 0], spin1, None, t_max - 1)
    first_only = np.concatenate([pred_p, cont_p], 1)  # [C, T, N, 3]
    p1, v1 = cases.true_pos[:, 0], cases.true_vel[:, 0]  # [C, N, 3]: the true state at frame 1
    later_p, _ = predictor.rollout(p1, v1, np.zeros_like(p1), t_max - 1, roll=spin_to_roll(spin1, cases.radii))
    after_first = np.concatenate([p1[:, None], later_p], 1)  # [C, T, N, 3]
    tp = cases.true_pos[:, :t_max]
    return {"horizons": list(map(int, horizons)), "first_frame_only_pos_err_m": _mean_pos_err(first_only, tp, horizons),
            "after_first_frame_pos_err_m": _mean_pos_err(after_first, tp, horizons)}


# ---------------------------------------------------------------------------- evaluating on transfer sets
def predictor_for_scene(predictor, initial_position, radii, masses):
    """The same trained weights on another scene: a new core Predictor whose Featurizer is built for that
    scene (its resting positions as the object-centric origin, its radii and masses) and whose network is
    built for its object count. GraphPhysicsNetwork's weights do not depend on the count (the MLPs act
    per pair and the decoders sum over partners), so the state dict loads for any N >= 2."""
    from intuphys_agent.core.features import Featurizer
    from intuphys_agent.core.predictor import Predictor

    fz = Featurizer(initial_position, radii, masses, predictor.featurizer.scales)
    out = Predictor(fz, predictor.config)
    out.net.load_state_dict(predictor.net.state_dict())
    out.net.eval()
    return out


def model_for_set(model, tset: TransferSet, origin: str = "scene"):
    """The model that predicts `tset`: reference models (for_scene) and trained core Predictors rebuilt for
    the set's scene; origin 'trained' keeps a Predictor's own Featurizer (its training scene's origin,
    radii and masses), which needs the same object count."""
    if hasattr(model, "for_scene"):
        return model.for_scene(tset.initial_position, tset.radii, tset.masses)
    if origin == "trained":
        if model.num_objects != len(tset.radii):
            raise ValueError("origin 'trained' needs the training scene's object count")
        return model
    if origin != "scene":
        raise ValueError(f"origin must be 'scene' or 'trained', got {origin!r}")
    return predictor_for_scene(model, tset.initial_position, tset.radii, tset.masses)


def transfer_residuals(model, tset: TransferSet, origin: str = "scene") -> dict:
    """Per-push errors of a model on a TransferSet (numpy arrays): position / velocity error and the true
    change of the pushed sphere ([B]) and of every sphere ([B, N]). Only model.predict is called."""
    m = model_for_set(model, tset, origin)
    ppos, pvel = m.predict(tset.before_pos, tset.before_vel, tset.forces, frames=1)
    ep = np.linalg.norm(ppos - tset.after_pos, axis=-1)  # [B, N]
    ev = np.linalg.norm(pvel - tset.after_vel, axis=-1)
    dp = np.linalg.norm(tset.after_pos - tset.before_pos, axis=-1)
    dv = np.linalg.norm(tset.after_vel - tset.before_vel, axis=-1)
    b = np.arange(len(tset))
    return {"pos": ep, "vel": ev, "dpos": dp, "dvel": dv,
            "pos_pushed": ep[b, tset.focus], "vel_pushed": ev[b, tset.focus],
            "dpos_pushed": dp[b, tset.focus], "dvel_pushed": dv[b, tset.focus]}


def summarize_residuals(parts: Sequence[dict]) -> dict:
    """Pooled figures over the pushes of one or more sets (e.g. every layout of a group): mean errors of the
    pushed sphere and of all spheres [m, m/s], and relative errors (sum of errors / sum of true changes)."""
    cat = {k: np.concatenate([np.ravel(p[k]) for p in parts]) for k in parts[0]}
    out = {"pushes": int(sum(len(p["pos_pushed"]) for p in parts))}
    for who, suffix in (("pushed", "_pushed"), ("all", "")):
        for q, dq, unit in (("pos", "dpos", "m"), ("vel", "dvel", "ms")):
            e, d = cat[q + suffix], cat[dq + suffix]
            out[f"{q}_{who}_{unit}"] = float(e.mean())
            out[f"{q}_{who}_median_{unit}"] = float(np.median(e))
            out[f"{q}_{who}_rel"] = float(e.sum() / max(d.sum(), 1e-12))
            out[f"motion_{q}_{who}_{unit}"] = float(d.mean())
    return out


def transfer_errors(model, sets: Sequence[TransferSet], origin: str = "scene") -> dict:
    """summarize_residuals over a group of TransferSets."""
    return summarize_residuals([transfer_residuals(model, s, origin) for s in sets])


# ---------------------------------------------------------------------------- reference models
class NoChange:
    """Reference: predicts that nothing moves (zero change of every sphere)."""

    def for_scene(self, initial_position, radii, masses) -> "NoChange":
        return self

    def predict(self, pos, vel, forces, frames: int = 1):
        return np.array(pos, np.float64), np.array(vel, np.float64)


class FreeFlight:
    """Reference: impulse / mass and the floor, no sphere-sphere contacts (core.physics.free_flight: each
    sphere alone on the plane, pybullet's order of a step, Coulomb floor friction towards rolling); with
    `damping` physics.DAMPING also pybullet's velocity damping, so that what is left is the contacts."""

    def __init__(self, radii=None, masses=None, friction: float = physics.FRICTION, damping: float = 0.0):
        self.radii = None if radii is None else np.asarray(radii, np.float64)
        self.masses = None if masses is None else np.asarray(masses, np.float64)
        self.friction = float(friction)
        self.damping = float(damping)

    def for_scene(self, initial_position, radii, masses) -> "FreeFlight":
        return FreeFlight(radii, masses, self.friction, self.damping)

    def predict(self, pos, vel, forces, frames: int = 1):
        return physics.free_flight(pos, vel, forces, self.radii, self.masses, frames, self.friction,
                                   damping=self.damping)
