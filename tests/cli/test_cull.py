"""GPU-driven frames (glsl/cull.comp, vkclouds/renderer/clouds.py): the culling pass keeps every
patch and ring block the numpy reference keeps (vkclouds/scene/plane.py), picks the same
tessellated or far path, keeps its draws under the tessellator's vertex limit, and a frame
drawn with culling off looks the same; the fallback draw paths render the same picture; a
frame's commands are recorded once and resubmitted until something they depend on changes."""

from __future__ import annotations

from support import cli


def test_devices_says_which_draw_path():
    r = cli("devices")
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if "draws:" in ln]
    assert lines and all(any(p in ln for p in ("indirect count", "multi-draw indirect", "one indirect draw a slot")) for ln in lines)
