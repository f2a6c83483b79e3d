"""Every `ros2` command the README and the documentation pages give is one the real-CLI tests run
(tests/realcli/test_real_launch.py). This module needs no real tools, so a page that documents a command
nobody runs fails `make test` everywhere, not only where INTUPHYS_REAL_ROS2 is set.

- `ros2 launch <package> <file> args...`: its argument set is one of ARGUMENT_SETS, which the real launch
  starts (and the shim must start the same way).
- `ros2 run ...`: test_every_documented_ros2_run_starts_its_node_and_stops_on_ctrl_c runs each one as written.
- any other `ros2 ...`: its words are one of DOCUMENTED's commands (or their start, for a bare verb such as
  `ros2 topic echo`), and its options a subset of that command's.
"""
from test_real_launch import ARGUMENT_SETS, DOCUMENTED, LAUNCH

import doccommands


def words(tokens):
    """A command's positional words up to its first option, placeholders (`<Name>`) kept as such."""
    out = []
    for t in tokens:
        if t.startswith("-"):
            break
        out.append(t)
    return out


def covers(doc: list[str], real: list[str]) -> bool:
    w, rw = words(doc), words(real)
    if len(w) > len(rw) or any(a != b and not doccommands.placeholder(a) for a, b in zip(w, rw)):
        return False
    options = [t for t in doc[len(w):]]
    return set(options) <= set(real[len(rw):]) or not options


def test_every_documented_launch_is_one_the_real_launch_starts():
    sets = {(LAUNCH[path], frozenset(args)) for path, args in ARGUMENT_SETS}
    untested = []
    for page, tokens in doccommands.ros2_commands():
        if tokens[:2] != ["ros2", "launch"] or len(tokens) < 4 or any(map(doccommands.placeholder, tokens)):
            continue
        if ((tokens[2], tokens[3]), frozenset(tokens[4:])) not in sets:
            untested.append((page, " ".join(tokens)))
    assert not untested, f"documented launches no real-launch test starts (add them to ARGUMENT_SETS): {untested}"


def test_every_other_documented_ros2_command_is_one_the_real_cli_tests_run():
    untested = []
    for page, tokens in doccommands.ros2_commands():
        if tokens[1:2] in (["launch"], ["run"]):
            continue
        if not any(covers(tokens, real) for real in DOCUMENTED.values()):
            untested.append((page, " ".join(tokens)))
    assert not untested, f"documented ros2 commands no real-CLI test runs (add them to DOCUMENTED): {untested}"


def test_the_documentation_gives_the_entry_points_users_look_for():
    """The README's entry points: launch with arguments, one node by hand, a topic, a parameter."""
    readme = [" ".join(t) for page, t in doccommands.ros2_commands() if page == "README.md"]
    assert any(c.startswith("ros2 launch intuphys_agent intuphys.launch.py ") for c in readme)
    assert any(c.startswith("ros2 run intuphys_sim simulator") for c in readme)
    assert any(c.startswith("ros2 topic echo /agent_status") for c in readme)
    assert "ros2 param describe /actor dqn.lr" in readme
    assert len(doccommands.runs()) >= 3
