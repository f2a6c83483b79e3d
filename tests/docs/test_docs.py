"""The documentation site: `make docs` builds with warnings as errors, and its ROS reference is what the
nodes declare.

docs/_ext/rosref.py constructs every node class in a child process (discovery off) and reads back its
parameters, publishers, subscriptions and services; the reference pages are made from that at every
build. These tests check the child's reading against the node modules' own declaration tables, and that
the built pages show every parameter and topic.
"""
import json
import os
import re
import subprocess
import sys

import pytest

from rosutil import ROOT, source_env

DOCS = ROOT / "docs"
REFERENCE = DOCS / "_ext" / "rosref.py"


@pytest.fixture(scope="module")
def declared(tmp_path_factory):
    out = tmp_path_factory.mktemp("rosref") / "rosref.json"
    env = {**source_env(), "ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}
    p = subprocess.run([sys.executable, REFERENCE, out], env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(out.read_text())


def nodes(declared) -> dict:
    return {n["name"]: n for n in declared["nodes"]}


@pytest.mark.slow  # the child constructs every node (a script run)
def test_the_reference_has_every_parameter_each_node_declares(declared):
    from intuphys_agent.nodes import foxglove, recorder
    from intuphys_sim.nodes import simulator

    got = nodes(declared)
    for name, module in (("simulator", simulator), ("recorder", recorder), ("foxglove", foxglove)):
        params = {p["name"]: p for p in got[name]["parameters"]}
        for pname, spec in module.PARAMETERS.items():
            assert pname in params, (name, pname)
            p = params[pname]
            assert p["read_only"] == spec.read_only and p["description"] == spec.description, (name, pname)
            default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
            assert p["default"] == default, (name, pname, p["default"], spec.default)
            if spec.constraint is not None:
                assert p["constraint"] == spec.constraint.describe(), (name, pname)
    # The learning nodes' parameters are AgentConfig's fields (intuphys_agent.nodes.parameters).
    actor = {p["name"]: p for p in got["actor"]["parameters"]}
    assert {"dqn.lr", "dqn.gamma", "max_interactions", "action_set"} <= set(actor)
    predictor = {p["name"] for p in got["predictor"]["parameters"]}
    assert {"predictor.hidden", "predictor.prior", "initial_checkpoint"} <= predictor
    assert actor["dqn.lr"]["read_only"] and actor["dqn.lr"]["constraint"] == "a finite number > 0"
    assert not actor["max_interactions"]["read_only"]  # live: the actor honours a change at run time


@pytest.mark.slow
def test_the_reference_has_every_topic_with_its_publisher_and_readers(declared):
    got = nodes(declared)
    pubs = {(e["topic"], n) for n, x in got.items() for e in x["publishers"]}
    subs = {(e["topic"], n) for n, x in got.items() for e in x["subscriptions"]}
    assert {("/scene_state", "simulator"), ("/transition", "simulator"), ("/prediction_loss", "predictor"),
            ("/intrinsic_reward", "motivator"), ("/force_command", "actor"), ("/agent_status", "actor")} <= pubs
    assert {("/force_command", "simulator"), ("/transition", "predictor"), ("/prediction_loss", "motivator"),
            ("/intrinsic_reward", "actor"), ("/scene_state", "actor")} <= subs
    recorded = {t for t, n in subs if n == "recorder"}
    assert {"/scene_state", "/force_command", "/transition", "/prediction_loss", "/intrinsic_reward",
            "/agent_status", "/markers", "/clock"} <= recorded
    latched = next(e for e in got["simulator"]["publishers"] if e["topic"] == "/scene_state")
    assert latched["qos"] == "reliable, transient local, depth 1" and latched["profile"] == "LATCHED"
    assert {"service": "/reset", "type": "std_srvs/srv/Trigger"} in got["simulator"]["services"]
    launch = declared["launch"]["intuphys_agent/launch/intuphys.launch.py"]["arguments"]
    assert {"scene", "actions", "envs", "role", "preset", "foxglove"} <= {a["name"] for a in launch}


@pytest.mark.slow
def test_make_docs_builds_without_a_warning(tmp_path):
    """`make docs`'s command (warnings are errors), into a folder of this test; then the built reference
    shows every node's parameters and the live ones."""
    out = tmp_path / "html"
    p = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", DOCS, out],
                       env=source_env(), capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert p.returncode == 0, (p.stdout + p.stderr)[-4000:]
    nodes_page = (out / "reference" / "nodes.html").read_text()
    for name in ("dqn.lr", "predictor.hidden", "publish_markers", "max_interactions", "transition_readers"):
        assert name in nodes_page, name
    live = nodes_page.split('id="live-parameters"', 1)[1].split('id="simulator"', 1)[0]
    assert "max_interactions" in live and "dqn.lr" not in live
    topics = (out / "reference" / "topics.html").read_text()
    assert "intuphys_msgs/msg/SceneState" in topics and "LATCHED" in topics
    index = (out / "index.html").read_text()
    assert re.search(r"graph\.svg", index)


def test_make_docs_is_the_documented_command():
    """The Makefile's docs target builds docs/ into docs/_build/html with warnings as errors, and the built
    site is ignored by git."""
    makefile = (ROOT / "Makefile").read_text()
    target = makefile.split("\ndocs:", 1)[1].split("\n\n", 1)[0]
    assert "sphinx-build -W --keep-going" in target and "docs docs/_build/html" in target
    assert "docs/_build/" in (ROOT / ".gitignore").read_text().split()
    assert os.path.isfile(DOCS / "conf.py")
