"""The benchmarks' artefact names the commit its run started at (benchmarks/common.py)."""
import argparse
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import common  # noqa: E402


def test_an_artefact_records_the_commit_its_run_started_at(tmp_path, monkeypatch):
    assert common.STARTED_AT_COMMIT == common.git_commit()  # read at import, from the repository's HEAD
    monkeypatch.setattr(common, "STARTED_AT_COMMIT", "aaaaaaa")  # the run started here
    monkeypatch.setattr(common, "git_commit", lambda: "bbbbbbb")  # and a commit landed while it ran
    common.write_json(tmp_path / "a.json", "bench_x", argparse.Namespace(n=1), {"rows": [1]})
    out = json.loads((tmp_path / "a.json").read_text())
    assert (out["commit"], out["commit_at_write"], out["rows"]) == ("aaaaaaa", "bbbbbbb", [1])
    monkeypatch.setattr(common, "git_commit", lambda: "aaaaaaa")  # nothing landed: one field
    common.write_json(tmp_path / "b.json", "bench_x", argparse.Namespace(n=1), {})
    out = json.loads((tmp_path / "b.json").read_text())
    assert out["commit"] == "aaaaaaa" and "commit_at_write" not in out
