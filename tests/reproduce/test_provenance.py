"""A benchmark's artefact names the commit its run started at (reproduction.provenance.write_json;
benchmarks/common.py asks for that commit when a benchmark starts)."""
import argparse
import json

import pytest

from intuphys_agent.reproduction import provenance


@pytest.fixture
def fresh_start():
    provenance.started_at_commit.cache_clear()
    yield
    provenance.started_at_commit.cache_clear()


def test_an_artefact_records_the_commit_its_run_started_at(tmp_path, monkeypatch, fresh_start):
    assert provenance.started_at_commit() == provenance.git_commit()  # the repository's HEAD
    provenance.started_at_commit.cache_clear()
    monkeypatch.setattr(provenance, "git_commit", lambda: "aaaaaaa")
    assert provenance.started_at_commit() == "aaaaaaa"  # the run started here
    monkeypatch.setattr(provenance, "git_commit", lambda: "bbbbbbb")  # and a commit landed while it ran
    assert provenance.started_at_commit() == "aaaaaaa"  # asked once: the start stays
    provenance.write_json(tmp_path / "a.json", "bench_x", argparse.Namespace(n=1), {"rows": [1]}, quiet=True)
    out = json.loads((tmp_path / "a.json").read_text())
    assert (out["commit"], out["commit_at_write"], out["rows"]) == ("aaaaaaa", "bbbbbbb", [1])
    assert out["benchmark"] == "bench_x" and out["args"] == {"n": "1"} and "vCPUs" in out["machine"]
    monkeypatch.setattr(provenance, "git_commit", lambda: "aaaaaaa")  # nothing landed: one field
    provenance.write_json(tmp_path / "b.json", "bench_x", argparse.Namespace(n=1), {}, quiet=True)
    out = json.loads((tmp_path / "b.json").read_text())
    assert out["commit"] == "aaaaaaa" and "commit_at_write" not in out
    assert not list(tmp_path.glob("*.tmp"))  # written whole, then moved into place
