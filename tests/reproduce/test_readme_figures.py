"""Every figure of README.md and of the documentation pages comes from a committed artefact.

The generated blocks of every page (README.md, docs/**/*.md) must be exactly what scripts/figures/ makes
from their artefacts; every renderer must have a page that keeps its block; Table 1's cells and the
paper's constants are also recomputed here independently (a wrong aggregate or a wrong paper constant in
the generator fails); the text outside the blocks carries no measured figure; and the tree keeps only the
artefacts that a page, a preset or the code cites, plus the newest full report.
"""
import json
import pathlib
import re
import statistics
import subprocess
import sys

import pytest

from intuphys_agent import reproduction as rp
from intuphys_agent.reproduction import aggregation

import figures  # scripts/figures/ (pytest.ini's pythonpath has scripts/)
from rosutil import source_env

ROOT = figures.ROOT
README = (ROOT / "README.md").read_text()
PAGES = {p: p.read_text() for p in figures.pages()}

# The paper's Table 1 (Choi & Yoon 2019), typed here a second time: interactions mean, sd.
PAPER = {("three_objects", "27"): (770.38, 187.914), ("three_objects", "75"): (2505.6, 401.968),
         ("six_objects", "27"): (7311.0, 2181.74), ("six_objects", "75"): (25958.67, 3609.25),
         ("eight_objects", "27"): (22836.0, 2225.0), ("eight_objects", "75"): (75000.0, None)}


def rel(page: pathlib.Path) -> str:
    return str(page.relative_to(ROOT))


def all_blocks() -> dict[str, list[tuple[str, str]]]:
    """{block name: [(page, body), ...]}: a block may sit on more than one page."""
    out = {}
    for page, text in PAGES.items():
        for name, body in figures.blocks_in(text).items():
            out.setdefault(name, []).append((rel(page), body))
    return out


def test_the_pages_are_the_readme_and_the_documentation():
    names = {rel(p) for p in PAGES}
    assert "README.md" in names and "docs/index.md" in names and "docs/results/table1.md" in names
    assert not any(n.startswith(("docs/_build/", "docs/bench/", "docs/make_run/")) for n in names)


def test_every_generated_block_is_what_its_artefact_gives():
    blocks = all_blocks()
    unknown = set(blocks) - set(figures.BLOCKS)
    assert not unknown, f"pages hold blocks no renderer makes: {unknown}"
    unkept = set(figures.BLOCKS) - set(blocks)
    assert not unkept, f"renderers whose block no page keeps (remove them from scripts/figures/): {unkept}"
    stale = [(page, name) for name, where in blocks.items() for page, body in where
             if body != figures.BLOCKS[name]() + "\n"]
    assert not stale, f"stale blocks (run scripts/docs_figures.py): {stale}"
    for name, where in blocks.items():  # each names its artefact, and the artefact is committed
        for page, body in where:
            cited = figures.cited(body)
            assert cited and all((ROOT / c).is_file() for c in cited), (page, name, cited)


def test_the_paper_constants_are_the_papers():
    for key, (mean, sd) in PAPER.items():
        assert rp.PAPER_TABLE1[key]["interactions"] == mean and rp.PAPER_TABLE1[key]["sd"] == sd, key
    tex = ROOT.parent / "shared" / "paper"
    if tex.is_dir():  # the paper itself, where this checkout sits beside it
        text = "".join(p.read_text() for p in tex.glob("*.tex"))
        for mean, sd in PAPER.values():
            if sd is not None:
                assert f"{sd}" in text.replace(" ", "") or f"{sd:g}" in text, sd


def _rows(body: str) -> dict:
    rows = [line for line in body.splitlines() if line.startswith("| ") and "---" not in line][1:]
    return {(r.split(" | ")[0].strip("| "), r.split(" | ")[1]): r.split(" | ") for r in rows}


# (block, its columns: (column index, run kind)); the README's short table and the full one.
TABLE1_BLOCKS = [("table1", ((5, "agent"), (4, "paper_method"), (7, "random"))),
                 ("readme_table1", ((6, "random"),))]


@pytest.mark.parametrize("block, columns", TABLE1_BLOCKS, ids=[b for b, _ in TABLE1_BLOCKS])
def test_table1_cells_recomputed_independently_from_the_raw_runs(block, columns):
    res = json.loads((ROOT / figures.REPORT / "results.json").read_text())
    (_, body), *_ = all_blocks()[block]
    rows = _rows(body)
    labels = {"three_objects": "3-object", "six_objects": "6-object", "eight_objects": "8-object"}
    n_obj = {"three_objects": 3, "six_objects": 6, "eight_objects": 8}
    for (scene, actions), (mean_p, sd_p) in PAPER.items():
        row = rows[(labels[scene], actions)]
        K = n_obj[scene] * (n_obj[scene] - 1) * int(actions)
        assert row[2] == str(K)
        if sd_p is not None:
            assert row[3] == f"{mean_p} ± {sd_p} ({mean_p / K:.2f} K)"
        for col, kind in columns:
            runs = [r for r in res["runs"] if r.get("kind") == kind and (r["scene"], r["actions"]) == (scene, actions)
                    and "error" not in r]
            full = [r["full_at"] for r in runs if r["full_at"] is not None]
            cell = row[col].rstrip(" |")
            assert f"{len(full)}/{len(runs)}" in cell or (len(full) == len(runs) == 0), (kind, scene, actions, cell)
            if full:
                mean = statistics.mean(full)
                assert cell.startswith(rp.fmt(mean)), (kind, cell, mean)
                if len(full) > 1:
                    assert f"± {rp.fmt(statistics.stdev(full))}" in cell, (kind, cell)
                assert f"({mean / K:.2f} K" in cell
            for r in runs:  # every failed seed is listed on the paper's metric
                if r["full_at"] is None:
                    assert (f"seed {r['seed']}: {r['coverage']:.3f} / {r['triple_fraction']:.3f} at "
                            f"{r['interactions']}") in cell, (kind, r["seed"], cell)


def test_the_readme_ours_column_recomputed_from_the_per_seed_runs():
    """The README's ours column (today's default on many seeds, benchmarks/bench_table1.py) from the artefact's
    per-seed runs, not from its summary rows: mean, sd, / K, seeds reached and the worst seed."""
    art = json.loads((ROOT / "docs" / "bench" / "table1_margin.json").read_text())
    (_, body), *_ = all_blocks()["readme_table1"]
    rows = _rows(body)
    labels = {"three_objects": "3-object", "six_objects": "6-object", "eight_objects": "8-object"}
    n_obj = {"three_objects": 3, "six_objects": 6, "eight_objects": 8}
    for (scene, actions) in PAPER:
        row = rows[(labels[scene], actions)]
        runs = [r for r in art["runs"] if (r["scene"], r["actions"]) == (scene, actions)]
        if not runs:
            assert row[4].strip() == "-", row
            continue
        K = n_obj[scene] * (n_obj[scene] - 1) * int(actions)
        full = [r["full_at"] for r in runs if r["full_at"] is not None]
        mean = statistics.mean(full)
        assert row[4].startswith(f"{rp.fmt(mean)} ± {rp.fmt(statistics.stdev(full) if len(full) > 1 else 0.0)} "
                                 f"({mean / K:.2f} K; {len(full)}/{len(runs)})"), row[4]
        assert row[5].startswith(f"{max(full)} ({max(full) / K:.2f} K)"), row[5]


def test_failure_aggregates_are_over_failed_seeds_only():
    runs = [{"seed": s, "full_at": f, "coverage": c, "triple_fraction": t, "interactions": n, "stopped": st}
            for s, f, c, t, n, st in [(0, 100, 1.0, 1.0, 100, "full coverage"), (1, None, 0.0, 0.886, 75000,
                                                                                 "interaction cap"),
                                      (2, 120, 1.0, 1.0, 120, "full coverage")]]
    s = rp.summarize(runs, 50)
    assert s["failed_coverage_mean"] == 0.0 and s["failed_triples_mean"] == 0.886
    assert rp.cell(s) == "110 ± 14.14 (2.20 K) in 2/3; not reached: seed 1: 0.000 / 0.886 at 75000"


# Measured figures look like these; outside the generated blocks and code, none may appear.
MEASURED = re.compile(r"\b\d+(?:[.,]\d+)?\s?(?:x K\b|K\)|interactions/s|it/s|frames/s|ms\b|min\b|MB\b|mm\b|"
                      r"m/s\b|%|\s?s wall|x as long|times fewer|h on one core)")
# Not measurements: the paper's own figures, analytic bounds, targets and design arithmetic, each quoted
# where its source is named.
ALLOWED = ("0.15 m/s", "6.87 m/s", "6.67 m/s", "6.2 m/s", "/ 3 m/s", "(from 10 %", "each 10 % segment",
           "at most 2 % of predicted frames")


@pytest.mark.parametrize("page", list(PAGES), ids=[rel(p) for p in PAGES])
def test_no_measured_figure_outside_the_generated_blocks(page):
    text = figures.PATTERN.sub("", PAGES[page])
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    text = re.sub(r"`[^`]*`", "", text)
    hits = [m.group(0) for m in MEASURED.finditer(text)
            if not any(a in text[max(0, m.start() - 40):m.end() + 40] for a in ALLOWED)]
    assert not hits, f"{rel(page)}: figures outside generated blocks: {hits}"


def test_check_mode_fails_on_a_stale_block(tmp_path):
    page = ROOT / "docs" / "results" / "robustness.md"
    stale = tmp_path / "robustness.md"
    body = figures.BLOCKS["soak"]()
    assert body in page.read_text()
    stale.write_text(page.read_text().replace(body, body.replace("0.46", "0.47"), 1))
    script = ROOT / "scripts" / "docs_figures.py"
    bad = subprocess.run([sys.executable, script, "--check", stale], capture_output=True, text=True, env=source_env())
    assert bad.returncode == 1 and "'soak' differs" in bad.stdout, bad.stdout + bad.stderr
    good = subprocess.run([sys.executable, script, "--check"], capture_output=True, text=True, env=source_env())
    assert good.returncode == 0, good.stdout + good.stderr


@pytest.mark.parametrize("broken", ["aggregate", "paper"])
def test_the_independent_check_catches_a_broken_generator(broken, monkeypatch):
    """A wrong aggregate (the mean over all seeds) or a wrong paper constant makes the block differ
    from the page, and the independent recomputation above would fail on it."""
    if broken == "aggregate":
        orig = aggregation.summarize

        def wrong(runs, K):
            s = orig(runs, K)
            if s["reached"]:
                s["mean"] = s["mean"] + 1
            return s
        monkeypatch.setattr(aggregation, "summarize", wrong)  # where aggregate() looks it up
    else:
        monkeypatch.setitem(rp.PAPER_TABLE1, ("three_objects", "27"),
                            {**rp.PAPER_TABLE1[("three_objects", "27")], "interactions": 771.0})
    for name, _ in TABLE1_BLOCKS:
        (_, body), *_ = all_blocks()[name]
        assert figures.BLOCKS[name]() + "\n" != body, name


# -- the artefacts the tree keeps ------------------------------------------------------------------
MENTION = re.compile(r"((?:docs/bench|reports)/[\w./-]+\.json)")


def cited_artefacts() -> dict[str, str]:
    """{artefact: who cites it}: a block's source line, a page's text, the product code (the presets,
    the predictor's constants, the reproduction) or a test of the product."""
    out = {}
    for name, where in all_blocks().items():
        for page, body in where:
            for c in figures.cited(body):
                out.setdefault(c, f"block {name} ({page})")
    for page, text in PAGES.items():
        for c in MENTION.findall(text):
            out.setdefault(c, rel(page))
    for path in [*(ROOT / "ros_ws" / "src").rglob("*.py"), *(ROOT / "tests").rglob("*.py")]:
        for c in MENTION.findall(path.read_text()):
            out.setdefault(c, rel(path))
    return out


def tracked(folder: str) -> set[str]:
    """The files of the repository under `folder` (git's index: an engineer's artefact not yet committed is
    no part of the tree); every file there where the checkout has no git."""
    out = subprocess.run(["git", "ls-files", folder], cwd=ROOT, capture_output=True, text=True)
    if out.returncode == 0:
        return set(out.stdout.split())
    return {rel(p) for p in (ROOT / folder).rglob("*") if p.is_file()}


def test_the_tree_keeps_only_the_artefacts_something_cites():
    """docs/bench/ holds what a page, the product code or a test cites, and nothing else: a benchmark's
    rerun goes into a page's block (replacing the run it supersedes) or stays out of the tree."""
    cited = cited_artefacts()
    kept = {f for f in tracked("docs/bench") if f.endswith(".json")}
    assert not (kept - set(cited)), f"artefacts nothing cites (cite them, or name their commit in " \
                                    f"docs/research/index.md and remove them): {sorted(kept - set(cited))}"
    missing = {c: who for c, who in cited.items() if c.startswith("docs/bench/") and not (ROOT / c).is_file()}
    assert not missing, f"cited artefacts not in the tree: {missing}"


def test_reports_keep_the_newest_full_report_and_what_is_cited():
    """reports/ keeps the report the figures read (the newest finished one), whatever a page cites from an
    older one, and the newest folder of all (a reproduction may be under way there)."""
    cited = {c for c in cited_artefacts() if c.startswith("reports/")}
    folders = sorted(p for p in (ROOT / "reports").iterdir() if p.is_dir() and p.name != "tmp")
    newest = folders[-1]
    for folder in folders:
        if folder in (ROOT / figures.REPORT, newest):
            continue
        files = tracked(rel(folder))
        assert files <= cited, f"{rel(folder)} holds what nothing cites: {sorted(files - cited)[:5]}"
