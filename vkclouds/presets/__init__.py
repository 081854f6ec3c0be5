"""Presets: TOML files holding any part of the configuration (built-in: default, sunset,
overcast, clearings, dawn, dusk, night, islands; or any file). Every key is checked: an unknown key, a wrong type or an out-of-range
value is one ConfigError line naming the key path, the problem and the closest valid key."""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
from dataclasses import replace
from pathlib import Path

import tomli_w

from vkclouds.config import DEFAULT_DAY, SECTIONS, Bookmark, Config, DayKey, WorldObject, set_value
from vkclouds.errors import ConfigError
from vkclouds.schema import closest, coerce_table, specs

HERE = Path(__file__).resolve().parent
BUILTIN = ("default", "sunset", "overcast", "clearings", "dawn", "dusk", "night", "islands")
TOP_KEYS = ("description", "objects", "day", "bookmarks", *SECTIONS)


def builtin_path(name: str) -> Path:
    return HERE / f"{name}.toml"


def describe() -> list[tuple[str, str]]:
    out = []
    for name in BUILTIN:
        data = tomllib.loads(builtin_path(name).read_text())
        out.append((name, str(data.get("description", ""))))
    return out


TOO_DEEP = "a value is nested too deeply (arrays within arrays)"  # a RecursionError, in TOML's parser or ours


def load_preset(spec: str | None) -> Config:
    """A built-in name (BUILTIN) or a path to a TOML file -> a validated Config."""
    data, label = _read(spec)
    base = HERE if (spec or "default") in BUILTIN else Path(spec).resolve().parent
    try:
        cfg = apply_dict(Config(), data, label, base)
    except RecursionError:  # a value nested thousands deep: no key takes one
        raise ConfigError(f"preset {label}: {TOO_DEEP}") from None
    try:
        return cfg.validate()
    except ConfigError as exc:
        raise ConfigError(f"preset {label}: {exc}") from None


def preset_sets(spec: str | None, key: str) -> bool:
    """Whether the preset names ``key`` (like ``render.msaa``) itself, rather than leaving it
    to the default (the viewer's sample count follows the device unless a preset says)."""
    data, _ = _read(spec)
    top, _, rest = key.partition(".")
    section = data.get(top)
    return isinstance(section, dict) and rest in section


def _read(spec: str | None) -> tuple[dict, str]:
    spec = spec or "default"
    if spec in BUILTIN:
        path, label = builtin_path(spec), spec
    else:
        path, label = Path(spec), spec
        if path.exists() and not path.is_file():
            raise ConfigError(f"preset {spec}: it is {'a directory' if path.is_dir() else 'not a regular file'}; give a TOML file")
        if not path.is_file():
            close = difflib.get_close_matches(spec, BUILTIN, n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise ConfigError(f"preset {spec!r} is neither a built-in ({', '.join(BUILTIN)}) nor a file{hint}")
    try:
        return tomllib.loads(path.read_text()), label
    except RecursionError:
        raise ConfigError(f"preset {label}: {TOO_DEEP}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"preset {label}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"preset {label}: cannot read it: {exc}") from None


def apply_dict(cfg: Config, data: dict, label: str, base: Path | None = None) -> Config:
    """``cfg`` with a parsed TOML preset applied: the same schema parser as ``--set``
    (vkclouds.config.set_value), each error prefixed with the preset's name. A mesh object's
    relative ``path`` and a relative ``render.ocio_config`` are taken from ``base`` (the preset
    file's folder)."""
    try:
        return _apply(cfg, data, base)
    except ConfigError as exc:
        raise ConfigError(f"preset {label}: {exc}") from None


# the list sections of a preset: key -> (the dataclass of an item, what the tables are called)
_LISTS = {"objects": (WorldObject, "[[objects]]"), "bookmarks": (Bookmark, "[[bookmarks]]"), "day": (DayKey, "[[day]] colour keys")}


def _apply(cfg: Config, data: dict, base: Path | None = None) -> Config:
    if not isinstance(data, dict):
        raise ConfigError(f"a preset is a table of sections, got {type(data).__name__}")
    for top, value in data.items():
        if top not in TOP_KEYS:
            raise ConfigError(f"unknown key {top!r}{closest(top, TOP_KEYS, 0.5)}")
        if top == "description":
            continue
        cfg = _apply_list(cfg, top, value, base) if top in _LISTS else _apply_section(cfg, top, value, base)
    return cfg


def _apply_list(cfg: Config, top: str, value, base: Path | None) -> Config:
    """A list of tables ([[objects]], [[bookmarks]], [[day]]): a mesh's relative path is beside the preset."""
    kind, what = _LISTS[top]
    if not isinstance(value, list):
        raise ConfigError(f"{top} must be a list of tables ({what}), got {type(value).__name__}")
    items = tuple(coerce_table(f"{top}[{i}]", kind, o) for i, o in enumerate(value))
    if top == "objects" and base is not None:
        items = tuple(replace(o, path=str(base / o.path)) if o.path and not Path(o.path).is_absolute() else o for o in items)
    return replace(cfg, **{top: items})


def _apply_section(cfg: Config, top: str, value, base: Path | None) -> Config:
    """A section's table ([clouds], [camera], ...): each key through set_value; a weather map's
    and an OpenColorIO config's relative paths are beside the preset."""
    if not isinstance(value, dict):
        raise ConfigError(f"{top} must be a table ([{top}]), got {type(value).__name__}")
    if top == "camera" and ("yaw" in value or "pitch" in value) and "look_at" not in value:
        # a heading given without a point to look at is the heading to use: the default
        # camera's look_at would win over it, silently (a table with both keeps its look_at)
        cfg = replace(cfg, camera=replace(cfg.camera, look_at=None))
    for key, v in value.items():
        beside = isinstance(v, str) and v and base is not None
        if (top, key) == ("clouds", "weather_map") and beside:
            v = str(base / v)  # beside the preset (an absolute path stays as it is)
        if (top, key) == ("render", "ocio_config") and beside and not v.startswith("ocio://"):
            v = str(base / v)  # beside the preset, as a mesh's path is (an absolute path stays as it is)
        cfg = set_value(cfg, f"{top}.{key}", v, text=False)
    return cfg


def _toml_value(v):
    if isinstance(v, tuple):
        return [_toml_value(x) for x in v]
    if dataclasses.is_dataclass(v):
        return {name: _toml_value(getattr(v, name)) for name, _, _ in specs(v)}
    return v


def preset_text(cfg: Config, description: str = "") -> str:
    """``cfg`` as a TOML preset that load_preset() reads back to the same config: every
    parameter that differs from the default, the camera always, the objects, day keys and
    bookmarks where they are not the defaults."""
    base = Config()
    data: dict = {"description": description} if description else {}
    for sec in SECTIONS:
        group, default = getattr(cfg, sec), getattr(base, sec)
        table = {}
        for name, _, _ in specs(group):
            v = getattr(group, name)
            if sec == "camera" or v != getattr(default, name):
                table[name] = "none" if v is None else _toml_value(v)
        if table:
            data[sec] = table
    if cfg.objects:
        data["objects"] = [_toml_value(o) for o in cfg.objects]
    if cfg.day != DEFAULT_DAY:
        data["day"] = [_toml_value(k) for k in cfg.day]
    if cfg.bookmarks:
        data["bookmarks"] = [_toml_value(b) for b in cfg.bookmarks]
    return tomli_w.dumps(data)
