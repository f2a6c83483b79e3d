"""bench_75k leaves the run so far in <json>.partial.json while it runs (a run stopped for time
still leaves its rate), never touches the --json artefact until it ends, and removes the partial
file once the full one is written."""
import json
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
pytest.importorskip("torch")

import bench_75k  # noqa: E402
import bench_envs  # noqa: E402


class Stopped(Exception):
    pass


def test_a_stopped_run_leaves_its_rate_so_far_and_the_old_artefact_alone(tmp_path, monkeypatch):
    out = tmp_path / "75k.json"
    out.write_text('{"old": true}')  # a finished run's artefact from before
    real_one = bench_envs.one

    def stopped_after_ten_points(job, on_point=None):
        def points_then_stop(points, agent):
            on_point(points, agent)
            if len(points) > 10:
                raise Stopped  # the machine's time ran out
        return real_one(job, points_then_stop)

    monkeypatch.setattr(bench_envs, "one", stopped_after_ten_points)
    with pytest.raises(Stopped):
        bench_75k.main(["--tiny", "--json", str(out)])
    partial = json.loads((tmp_path / "75k.partial.json").read_text())
    assert partial["setting"] == "partial" and len(partial["points"]) == 11
    n, t = partial["points"][-1]
    assert partial["interactions"] == n > 0 and partial["interactions_per_s"] == pytest.approx(n / t)
    assert json.loads(out.read_text()) == {"old": True}


def test_a_finished_run_replaces_the_partial_file(tmp_path):
    out = tmp_path / "75k.json"
    bench_75k.main(["--tiny", "--json", str(out)])
    assert json.loads(out.read_text())["run"]["interactions"] == 200
    assert not (tmp_path / "75k.partial.json").exists()
