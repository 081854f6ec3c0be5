"""Property-based fuzzing (Hypothesis) of everything that turns user text into a config: `--set`,
presets (as parsed TOML and as raw text), and the CLI's number and coordinate flags. Any input
gives a valid config or a ConfigError (one line for the user), never another exception, and a
config that validates holds only finite numbers."""

from __future__ import annotations

import math
import os
from dataclasses import fields

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from support.fuzz import ANY, examples

from vkclouds.config import SECTIONS, Config, all_keys, apply_overrides
from vkclouds.errors import ConfigError

FUZZ = settings(max_examples=examples(400), deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])


KEYS = all_keys(Config())


# numbers as users (and typos) write them: edge values, NaN, inf, huge, negative zero, junk
SPECIAL = st.sampled_from(["nan", "-nan", "inf", "-inf", "Infinity", "1e30", "-1e30", "1e308", "-0", "0", "1e-320"])


NUMBER_TEXT = st.one_of(
    SPECIAL,
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-(2**70), max_value=2**70).map(str),
    st.sampled_from(
        [
            "nan",
            "-nan",
            "inf",
            "-inf",
            "Infinity",
            "1e30",
            "-1e30",
            "1e-320",
            "0",
            "-0",
            "+5",
            "1_000",
            " 3 ",
            "0x10",
            "",
            " ",
            "1,2",
            "1,2,3",
            "1,2,3,4",
            "nan,0,0",
            "inf,1,1",
            "1e30,13,0",
            "a,b,c",
            "1:1",
            "1:1,2.7:0.55",
            "0:1",
            "nan:1",
            "1:inf",
            ":",
            "1:2:3",
            "none",
            "true",
            "false",
            "on",
            "yes",
            "r8",
            "rgba16f",
            "cos",
            "linear",
        ]
    ),
)


VALUE_TEXT = st.one_of(
    NUMBER_TEXT,
    st.lists(st.one_of(SPECIAL, NUMBER_TEXT), min_size=1, max_size=5).map(",".join),
    st.lists(st.one_of(SPECIAL, NUMBER_TEXT), min_size=3, max_size=3).map(",".join),
    st.text(max_size=20),
)


def assert_finite(cfg: Config) -> None:
    def walk(v, path):
        if isinstance(v, bool) or v is None or isinstance(v, str):
            return
        if isinstance(v, (int, float)):
            assert math.isfinite(v), path
        elif isinstance(v, tuple):
            for i, x in enumerate(v):
                walk(x, f"{path}[{i}]")
        elif hasattr(v, "__dataclass_fields__"):
            for f in fields(v):
                walk(getattr(v, f.name), f"{path}.{f.name}")

    walk(cfg, "cfg")


@FUZZ
@given(items=st.lists(st.tuples(st.sampled_from(KEYS), VALUE_TEXT), min_size=1, max_size=3))
@example(items=[("light.sun_intensity", "nan")])  # the cases found by hand, always tried first
@example(items=[("clouds.height", "inf")])
@example(items=[("camera.position", "1e30,13,0")])
@example(items=[("clouds.scroll", "inf,0,0")])
@example(items=[("background.seed", "-5")])
@example(items=[("camera.yaw", "nan")])
def test_set_overrides_give_a_config_or_a_config_error(items):
    try:
        cfg = apply_overrides(Config(), [f"{k}={v}" for k, v in items]).validate()
    except ConfigError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert_finite(cfg)


@FUZZ
@given(text=st.one_of(st.text(max_size=40), st.tuples(st.text(max_size=12), VALUE_TEXT).map("=".join)))
def test_set_without_structure(text):
    try:
        apply_overrides(Config(), [text]).validate()
    except ConfigError:
        pass


TOML_SCALAR = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e30, -1e30, 0.0, -1.0]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**64), max_value=2**64),
    st.booleans(),
    st.text(max_size=8),
    st.sampled_from(["box", "cylinder", "sphere", "none", "r16f", "cos"]),
)


TOML_VALUE = st.recursive(
    TOML_SCALAR,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(st.sampled_from(["tiling", "weight", "kind", "position", "size", "color", "x"]), inner, max_size=4),
    ),
    max_leaves=12,
)


def _section_keys(sec):
    return [f.name for f in fields(getattr(Config(), sec))]


PRESET = st.dictionaries(
    st.sampled_from([*SECTIONS, "objects", "description", "bogus"]),
    st.one_of(
        st.dictionaries(st.sampled_from(sorted({k for s in SECTIONS for k in _section_keys(s)} | {"nope"})), TOML_VALUE, max_size=5),
        st.lists(st.dictionaries(st.sampled_from(["kind", "position", "size", "color", "x"]), TOML_VALUE, max_size=4), max_size=3),
        TOML_VALUE,
    ),
    max_size=5,
)


@FUZZ
@given(data=PRESET)
@example(data={"camera": {"position": [math.nan, 1.0, 1.0]}})
@example(data={"objects": [{"kind": "box", "position": [math.nan, 0.0, 0.0]}]})
@example(data={"light": {"sun_intensity": math.inf}})
def test_preset_tables_give_a_config_or_a_config_error(data):
    from vkclouds.presets import apply_dict

    try:
        cfg = apply_dict(Config(), data, "fuzz").validate()
    except ConfigError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert_finite(cfg)


@settings(max_examples=examples(150), deadline=None, database=None)
@given(text=st.one_of(st.text(max_size=200), st.binary(max_size=200).map(lambda b: b.decode("latin-1"))))
def test_preset_files_of_any_text(tmp_path_factory, text):
    from vkclouds.presets import load_preset

    path = tmp_path_factory.mktemp("p") / "p.toml"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    try:
        assert_finite(load_preset(str(path)))
    except ConfigError:
        pass


FLAG_VALUES = {
    "--camera": VALUE_TEXT,
    "--look-at": VALUE_TEXT,
    "--yaw": NUMBER_TEXT,
    "--pitch": NUMBER_TEXT,
    "--fov": NUMBER_TEXT,
    "--time": NUMBER_TEXT,
    "--width": NUMBER_TEXT,
    "--height": NUMBER_TEXT,
    "--seed": NUMBER_TEXT,
    "--msaa": NUMBER_TEXT,
    "--fps": NUMBER_TEXT,
    "--duration": NUMBER_TEXT,
    "--frames": NUMBER_TEXT,
}


@FUZZ
@given(
    flags=st.lists(st.sampled_from(sorted(FLAG_VALUES)).flatmap(lambda f: st.tuples(st.just(f), FLAG_VALUES[f])), min_size=1, max_size=4),
    spaced=st.booleans(),
)
def test_cli_number_flags_give_a_config_or_a_config_error(flags, spaced):
    from vkclouds.cli import build_parser, config_from_args, join_negative_values

    parser = build_parser()
    argv = ["capture", "-o", "x.png"]
    for flag, value in flags:
        argv += [flag, value] if spaced else [f"{flag}={value}"]
    try:
        args = parser.parse_args(join_negative_values(parser, argv))
        cfg = config_from_args(args)
    except ConfigError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert_finite(cfg)
    for name in ("fps", "duration"):
        v = getattr(args, name)
        assert v is None or (math.isfinite(v) and v > 0)


@pytest.mark.parametrize("lo,hi,integer", [(0, 240, False), (1, 16384, True), (-3600, 3600, False)])
def test_number_type_edges(lo, hi, integer):
    import argparse

    from vkclouds.cli import number

    parse = number(lo, hi, integer=integer)
    for bad in ("nan", "inf", "-inf", str(hi + 1), str(lo - 1), "x", ""):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(bad)
    assert parse(str(lo)) == lo and parse(str(hi)) == hi


API_ARGS = st.fixed_dictionaries(
    {}, optional={name: ANY for name in ("width", "height", "msaa", "time", "camera", "look_at", "yaw", "pitch", "preset", "overrides")}
)


@FUZZ
@given(args=API_ARGS)
def test_api_arguments_give_a_config_or_the_packages_error(args):
    """Any value for any argument of vkclouds.render / Renderer: a valid config, or the
    package's own error (never a raw ValueError, TypeError or AttributeError)."""
    from vkclouds.api import _config
    from vkclouds.errors import VkcloudsError

    a = dict(args)
    try:
        cfg = _config(
            a.get("preset"),
            a.get("overrides"),
            a.get("width"),
            a.get("height"),
            a.get("msaa"),
            a.get("time"),
            a.get("camera"),
            a.get("look_at"),
            a.get("yaw"),
            a.get("pitch"),
        )
    except VkcloudsError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert_finite(cfg)


# ---------------------------------------------------------------- sequence patterns
PATTERN = st.one_of(
    st.text(alphabet="f_%d{}:0123456789.xcs!rab/ ", min_size=1, max_size=16).map(lambda t: t + ".png"),
    st.sampled_from(
        [
            "f_%04d.png",
            "f_{frame}.png",
            "f_{frame:04d}.png",
            "f_%d_%d.png",
            "f_{frame:c}.png",
            "f_{frame:x}.png",
            "f_{}.png",
            "f_{frame}{frame}.png",
            "f_%%_%03d.png",
            "f_{{x}}_{frame:>6}.png",
            "f_%s.png",
            "f.png",
        ]
    ),
)


@FUZZ
@given(pattern=PATTERN)
def test_sequence_patterns_are_checked_or_refused(tmp_path_factory, pattern):
    """Any pattern: refused with the package's error, or one that names a distinct file for
    every frame, whose number it writes in digits (and that sequence_frames reads back)."""

    from vkclouds.errors import VkcloudsError
    from vkclouds.writers import check_sequence_pattern, is_sequence_pattern, sequence_frames, sequence_path

    folder = tmp_path_factory.mktemp("seq")
    full = str(folder / pattern)
    try:
        if not is_sequence_pattern(full):
            return
        check_sequence_pattern(full, 20)
    except VkcloudsError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    names = [sequence_path(full, i) for i in (0, 1, 7, 10, 19)]
    assert len(set(names)) == len(names)
    for n in names:
        assert os.path.dirname(n) == os.path.dirname(full) or "/" in pattern
    for n in names:
        if os.path.dirname(n) == str(folder):
            open(n, "w").close()
    if all(os.path.dirname(n) == str(folder) for n in names):
        assert sequence_frames(full) == [0, 1, 7, 10, 19]
