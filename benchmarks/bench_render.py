#!/usr/bin/env python3
"""Render benchmark; the same as `vkclouds bench render` (see benchmarks/README.md)."""

import sys

from vkclouds.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "render", *sys.argv[1:]]))
