"""Issue 11: every figure of the README comes from a committed artefact.

The generated blocks must be exactly what scripts/readme_figures.py makes from their artefacts;
Table 1's cells and the paper's constants are also recomputed here independently (a wrong
aggregate or a wrong paper constant in the generator fails); and the text outside the blocks
carries no measured figure.
"""
import json
import pathlib
import re
import statistics
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
import readme_figures as rf  # noqa: E402 (it puts the workspace's packages on sys.path)

from intuphys_agent import reproduction as rp  # noqa: E402
from intuphys_agent.reproduction import aggregation  # noqa: E402

README = (ROOT / "README.md").read_text()

# The paper's Table 1 (Choi & Yoon 2019), typed here a second time: interactions mean, sd.
PAPER = {("three_objects", "27"): (770.38, 187.914), ("three_objects", "75"): (2505.6, 401.968),
         ("six_objects", "27"): (7311.0, 2181.74), ("six_objects", "75"): (25958.67, 3609.25),
         ("eight_objects", "27"): (22836.0, 2225.0), ("eight_objects", "75"): (75000.0, None)}


def test_every_generated_block_is_what_its_artefact_gives():
    blocks = rf.blocks_in(README)
    assert set(blocks) == set(rf.BLOCKS), "README lacks or has unknown generated blocks"
    stale = [name for name, body in blocks.items() if body != rf.BLOCKS[name]() + "\n"]
    assert not stale, f"stale README blocks (run scripts/readme_figures.py): {stale}"
    for name, body in blocks.items():  # each names its artefact, and the artefact is committed
        cited = re.findall(r"`([\w./-]+\.json)`", body.splitlines()[-1])
        assert cited and all((ROOT / c).is_file() for c in cited), (name, cited)


def test_the_paper_constants_are_the_papers():
    for key, (mean, sd) in PAPER.items():
        assert rp.PAPER_TABLE1[key]["interactions"] == mean and rp.PAPER_TABLE1[key]["sd"] == sd, key
    tex = ROOT.parent / "shared" / "paper"
    if tex.is_dir():  # the paper itself, where this checkout sits beside it
        text = "".join(p.read_text() for p in tex.glob("*.tex"))
        for mean, sd in PAPER.values():
            if sd is not None:
                assert f"{sd}" in text.replace(" ", "") or f"{sd:g}" in text, sd


def _table1_rows():
    body = rf.blocks_in(README)["table1"]
    rows = [line for line in body.splitlines() if line.startswith("| ") and "---" not in line][1:]
    return {(r.split(" | ")[0].strip("| "), r.split(" | ")[1]): r.split(" | ") for r in rows}


def test_table1_cells_recomputed_independently_from_the_raw_runs():
    res = json.loads((ROOT / rf.REPORT / "results.json").read_text())
    rows = _table1_rows()
    labels = {"three_objects": "3-object", "six_objects": "6-object", "eight_objects": "8-object"}
    n_obj = {"three_objects": 3, "six_objects": 6, "eight_objects": 8}
    for (scene, actions), (mean_p, sd_p) in PAPER.items():
        row = rows[(labels[scene], actions)]
        K = n_obj[scene] * (n_obj[scene] - 1) * int(actions)
        assert row[2] == str(K)
        if sd_p is not None:
            assert row[3] == f"{mean_p} ± {sd_p} ({mean_p / K:.2f} K)"
        for col, kind in ((5, "agent"), (4, "paper_method"), (7, "random")):
            runs = [r for r in res["runs"] if r.get("kind") == kind and (r["scene"], r["actions"]) == (scene, actions)
                    and "error" not in r]
            full = [r["full_at"] for r in runs if r["full_at"] is not None]
            cell = row[col]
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
# Not measurements: the paper's own figures, analytic bounds and test thresholds, config values
# and design arithmetic (buffer bytes per transition), each quoted where its source is named.
ALLOWED = ("0.15 m/s", "6.87 m/s", "6.67 m/s", "6.2 m/s", "/ 3 m/s", "10 / 50 / 90 / 100 %", "(from 10 %",
           "each 10 % segment", "about 0.4 MB", "the 0.4 MB", "the 90 % sample", "(0.1 %)")


def test_no_measured_figure_outside_the_generated_blocks():
    text = rf.PATTERN.sub("", README)
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    text = re.sub(r"`[^`]*`", "", text)
    hits = [m.group(0) for m in MEASURED.finditer(text)
            if not any(a in text[max(0, m.start() - 25):m.end() + 25] for a in ALLOWED)]
    assert not hits, f"figures outside generated blocks: {hits}"


def test_check_mode_fails_on_a_stale_block(tmp_path):
    stale = tmp_path / "README.md"
    stale.write_text(README.replace(rf.BLOCKS["soak"](), rf.BLOCKS["soak"]().replace("0.46", "0.47"), 1))
    assert rf.main(["--check", "--readme", str(stale)]) == 1
    assert rf.main(["--check", "--readme", str(ROOT / "README.md")]) == 0


@pytest.mark.parametrize("broken", ["aggregate", "paper"])
def test_the_independent_check_catches_a_broken_generator(broken, monkeypatch):
    """A wrong aggregate (the mean over all seeds) or a wrong paper constant makes the block differ
    from the README, and the independent recomputation above would fail on it."""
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
    assert rf.BLOCKS["table1"]() + "\n" != rf.blocks_in(README)["table1"]
