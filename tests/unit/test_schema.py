"""The parameter schema (vkclouds/config.py, vkclouds/schema.py): every parameter declared once,
and everything derived from it agrees: `vkclouds params`, the README table, the validation, the
one parser for --set and presets, and the noise format rule."""

from __future__ import annotations

import pytest

from vkclouds.config import Config, apply_overrides, schema, schema_rows, set_value
from vkclouds.errors import ConfigError


def test_every_field_of_every_section_is_declared():
    from dataclasses import fields

    from vkclouds.config import SECTION_TYPES

    for sec, cls in SECTION_TYPES.items():
        declared = {k.split(".", 1)[1] for k, _, _ in schema() if k.startswith(sec + ".")}
        plain = {f.name for f in fields(cls)} - declared
        assert plain <= {"origin"}, (sec, plain)  # origin: a test-only voxel offset, never user-set
    for key, spec, _ in schema():
        assert spec.doc and spec.kind, key
        assert spec.choices is not None or spec.lo is not None or spec.kind in ("bool", "str", "layers", "cells"), key


@pytest.mark.parametrize("key,spec", [(k, s) for k, s, _ in schema() if s.kind in ("float", "int") and s.lo is not None])
def test_every_number_is_checked_at_both_ends_and_for_nan(key, spec):
    """Derived validation: just outside the range, NaN and inf are refused, naming the key,
    through --set and through a preset table alike; the range ends themselves are accepted
    unless a cross-field rule says otherwise."""
    fmt = int if spec.kind == "int" else float
    below, above = fmt(spec.lo) - 1, fmt(spec.hi) + 1
    sec, name = key.split(".", 1)
    for bad in (below, above) + ((float("nan"), float("inf")) if spec.kind == "float" else ()):
        for how in ("set", "toml"):
            with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
                cfg = apply_overrides(Config(), [f"{key}={bad}"]) if how == "set" else set_value(Config(), key, bad, text=False)
                cfg.validate()


def test_set_and_presets_parse_the_same_way(tmp_path):
    """--set text and TOML values go through one parser: the same config comes out."""
    from vkclouds.presets import load_preset

    preset = tmp_path / "p.toml"
    preset.write_text(
        "[clouds]\nlayers = [{tiling = 1.0, weight = 1.0}, {tiling = 3.0, weight = 0.4}]\nscroll = [0.0, 0.02, 0.0]\n"
        "[noise]\ncells = [4, 8]\n[camera]\nlook_at = 'none'\nyaw = 30.0\n[render]\nmsaa = 1\n"
    )
    a = load_preset(str(preset))
    b = apply_overrides(
        load_preset("default"),
        ["clouds.layers=1:1,3:0.4", "clouds.scroll=0,0.02,0", "noise.cells=4,8", "camera.look_at=none", "camera.yaw=30", "render.msaa=1"],
    )
    for sec in ("clouds", "noise", "camera", "render"):
        assert getattr(a, sec) == getattr(b, sec), sec


def test_one_noise_format_rule():
    """The CLI, presets and the renderer give the same stored format for the same cells."""
    from vkclouds.cli import build_parser, noise_params_from_args
    from vkclouds.noise_params import NoiseParams, default_format

    for cells, want in (("8", "r16f"), ("4,8", "rgba16f")):
        args = build_parser().parse_args(["noise", "-o", "n.npy", "--cells", cells])
        from_cli = noise_params_from_args(args)
        from_set = apply_overrides(Config(), [f"noise.cells={cells}"]).noise
        assert from_cli.stored == from_set.stored == want == default_format(len(from_cli.cells))
    assert Config().noise.stored == NoiseParams().stored == "r16f"
    # an explicit format stays, also when the cells change afterwards
    p = apply_overrides(Config(), ["noise.format=rgba8", "noise.cells=4,8"]).noise
    assert p.stored == "rgba8"
    assert apply_overrides(Config(), ["noise.format=auto", "noise.cells=2,4,8"]).noise.stored == "rgba16f"


def test_viewer_tuning_limits_come_from_the_schema():
    from vkclouds.config import spec_of
    from vkclouds.viewer import _clamp

    s = spec_of("clouds.displacement")
    assert _clamp("clouds.displacement", 1e9) == s.hi and _clamp("clouds.displacement", -5) == s.lo
    assert _clamp("clouds.edge_px", 0.1) == spec_of("clouds.edge_px").lo


def test_schema_rows_name_their_uniform_members():
    from vkclouds.scene.layouts import FRAME_MEMBERS

    members = {m.name for m in FRAME_MEMBERS}
    for row in schema_rows():
        if row["uniform"]:
            assert row["uniform"].split("[")[0] in members, row


def test_a_removed_key_says_why(tmp_path):
    """clouds.chunk never changed the picture and is gone: --set, a preset and the API say so
    in one line rather than suggesting a near name."""
    from vkclouds.config import Config, apply_overrides, set_value
    from vkclouds.errors import ConfigError
    from vkclouds.presets import load_preset

    preset = tmp_path / "old.toml"
    preset.write_text("[clouds]\nchunk = 8\n")
    for attempt in (
        lambda: apply_overrides(Config(), ["clouds.chunk=4"]),
        lambda: set_value(Config(), "clouds.chunk", 4, text=False),
        lambda: load_preset(str(preset)),
    ):
        with pytest.raises(ConfigError, match="'clouds.chunk' was removed: it never changed the picture") as e:
            attempt()
        assert "\n" not in str(e.value) and "did you mean" not in str(e.value)
    with pytest.raises(ConfigError, match="did you mean clouds.displacement"):
        apply_overrides(Config(), ["clouds.displacment=4"])


def test_a_declared_kind_is_checked():
    """A parameter declared with a kind the parser does not know fails where it is declared."""
    from vkclouds.schema import KINDS, param

    with pytest.raises(TypeError, match="unknown kind 'flaot'"):
        param(1.0, kind="flaot", doc="x")
    assert {spec.kind for _, spec, _ in schema()} <= set(KINDS)
