"""Issue 14: the reproduction's runs on Ray give the same results as on the local process pool, for the
same seeds; and a Ray address that cannot be used fails at once, in one line.

The Ray cluster is a private one started here, on 127.0.0.1 only (RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0
makes Ray use the loopback address as its node address, so every Ray server binds to 127.0.0.1), with
2 CPUs; the test connects to it by address, as `--ray-address` does with a real cluster."""
import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile

import pytest

ray = pytest.importorskip("ray", reason="ray is not installed: requirements.txt pins it (scripts/setup.sh installs "
                                        "it); without it the Ray executor cannot be tested")

from intuphys_agent import reproduction as rp  # noqa: E402
from intuphys_agent.reproduction import cli  # noqa: E402

# Every kind of job of the tiny profile: one seed of each loop kind, the count-based baselines, the
# non-stationary runs (the agent's 3-object 27-action run also evaluates its predictor).
JOBS = [j for j in rp.jobs_of(rp.PROFILES["tiny"])
        if (j["scene"], j["actions"]) == ("three_objects", "27") or j["actions"] == "9"]
TIMING = ("seconds", "interactions_per_s", "cpu_s", "started", "ended")  # when and how long: all that may differ
NONSTATIONARY = ("nonstationary", "nonstationary_paper")

HEAD = """
import sys, ray
ctx = ray.init(address="local", num_cpus=2, include_dashboard=False, _temp_dir=sys.argv[1], logging_level="ERROR")
print(ctx.address_info["gcs_address"], flush=True)
sys.stdin.read()  # until the test closes stdin
ray.shutdown()
"""


@pytest.fixture(scope="module")
def ray_address():
    tmp = tempfile.mkdtemp(prefix="ray-", dir="/tmp")  # short: Ray's socket paths live under it
    # Ray authenticates with a token by default; this cluster's own, given to the head and to this process
    # (the driver), so that nothing is read from or written to ~/.ray.
    token = secrets.token_hex(32)
    saved = os.environ.get("RAY_AUTH_TOKEN")
    os.environ["RAY_AUTH_TOKEN"] = token
    env = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}
    head = subprocess.Popen([sys.executable, "-c", HEAD, tmp], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, env=env)
    address = head.stdout.readline().strip()
    try:
        assert address.startswith("127.0.0.1:"), f"the local Ray head is not on 127.0.0.1: {address!r}"
        yield address
    finally:
        os.environ.pop("RAY_AUTH_TOKEN") if saved is None else os.environ.__setitem__("RAY_AUTH_TOKEN", saved)
        head.stdin.close()
        try:
            head.wait(60)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait(10)
        shutil.rmtree(tmp, ignore_errors=True)


def _sweep(tmp_path, monkeypatch, name, *extra):
    """The tiny profile's CLI, on JOBS only; the runs of its results.json, by job."""
    monkeypatch.setattr(cli, "jobs_of", lambda prof: [dict(j) for j in JOBS])
    out = tmp_path / name
    assert cli.main(["--tiny", "--no-graph", "--out", str(out), *extra]) == 0
    res = json.loads((out / "results.json").read_text())
    # The two non-stationary runs (ours, the paper's method) are kept apart from "runs", under their kind.
    runs = res["runs"] + [{**res[kind], "kind": kind} for kind in NONSTATIONARY if kind in res]
    return res, {(r["kind"], r["scene"], r.get("actions"), r["seed"]): r for r in runs}


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_ray_gives_the_pool_results_for_the_same_seeds(ray_address, tmp_path, monkeypatch):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    pool_res, pool = _sweep(tmp_path, monkeypatch, "pool")
    ray_res, on_ray = _sweep(tmp_path, monkeypatch, "ray", "--ray-address", ray_address)
    assert "executor" not in pool_res  # the default's results.json is as it always was
    assert ray_res["executor"]["kind"] == "ray" and ray_res["executor"]["address"] == ray_address
    assert ray_res["executor"]["cpus"] == 2
    assert not [r for r in pool_res["runs"] + ray_res["runs"] if "error" in r]
    assert set(pool) == set(on_ray) and len(pool) == len(JOBS)
    host = socket.gethostname()
    for key, a in pool.items():
        b = dict(on_ray[key])
        if key[0] not in NONSTATIONARY:
            assert b.pop("worker")["host"] == host, key  # a Ray task ran it
        strip = lambda r: {k: v for k, v in r.items() if k not in TIMING}  # noqa: E731
        assert strip(a) == strip(b), key  # interactions, full_at, coverage, curves, errors: identical
    for key in ("three_objects/27",):
        assert pool_res["table1"][key] == ray_res["table1"][key]
    assert pool_res["prediction_error"] == ray_res["prediction_error"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("how", ["unreachable", "malformed", "env", "no_ray"])
def test_an_unusable_ray_address_fails_in_one_line(how, tmp_path, monkeypatch, capsys):
    address = "nonsense" if how == "malformed" else f"127.0.0.1:{_free_port()}"
    args = ["--tiny", "--no-graph", "--out", str(tmp_path / "out")]
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    if how == "env":
        monkeypatch.setenv("RAY_ADDRESS", address)
    else:
        args += ["--ray-address", address]
    if how == "no_ray":
        monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("reproduce: ") and address in err, err
    expect = {"unreachable": "cannot reach a Ray cluster", "env": "cannot reach a Ray cluster",
              "malformed": "is not one of", "no_ray": "ray is not installed"}[how]
    assert expect in err, err
    if how != "no_ray":
        assert "host:port of a running Ray head" in err and "'auto'" in err, err  # what is accepted
    assert not (tmp_path / "out").exists()  # it failed before anything ran or was written
