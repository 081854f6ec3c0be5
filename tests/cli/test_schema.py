"""The parameter schema (vkclouds/config.py, vkclouds/schema.py): every parameter declared once,
and everything derived from it agrees: `vkclouds params`, the README table, the validation, the
one parser for --set and presets, and the noise format rule."""

from __future__ import annotations

import json
import subprocess
import sys

from support import ROOT, cli

from vkclouds.config import schema


def test_readme_table_is_generated_and_fresh():
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "update_readme.py"), "--check"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    readme = (ROOT / "README.md").read_text()
    for key, _, _ in schema():
        assert f"| `{key}` |" in readme, key
    table = readme.split("<!-- params:begin", 1)[1].split("<!-- params:end", 1)[0].splitlines()[1:]
    assert all(row.count("|") == 7 for row in table if row.strip()), "a cell holds a '|'"  # six columns, intact


def test_params_command_lists_every_key():
    proc = cli("params", "--json")
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    assert [r["key"] for r in rows] == [k for k, _, _ in schema()]
    disp = next(r for r in rows if r["key"] == "clouds.displacement")
    assert disp == {**disp, "type": "float", "default": "16", "range": "0 .. 100", "unit": "m"}
    text = cli("params").stdout.splitlines()
    assert len(text) == len(rows) and text[0].startswith("noise.size")
    assert cli("params", "--markdown").stdout.startswith("| key | type |")
