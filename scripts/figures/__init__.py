"""Every measured figure of README.md and of the documentation pages, made from its committed artefact.

A generated block sits in a page between `<!-- generated:NAME -->` and `<!-- /generated:NAME -->`; its
text, and every number in it, is made by the renderer NAME of BLOCKS from the block's artefact (a report's
results.json or a benchmark's JSON under docs/bench/), and it ends with a line naming that artefact.
scripts/docs_figures.py rewrites the blocks (`--check`: names each stale one);
tests/reproduce/test_readme_figures.py checks them, and that text outside the blocks carries no measured
figure. The renderers are grouped by topic, one module each.
"""

from __future__ import annotations

import pathlib
import re

from . import envs, reproduction, robustness, speed, transfer
from .common import REPORT, ROOT, load, source  # noqa: F401 (the package's face)

# name -> renderer: each block a page keeps. A renderer whose block no page keeps is removed with it.
BLOCKS = {
    # README.md
    "make_run": reproduction.block_make_run,
    "make_test": reproduction.block_make_test,
    "readme_table1": reproduction.block_readme_table1,
    # docs/results/table1.md, docs/design/deviations.md
    "table1": reproduction.block_table1,
    "ablations": reproduction.block_ablations,
    "machines": reproduction.block_machines,
    "prediction": reproduction.block_prediction,
    "ns_target": reproduction.block_ns_target,
    "default_prior": reproduction.block_default_prior,
    "table1_tail": reproduction.block_table1_tail,
    "table1_tune": reproduction.block_table1_tune,
    "paper_u": reproduction.block_paper_u,
    "one_simulator": reproduction.block_one_simulator,
    # docs/results/robustness.md, docs/guide/recording.md
    "graph_repro": robustness.block_graph_repro,
    "flood": robustness.block_flood,
    "soak": robustness.block_soak,
    "live": robustness.block_live,
    "offline": robustness.block_offline,
    "offline_heldout": robustness.block_offline_heldout,
    # docs/results/throughput.md, docs/research/core-speed.md
    "world": speed.block_world,
    "core": speed.block_core,
    "graph_envs": speed.block_graph_envs,
    "one_push": speed.block_one_push,
    "default_one_push": speed.block_default_one_push,
    "dqn_step": speed.block_dqn_step,
    "overlap_workers": speed.block_overlap_workers,
    # docs/research/parallel-environments.md
    "envs_targets": envs.block_envs_targets,
    "envs_tail": envs.block_envs_tail,
    "envs_overlap_amd_1224": lambda: envs.block_envs("docs/bench/envs_overlap_amd_1224.json", "free_flight", True),
    "envs3_workers": lambda: envs.block_envs("docs/bench/envs3_workers.json", "free_flight", True),
    "envs8_e4_seeds6": envs.block_envs8_e4_seeds6,
    # docs/results/transfer.md, docs/research/transfer-prior.md
    "transfer_targets": transfer.block_transfer_targets,
    "transfer_levers": transfer.block_transfer_levers,
    # docs/research/curiosity-data.md
    "transfer_small_budgets": transfer.block_transfer_small_budgets,
    "transfer_data": transfer.block_transfer_data,
    "transfer_reset_jitter": transfer.block_transfer_reset_jitter,
    "transfer_reset_jitter_offline": transfer.block_transfer_reset_jitter_offline,
    "transfer_ns_selectors": transfer.block_transfer_ns_selectors,
    "transfer_75_selectors": transfer.block_transfer_75_selectors,
    # docs/research/zero-shot.md
    "transfer_pair": transfer.block_transfer_pair,
    "default_pair": transfer.block_default_pair,
    "transfer_contact": transfer.block_transfer_contact,
    "default_contact": transfer.block_default_contact,
    "transfer_counts": transfer.block_transfer_counts,
    "default_pair_contact": transfer.block_default_pair_contact,
    "transfer_offline": transfer.block_transfer_offline,
    "transfer_offline_control": transfer.block_transfer_offline_control,
    # docs/research/rollouts.md
    "hidden_spin": transfer.block_hidden_spin,
    "transfer_ns_carried": transfer.block_transfer_ns_carried,
    "transfer_ns_20000": lambda: transfer.block_transfer_ns_carried(transfer.NS_LONGER),
    "transfer_ns_parts": lambda: transfer.block_transfer_ns_parts(transfer.NS_TRAIN_OBJECTS),
    "transfer_ns_all_objects": lambda: transfer.block_transfer_ns_carried(transfer.NS_TRAIN_OBJECTS),
    "default_all_objects": transfer.block_default_all_objects,
    "transfer_ns_damping": lambda: transfer.block_transfer_ns_carried(
        transfer.NS_DAMPING, ("free flight", "free flight, damped")
    ),
    "transfer_ns_damping_parts": lambda: transfer.block_transfer_ns_parts(transfer.NS_DAMPING[1:], against=None),
    "transfer_three_damping": transfer.block_transfer_three_damping,
    "default_damping": transfer.block_default_damping,
    "transfer_ns_damping_all_objects": lambda: transfer.block_transfer_ns_carried(transfer.NS_DAMPING_ALL),
    "transfer_ns_damping_all_objects_parts": lambda: transfer.block_transfer_ns_parts(
        transfer.NS_DAMPING_ALL[2:], against=None
    ),
    "default_damping_all_objects": transfer.block_default_damping_all_objects,
    "default_damping_all_objects_one_push": transfer.block_default_damping_all_objects_one_push,
    "envs_75k_rollouts_pair": envs.block_envs_75k_rollouts_pair,
    "envs_75k_one_push": envs.block_envs_75k_one_push,
    "transfer_ns_offline": lambda: transfer.block_transfer_ns_parts(
        [
            ("the default, online", transfer.NS_PARTS),
            ("both options, online", transfer.NS_DAMPING_ALL[3][1]),
            ("both options, fitted offline on the default's play", transfer.NS_OFFLINE),
        ],
        None,
        budgets=(10000,),
    ),
}
PATTERN = re.compile(r"(<!-- generated:(\w+) -->\n)(.*?)(<!-- /generated:\2 -->)", re.S)
DOCS = ROOT / "docs"
# Under docs/ but no page: the build's output, the artefacts, the example run's own report, the extensions.
NOT_PAGES = ("_build", "bench", "make_run", "make_test", "_ext", "_static")


def pages() -> list[pathlib.Path]:
    """README.md and every documentation page (docs/**/*.md): where generated blocks may sit."""
    found = [p for p in sorted(DOCS.rglob("*.md")) if p.relative_to(DOCS).parts[0] not in NOT_PAGES]
    return [ROOT / "README.md", *found]


def render(text: str, where: str = "README.md") -> tuple[str, list[str]]:
    """`text` with every generated block regenerated, and the names of the blocks that changed."""
    changed = []

    def sub(m):
        name = m.group(2)
        if name not in BLOCKS:
            raise SystemExit(f"{where}: unknown generated block {name!r}; known: {', '.join(BLOCKS)}")
        body = BLOCKS[name]() + "\n"
        if body != m.group(3):
            changed.append(name)
        return m.group(1) + body + m.group(4)

    return PATTERN.sub(sub, text), changed


def blocks_in(text: str) -> dict[str, str]:
    return {m.group(2): m.group(3) for m in PATTERN.finditer(text)}


def blocks_by_page() -> dict[pathlib.Path, dict[str, str]]:
    return {p: blocks_in(p.read_text()) for p in pages()}


CITED = re.compile(r"`((?:docs|reports)/[\w./-]+\.json)`")


def cited(body: str) -> list[str]:
    """The artefacts a block names on its last line (its source)."""
    return CITED.findall(body.rstrip().splitlines()[-1])
