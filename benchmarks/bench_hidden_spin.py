#!/usr/bin/env python3
"""How much of the non-stationary rollouts' ground truth the predictor's state cannot see: the spheres' spin.

    python benchmarks/bench_hidden_spin.py [--json docs/bench/hidden_spin.json]

The predictor's state is the paper's (Eq. 1): position and velocity, no angular velocity. On the floor a
sphere whose contact point slips is decelerated by friction (mu g = 2.45 m/s^2 along the slip, 0.082 m/s
per frame) until it rolls, and a rolling one is not, so two states that differ only in spin move apart.
This takes bench_transfer's 51 rollout cases (the same seed, the same pushes) and reruns pybullet from
each case's start with its true spin (a check: the replay must be the ground truth), with the spin of a
sphere rolling at its velocity (what the free-flight prior assumes), and with no spin. Each row is the
ground truth's distance from itself under another spin: what no (position, velocity) model can resolve
from the start state alone. It also gives how much the start states slip.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

from common import machine, write_json

ROOT = pathlib.Path(__file__).resolve().parents[1]

NS_SEED = 4321  # bench_transfer's rollout cases
HORIZONS = (1, 2, 4, 10, 15, 30, 45)


def slip(vel, spin, radii):
    """[.., N] m/s horizontal speed of each sphere's contact point with the floor."""
    r = np.asarray(radii, np.float64)
    contact = np.asarray(vel) + np.cross(np.asarray(spin), np.stack([0 * r, 0 * r, -r], -1))
    return np.linalg.norm(contact[..., :2], axis=-1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=51)
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "hidden_spin.json"), help="'' for none")
    args = ap.parse_args(argv)

    from intuphys_agent import evaluation as ev
    from intuphys_agent.core.physics import rolling_spin

    cases = ev.nonstationary_cases("three_objects", args.cases, NS_SEED, "9")
    r = cases.radii
    variants = {"true spin (replay check)": cases.start_spin,
                "rolling at its velocity": rolling_spin(cases.start_vel, r),
                "no spin": np.zeros_like(cases.start_spin)}
    rows = {}
    for name, spins in variants.items():
        pos, _, _ = ev.pybullet_frames(cases.scene, cases.start_pos, cases.start_vel, spins, cases.forces,
                                       cases.true_pos.shape[1])  # pos: [C, T, N, 3]
        e = np.linalg.norm(pos - cases.true_pos, axis=-1).mean(-1)  # [C, T]: mean over spheres
        rows[name] = {"pos_err_m": [float(e[:, h - 1].mean()) for h in HORIZONS],
                      "pos_err_median_m": [float(np.median(e[:, h - 1])) for h in HORIZONS]}
    speed = np.linalg.norm(cases.start_vel[..., :2], axis=-1)  # [C, N]
    s = slip(cases.start_vel, cases.start_spin, r)  # [C, N]
    moving = speed > 0.05
    starts = {"spheres": int(s.size), "moving_fraction": float(moving.mean()),
              "slip_moving_median_ms": float(np.median(s[moving])),
              "speed_moving_median_ms": float(np.median(speed[moving])),
              "slipping_fraction_of_moving": float((s[moving] > 0.1).mean())}

    print(f"{machine()}; {len(cases)} rollout cases (seed {NS_SEED}), 3 objects")
    print(f"start states: {starts['moving_fraction']:.0%} of spheres moving (> 5 cm/s); of those "
          f"{starts['slipping_fraction_of_moving']:.0%} slip by > 0.1 m/s, median slip "
          f"{starts['slip_moving_median_ms']:.2f} m/s at median speed {starts['speed_moving_median_ms']:.2f} m/s")
    print("ground truth from the same start with another spin: mean distance from the true trajectory [m], all spheres")
    print("| spin at the start | " + " | ".join(f"h={h}" for h in HORIZONS) + " |")
    print("|---|" + "---|" * len(HORIZONS))
    for name, row in rows.items():
        print(f"| {name} | " + " | ".join(f"{v:.4f}" for v in row["pos_err_m"]) + " |")
    if args.json:
        write_json(args.json, "bench_hidden_spin", args, {"horizons": list(HORIZONS), "cases": len(cases),
                                                          "ns_seed": NS_SEED, "starts": starts, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
