"""The commands the documentation gives users: README.md and every page of docs/ (docs/**/*.md).

Tests read them from here so that every documented `ros2 ...` command and `name:=value` is one a test runs:
tests/agent/test_launch.py (the launch files through the shim, every value under the YAML rule) and
tests/realcli/ (the real ros2cli, launch and launch_ros).
"""
from __future__ import annotations

import pathlib
import re
import shlex

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
NOT_PAGES = ("_build", "bench", "make_run", "_ext", "_static")  # under docs/ but no page


def pages() -> list[pathlib.Path]:
    """README.md and every documentation page."""
    return [README] + [p for p in sorted(DOCS.rglob("*.md")) if p.relative_to(DOCS).parts[0] not in NOT_PAGES]


FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.S | re.M)
SPAN = re.compile(r"`(ros2 [^`]+)`")


def ros2_commands() -> list[tuple[str, list[str]]]:
    """(page, tokens) of every `ros2 ...` command: a line of a code block that starts with it (a trailing
    `# comment` dropped), or an inline code span that does."""
    out = []
    for page in pages():
        text = page.read_text()
        where = str(page.relative_to(ROOT))
        for block in FENCE.findall(text):
            for line in block.splitlines():
                line = line.strip()
                if line.startswith("ros2 "):
                    out.append((where, shlex.split(line, comments=True)))
        for span in SPAN.findall(FENCE.sub("", text)):
            out.append((where, shlex.split(span, comments=True)))
    return out


def placeholder(token: str) -> bool:
    """`<package>`, `<Name>`, `...` and the like: a slot the reader fills, not an argument."""
    return "<" in token or token == "..."


def runs() -> list[list[str]]:
    """Every documented `ros2 run <package> <executable> [--ros-args ...]`, once each, placeholders left out."""
    seen = []
    for _, tokens in ros2_commands():
        if tokens[:2] == ["ros2", "run"] and len(tokens) >= 4 and not any(map(placeholder, tokens)):
            if tokens not in seen:
                seen.append(tokens)
    return seen
