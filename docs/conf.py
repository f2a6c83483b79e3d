"""Sphinx configuration of the intuphys documentation (`make docs`: docs/_build/html, warnings as errors).

Sphinx with MyST Markdown, as rosdoc2 builds the documentation of ROS 2 packages (docs/design/architecture.md
says why). The ROS reference is generated at every build by the local extension docs/_ext/rosref.py.
"""
import pathlib
import sys

HERE = pathlib.Path(__file__).resolve().parent
# Sphinx's documented way to load a local extension: its folder on the path of the build.
sys.path.append(str(HERE / "_ext"))

project = "intuphys"
author = "the intuphys engineers"
copyright = "2026, the intuphys engineers"

extensions = ["myst_parser", "rosref"]
source_suffix = {".md": "markdown"}
root_doc = "index"
# Not pages: the build's output, the artefacts behind the figures, the example run's own report.
exclude_patterns = ["_build", "bench", "make_run", "make_test", "_ext"]
myst_heading_anchors = 3  # [text](page.md#a-heading) links resolve to headings
myst_enable_extensions = ["colon_fence"]
suppress_warnings = []

html_theme = "furo"
html_title = "intuphys"
html_static_path = ["_static"]
html_css_files = ["rosref.css"]
html_show_sourcelink = False
