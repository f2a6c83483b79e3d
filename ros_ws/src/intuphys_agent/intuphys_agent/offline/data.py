"""Transitions from recordings, and the held-out split: by distinct transition, every copy of a
push on one side."""
from __future__ import annotations

import pathlib
import sys
import warnings
from typing import NamedTuple

import numpy as np

from intuphys_agent.core.predictor import PredictionBatch
from intuphys_agent.recording import TruncatedMcapWarning, is_transition_topic, read_messages


class OfflineDataError(ValueError):
    """Inputs that cannot be trained on; the message names the file."""


def _bag_path(path: pathlib.Path) -> pathlib.Path:
    """A run folder (with recording/), a bag folder or a .mcap file."""
    if path.is_dir() and (path / "recording").is_dir():
        return path / "recording"
    return path


def _simulator_params(path: pathlib.Path) -> dict:
    """The simulator's parameters in the run folder's params.yaml ({} without one)."""
    for params in (path / "params.yaml", path.parent / "params.yaml"):
        if params.is_file():
            try:
                import yaml

                from intuphys_agent.nodes.parameters import read_sections

                # /**/simulator (any namespace) or a bare simulator: key, as older run folders have it.
                return dict(read_sections(yaml.safe_load(params.read_text())).get("simulator", {}))
            except Exception:  # noqa: BLE001 - only labels and the generated set's scene
                return {}
    return {}


def _decode(data: bytes):
    from rclpy.serialization import deserialize_message

    from intuphys_msgs.msg import Transition

    return deserialize_message(data, Transition)


def read_transitions(path, warn=None) -> dict:
    """Arrays of every /transition in one bag: before/after pos, vel [T, N, 3], focus, relation,
    action [T], force [T, 3], scene arrays, and how many messages were truncated away (warnings)."""
    from intuphys_sim.plumbing.conversions import arrays

    given = pathlib.Path(path)
    bag = _bag_path(given)
    if not bag.exists():
        raise OfflineDataError(f"{given}: no such file or directory")
    rows, topics = [], {}
    scene = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TruncatedMcapWarning)
        # Every environment's: /transition, or /env<k>/transition with experiment --envs E > 1.
        for m in read_messages(bag, is_transition_topic):
            if m.type_name and m.type_name != "intuphys_msgs/msg/Transition":
                raise OfflineDataError(f"{bag}: topic {m.topic} has type {m.type_name}, "
                                       "expected intuphys_msgs/msg/Transition")
            try:
                msg = _decode(m.data)
            except Exception as err:  # noqa: BLE001
                raise OfflineDataError(f"{bag}: a /transition message at log time {m.log_time_ns} ns "
                                       f"does not decode as intuphys_msgs/msg/Transition ({err})") from None
            b, a = arrays(msg.before), arrays(msg.after)
            if scene is None:
                scene = {"initial_position": b["initial_position"], "radii": b["radius"], "masses": b["mass"]}
            elif len(b["radius"]) != len(scene["radii"]):
                raise OfflineDataError(f"{bag}: transitions of scenes with different object counts")
            c = msg.command
            topics[m.topic] = topics.get(m.topic, 0) + 1
            rows.append((b["position"], b["velocity"], a["position"], a["velocity"], c.focus, c.relation, c.action,
                         (c.force.x, c.force.y, c.force.z)))
    notes = [str(w.message) for w in caught if issubclass(w.category, TruncatedMcapWarning)]
    for note in notes:
        (warn or (lambda s: print(f"warning: {s}", file=sys.stderr)))(note)
    if not rows:
        raise OfflineDataError(f"{bag}: no /transition (or /env<k>/transition) messages (not a recording of the "
                               "intuphys graph?)")
    bp, bv, ap, av, fo, re, ac, fc = zip(*rows)
    sim = _simulator_params(given if given.is_dir() else given.parent)
    return {"path": str(bag), "scene_name": sim.get("scene"), "max_force": sim.get("max_force"),
            "before_pos": np.stack(bp), "before_vel": np.stack(bv), "after_pos": np.stack(ap),
            "after_vel": np.stack(av), "focus": np.array(fo, np.int64), "relation": np.array(re, np.int64),
            "action": np.array(ac, np.int64), "force": np.array(fc, np.float64), "scene": scene,
            "truncated": bool(notes), "topics": topics}


def load_transitions(paths, warn=None) -> tuple[PredictionBatch, dict, list[dict]]:
    """All transitions of several bags of one scene: (batch, scene arrays, per-bag info)."""
    parts, infos, scene = [], [], None
    for p in paths:
        d = read_transitions(p, warn)
        if scene is None:
            scene = d["scene"]
        elif not (len(d["scene"]["radii"]) == len(scene["radii"])
                  and np.allclose(d["scene"]["initial_position"], scene["initial_position"], atol=1e-6)
                  and np.allclose(d["scene"]["radii"], scene["radii"])
                  and np.allclose(d["scene"]["masses"], scene["masses"])):
            raise OfflineDataError(f"{d['path']}: recorded in a different scene than {infos[0]['path']}")
        parts.append(d)
        infos.append({"path": d["path"], "transitions": len(d["focus"]), "truncated": d["truncated"],
                      "scene_name": d["scene_name"], "max_force": d.get("max_force"), "topics": d["topics"]})
    cat = {k: np.concatenate([d[k] for d in parts]) for k in
           ("before_pos", "before_vel", "after_pos", "after_vel", "focus", "relation", "force")}
    batch = PredictionBatch(cat["before_pos"], cat["before_vel"], cat["after_pos"], cat["after_vel"], cat["focus"],
                            cat["relation"], cat["force"])
    return batch, scene, infos


def subset(batch: PredictionBatch, idx: np.ndarray) -> PredictionBatch:
    return PredictionBatch(*(None if a is None else np.asarray(a)[idx] for a in batch))


def split(batch: PredictionBatch, val_fraction: float, seed: int) -> tuple[PredictionBatch, PredictionBatch]:
    """Random train/validation split of the transitions (seeded); at least one transition on each side.
    Not held out where pushes repeat (the stationary problem): train_offline uses split_held_out."""
    t = len(batch.focus)
    if t < 2:
        raise OfflineDataError(f"need at least 2 transitions to split, got {t}")
    perm = np.random.default_rng(seed).permutation(t)
    n_val = min(t - 1, max(1, int(round(val_fraction * t))))
    return subset(batch, np.sort(perm[n_val:])), subset(batch, np.sort(perm[:n_val]))


KEY_DECIMALS = 6  # distinct-transition key: 1e-6 m, m/s, N (see the module docstring)


MIN_DISTINCT = 25  # fewer distinct transitions than this: none held out, a fixed budget instead


def transition_keys(batch: PredictionBatch) -> np.ndarray:
    """[T] int64: the distinct transition of each transition, numbered 0..D-1 in the order they first occur.

    Two transitions are one distinct transition when their before-states (every sphere's position and
    velocity), focus object and force agree after rounding to KEY_DECIMALS: bit-equal values always
    agree (a stationary reset restores the same bits), and float noise below 1e-6 does too. The
    relation object and the after-state are not part of it (the after-state is what is predicted)."""
    t = len(batch.focus)
    if t == 0:
        return np.zeros(0, np.int64)

    def rounded(a):  # + 0.0: -0.0 and 0.0 are one value
        return np.round(np.asarray(a, np.float64).reshape(t, -1), KEY_DECIMALS) + 0.0

    rows = np.concatenate([np.asarray(batch.focus, np.float64).reshape(t, 1), rounded(batch.force),
                           rounded(batch.before_pos), rounded(batch.before_vel)], axis=1)
    _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    rank = np.empty(len(first), np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    return rank[np.ravel(inverse)]


class HeldOutSplit(NamedTuple):
    """A train/validation split by distinct transition (split_held_out)."""

    train: PredictionBatch
    val: PredictionBatch | None  # None: too few distinct transitions to hold any out
    train_idx: np.ndarray  # [T_train] indices into the recording, in order
    val_idx: np.ndarray  # [T_val]
    distinct: int  # distinct transitions in the recording
    train_distinct: int
    val_distinct: int
    shared_distinct: int  # distinct transitions on both sides (0 by construction; counted, not assumed)
    note: str  # why none is held out ('' when one is)


def split_held_out(batch: PredictionBatch, val_fraction: float, seed: int,
                   min_distinct: int = MIN_DISTINCT) -> HeldOutSplit:
    """`val_fraction` of the distinct transitions (transition_keys; at least one, and at least one left
    to train on), drawn with `seed`, go to the validation set with every copy; the rest, with theirs,
    to the training set. With fewer than `min_distinct` distinct transitions none is held out: every
    transition trains, val is None and `note` says so in one line."""
    t = len(batch.focus)
    keys = transition_keys(batch)
    d = int(keys.max()) + 1 if t else 0
    everything = np.arange(t)
    if d < min_distinct:
        note = (f"{d} distinct transitions ({t} in all): too few to hold any out (fewer than {min_distinct}), so "
                f"no validation error; training on all of them for a fixed budget")
        return HeldOutSplit(batch, None, everything, everything[:0], d, d, 0, 0, note)
    n_val = min(d - 1, max(1, int(round(val_fraction * d))))
    held = np.zeros(d, bool)
    held[np.random.default_rng(seed).permutation(d)[:n_val]] = True
    is_val = held[keys]
    tr_idx, va_idx = everything[~is_val], everything[is_val]
    tr_keys, va_keys = set(keys[tr_idx].tolist()), set(keys[va_idx].tolist())
    return HeldOutSplit(subset(batch, tr_idx), subset(batch, va_idx), tr_idx, va_idx, d, len(tr_keys),
                        len(va_keys), len(tr_keys & va_keys), "")


def held_out_recording(role, batch: PredictionBatch, val_fraction: float = 0.2, seed: int = 0) -> HeldOutSplit:
    """A recorded sequence of transitions (in the order they happened) split by distinct transition
    (split_held_out) for `role`: prior_spin 'carried' takes each transition's start spin from that
    order, before the split."""
    return split_held_out(role.with_spins(batch), val_fraction, seed)


def split_recording(role, batch: PredictionBatch, val_fraction: float = 0.2, seed: int = 0):
    """held_out_recording as (train set, validation set or None), what `fit` takes."""
    s = held_out_recording(role, batch, val_fraction, seed)
    return s.train, s.val


def recordings(run_dir) -> list[pathlib.Path]:
    """A run folder's recordings in the order they were made: recording/, then recording_1/, ... (one per
    --resume session)."""
    def order(p: pathlib.Path) -> int:
        tail = p.name[len("recording_"):]
        return int(tail) if tail.isascii() and tail.isdigit() else 0

    return sorted((p for p in pathlib.Path(run_dir).glob("recording*") if p.is_dir()), key=order)
