"""The display transform the display tests name."""

from __future__ import annotations

ACES = "ACES 2.0 - SDR 100 nits (Rec.709)"
