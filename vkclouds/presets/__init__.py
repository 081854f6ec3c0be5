"""Presets: TOML files holding any part of the configuration (built-in: default, sunset,
overcast; or any file). Every key is checked: an unknown key, a wrong type or an out-of-range
value is one ConfigError line naming the key path, the problem and the closest valid key."""

from __future__ import annotations

import difflib
import tomllib
from dataclasses import fields, replace
from pathlib import Path

from vkclouds.config import SECTIONS, Config, Layer, WorldObject
from vkclouds.errors import ConfigError

HERE = Path(__file__).resolve().parent
BUILTIN = ("default", "sunset", "overcast")
TOP_KEYS = ("description", "objects", *SECTIONS)


def builtin_path(name: str) -> Path:
    return HERE / f"{name}.toml"


def describe() -> list[tuple[str, str]]:
    out = []
    for name in BUILTIN:
        data = tomllib.loads(builtin_path(name).read_text())
        out.append((name, str(data.get("description", ""))))
    return out


def load_preset(spec: str | None) -> Config:
    """``default``/``sunset``/``overcast`` or a path to a TOML file -> a validated Config."""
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
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"preset {label}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"preset {label}: cannot read it: {exc}") from None
    cfg = apply_dict(Config(), data, label)
    try:
        return cfg.validate()
    except ConfigError as exc:
        raise ConfigError(f"preset {label}: {exc}") from None


def _closest(key: str, options) -> str:
    close = difflib.get_close_matches(key, list(options), n=1, cutoff=0.5)
    return f"; did you mean {close[0]}?" if close else f" (valid: {', '.join(options)})"


def apply_dict(cfg: Config, data: dict, label: str) -> Config:
    for top, value in data.items():
        if top not in TOP_KEYS:
            raise ConfigError(f"preset {label}: unknown key {top!r}{_closest(top, TOP_KEYS)}")
        if top == "description":
            continue
        if top == "objects":
            cfg = replace(cfg, objects=tuple(_object(o, i, label) for i, o in enumerate(_list(value, "objects", label))))
            continue
        if not isinstance(value, dict):
            raise ConfigError(f"preset {label}: {top} must be a table ([{top}]), got {type(value).__name__}")
        group = getattr(cfg, top)
        names = [f.name for f in fields(group)]
        changes = {}
        for key, v in value.items():
            path = f"{top}.{key}"
            if key not in names:
                raise ConfigError(f"preset {label}: unknown key {path!r}{_closest(path, [f'{top}.{n}' for n in names])}")
            changes[key] = _convert(v, getattr(group, key), path, label)
        if top == "noise" and "cells" in changes and "format" not in changes:
            # the render volume is half-float: one channel r16f, several rgba16f
            changes["format"] = "r16f" if len(changes["cells"]) == 1 else "rgba16f"
        try:
            cfg = replace(cfg, **{top: replace(group, **changes)})
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"preset {label}: [{top}]: {exc}") from None
    return cfg


def _list(v, path, label):
    if not isinstance(v, list):
        raise ConfigError(f"preset {label}: {path} must be a list, got {type(v).__name__}")
    return v


def _number(v, path, label, integer=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"preset {label}: {path} must be {kind}, got {type(v).__name__} {v!r}")
    return int(v) if integer else float(v)


def _convert(v, current, path: str, label: str):
    if path == "clouds.layers":
        out = []
        for i, item in enumerate(_list(v, path, label)):
            if not isinstance(item, dict) or set(item) - {"tiling", "weight"}:
                raise ConfigError(f"preset {label}: {path}[{i}] must be a table with tiling and weight")
            out.append(Layer(_number(item.get("tiling", 1.0), f"{path}[{i}].tiling", label), _number(item.get("weight", 1.0), f"{path}[{i}].weight", label)))
        return tuple(out)
    if path == "noise.cells":
        if isinstance(v, int) and not isinstance(v, bool):
            return (v,)
        return tuple(_number(x, path, label, integer=True) for x in _list(v, path, label))
    if path == "camera.look_at" and (v is False or v == "none"):
        return None
    if isinstance(current, bool):
        if not isinstance(v, bool):
            raise ConfigError(f"preset {label}: {path} must be true or false, got {type(v).__name__} {v!r}")
        return v
    if isinstance(current, int):
        return _number(v, path, label, integer=True)
    if isinstance(current, float):
        return _number(v, path, label)
    if isinstance(current, str) or (current is None and path == "noise.format"):
        if not isinstance(v, str):
            raise ConfigError(f"preset {label}: {path} must be a string, got {type(v).__name__} {v!r}")
        return v
    if isinstance(current, tuple) or current is None:
        vals = _list(v, path, label)
        n = len(current) if current is not None else 3
        if len(vals) != n:
            raise ConfigError(f"preset {label}: {path} must be a list of {n} numbers, got {len(vals)}")
        return tuple(_number(x, path, label) for x in vals)
    raise ConfigError(f"preset {label}: {path} cannot be set from a preset")


def _object(o, i: int, label: str) -> WorldObject:
    path = f"objects[{i}]"
    if not isinstance(o, dict):
        raise ConfigError(f"preset {label}: {path} must be a table ([[objects]])")
    names = [f.name for f in fields(WorldObject)]
    for k in o:
        if k not in names:
            raise ConfigError(f"preset {label}: unknown key '{path}.{k}'{_closest(k, names)}")
    base = WorldObject()
    kind = o.get("kind", base.kind)
    if not isinstance(kind, str):
        raise ConfigError(f"preset {label}: {path}.kind must be a string, got {kind!r}")
    vals = [_convert(o[n], getattr(base, n), f"{path}.{n}", label) if n in o else getattr(base, n) for n in ("position", "size", "color")]
    return WorldObject(kind, *vals)
