"""benchmarks/bench_75k.py, run as users run it: it leaves the run so far in <json>.partial.json while
it runs (a run stopped for time still leaves its rate), never touches the --json artefact until it
ends, and replaces the partial file with the full one at the end, past full coverage to its cap."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from rosutil import ROOT, run_script, source_env

pytestmark = pytest.mark.slow  # each test runs the benchmark in its own process


def test_a_stopped_run_leaves_its_rate_so_far_and_the_old_artefact_alone(tmp_path):
    out = tmp_path / "75k.json"
    out.write_text('{"old": true}')  # a finished run's artefact from before
    partial = tmp_path / "75k.partial.json"
    # 4000 interactions: a point every 100, and the run far from its end when the 11th point is written
    bench = subprocess.Popen([sys.executable, str(ROOT / "benchmarks" / "bench_75k.py"), "--tiny", "--cap", "4000",
                              "--json", str(out)], env=source_env(), stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not (partial.exists() and len(json.loads(partial.read_text())["points"]) > 10):
            assert bench.poll() is None, bench.stderr.read().decode()
            assert time.monotonic() < deadline, "no 11th point in 120 s"
            time.sleep(0.05)
    finally:
        os.killpg(bench.pid, signal.SIGKILL)  # the machine's time ran out
        bench.wait(10)
    got = json.loads(partial.read_text())  # written whole each time (a rename), so a kill leaves a whole file
    assert got["setting"] == "partial" and len(got["points"]) > 10
    n, t = got["points"][-1]
    assert got["interactions"] == n > 0 and got["interactions_per_s"] == pytest.approx(n / t)
    assert json.loads(out.read_text()) == {"old": True}


def test_a_finished_run_goes_to_its_cap_and_replaces_the_partial_file(tmp_path):
    out = tmp_path / "75k.json"
    run_script("benchmarks/bench_75k.py", "--tiny", "--envs", "2", "--json", out)
    r = json.loads(out.read_text())
    assert r["run"]["interactions"] == 200 and r["run"]["overlap"] is True  # past full coverage, to the cap
    assert r["segments"] and all(s["to"] > s["from"] and s["interactions_per_s"] > 0 for s in r["segments"])
    assert not (tmp_path / "75k.partial.json").exists()
