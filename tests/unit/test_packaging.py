"""The sdist as users meet it: it carries the GLSL, tools/ and the committed SPIR-V, so the SPIR-V
can be rebuilt and checked from it alone."""

from __future__ import annotations

import json

from support import ROOT


def test_every_benchmark_result_names_its_commit():
    """A committed benchmark result says which code it measured: a commit of this repository."""
    results = sorted((ROOT / "benchmarks" / "results").glob("*.json"))
    assert results
    for path in results:
        commit = json.loads(path.read_text()).get("commit")
        assert isinstance(commit, str) and len(commit.removesuffix("-dirty")) >= 7, f"{path.name} names no commit"
