#!/usr/bin/env python3
"""Regenerate README.md's parameter table (between the params markers) from the schema in
vkclouds/config.py; --check fails if it is stale (tests/unit/test_schema.py runs the same check)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from vkclouds.config import params_markdown  # noqa: E402

BEGIN, END = "<!-- params:begin (tools/update_readme.py) -->\n", "<!-- params:end -->\n"


def rendered(text: str) -> str:
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + BEGIN + params_markdown() + END + tail


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    readme = ROOT / "README.md"
    text = readme.read_text()
    new = rendered(text)
    if args.check:
        if new != text:
            print("README.md's parameter table is stale: run python tools/update_readme.py", file=sys.stderr)
            return 1
        return 0
    readme.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
