"""The Hypothesis profile (the full count in CI, a tenth otherwise) and the Python API's argument
strategy."""

from __future__ import annotations

import os

from hypothesis import strategies as st

# how many examples: the full profile in CI (.ci/run sets VKCLOUDS_FUZZ=full), a tenth for a
# developer's run (`pytest -m unit`: the unit tier in under 30 s on two cores)
FULL = os.environ.get("VKCLOUDS_FUZZ", "") == "full"


def examples(full: int) -> int:
    return full if FULL else max(10, full // 10)


# ---------------------------------------------------------------- the Python API's arguments
ANY = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**64), 2**64),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.lists(st.one_of(st.floats(-1e7, 1e7), st.integers(-100, 100), st.text(max_size=3)), max_size=4),
    st.dictionaries(st.one_of(st.text(max_size=12), st.integers()), st.one_of(st.floats(), st.text(max_size=6)), max_size=2),
    st.sampled_from(["default", "sunset", "nope", "1,2,3", "clouds.displacement"]),
)
