#!/usr/bin/env python3
"""Regenerate every generated block of README.md and of the documentation pages from its artefact.

    python scripts/docs_figures.py          # rewrite the stale blocks (scripts/figures/ renders them)
    python scripts/docs_figures.py --check  # change nothing; exit 1 naming each stale, unknown or missing block

`make figures` runs the first. tests/reproduce/test_readme_figures.py runs the check.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

import figures  # scripts/figures/, beside this file


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 if a block is stale")
    ap.add_argument("pages", nargs="*", help="pages to render (default: README.md and docs/**/*.md)")
    args = ap.parse_args(argv)
    pages = [pathlib.Path(p).resolve() for p in args.pages] or figures.pages()
    found, bad = set(), 0
    for page in pages:
        text = page.read_text()
        where = str(page.relative_to(figures.ROOT)) if page.is_relative_to(figures.ROOT) else str(page)
        new, changed = figures.render(text, where)
        found |= set(figures.blocks_in(text))
        if args.check:
            for name in changed:
                print(f"{where}: block {name!r} differs from what its artefact gives (run scripts/docs_figures.py)")
            bad += len(changed)
        elif changed:
            page.write_text(new)
            print(f"{where}: {len(changed)} block(s) regenerated: {', '.join(changed)}")
    missing = [b for b in figures.BLOCKS if b not in found] if not args.pages else []
    for name in missing:
        print(f"no page keeps block {name!r}: remove its renderer from scripts/figures/, or give it a page")
    return 1 if (args.check and bad) or missing else 0


if __name__ == "__main__":
    sys.exit(main())
