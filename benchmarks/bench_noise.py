#!/usr/bin/env python3
"""Noise-volume benchmark; the same as `vkclouds bench noise` (see benchmarks/README.md)."""

import sys

from vkclouds.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "noise", *sys.argv[1:]]))
