"""scripts/uv_args.py: setup.sh's uv gets the package sources pip is configured with, or it would
install other files than pip (this machine's torch CPU wheel lies only in a local folder)."""
import subprocess
import sys

import pytest

import uv_args  # scripts/ (pytest.ini's pythonpath)

# What `pip config list` printed on this project's CI machine (2026-12-22).
LISTED = """:env:.cert='/etc/ssl/certs/ca-certificates.crt'
:env:.default-timeout='180'
:env:.find-links='/opt/wheels'
global.cert='/etc/ssl/certs/ca-certificates.crt'
global.constraint='/etc/xdg/pip/constraints.txt'
global.extra-index-url='file:///opt/pypi/simple file:///opt/pypi-more/simple'
global.find-links='/opt/wheels'
"""


def test_pip_config_list_becomes_uvs_options(monkeypatch):
    monkeypatch.setattr(subprocess, "run", lambda *a, **k: subprocess.CompletedProcess(a, 0, LISTED, ""))
    conf = uv_args.pip_config(sys.executable)
    assert conf["global"]["extra-index-url"] == "file:///opt/pypi/simple file:///opt/pypi-more/simple"
    assert uv_args.uv_args(conf) == [
        "--extra-index-url", "file:///opt/pypi/simple", "--extra-index-url", "file:///opt/pypi-more/simple",
        "--find-links", "/opt/wheels", "--constraint", "/etc/xdg/pip/constraints.txt",
        "--index-strategy", "unsafe-best-match"]
    assert uv_args.effective(conf, "cert") == "/etc/ssl/certs/ca-certificates.crt"


@pytest.mark.parametrize("conf, want", [
    ({}, []),  # no configuration: uv's PyPI, as pip's
    ({"global": {"index-url": "https://a/simple"}, "install": {"index-url": "https://b/simple"}},
     ["--index-url", "https://b/simple"]),  # [install] over [global]
    ({"install": {"index-url": "https://b/simple"}, ":env:": {"index-url": "https://c/simple"}},
     ["--index-url", "https://c/simple"]),  # PIP_INDEX_URL over both
    ({"global": {"no-index": "true", "find-links": "/w"}},
     ["--find-links", "/w", "--no-index", "--index-strategy", "unsafe-best-match"]),
    ({"global": {"trusted-host": "h1 h2"}}, ["--allow-insecure-host", "h1", "--allow-insecure-host", "h2"]),
])
def test_precedence_and_multiple_values(conf, want):
    assert uv_args.uv_args(conf) == want
