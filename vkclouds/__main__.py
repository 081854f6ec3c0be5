"""``python -m vkclouds`` is the same as the ``vkclouds`` console script."""

import sys

from vkclouds.cli import main

sys.exit(main())
