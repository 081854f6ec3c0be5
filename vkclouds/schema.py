"""The parameter schema: every tunable is declared once, as a dataclass field made by ``param()``
(type, default, range or choices, unit, one-line doc, and the frame-uniform member it feeds).
Everything else is derived from those declarations: validation (``check``), the one parser of
``--set`` text and TOML values (``coerce``), `vkclouds params`, the README's key table and the
viewer's tuning limits. Pure Python: no numpy, no Vulkan.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import MISSING, dataclass, field, fields, is_dataclass

from vkclouds.errors import ConfigError

# kinds: float int bool str vec3 color (vec3 in 0..1, sRGB) optvec3 (vec3 or none) layers cells
KINDS = ("float", "int", "bool", "str", "vec2", "vec3", "color", "optvec3", "layers", "cells")


@dataclass(frozen=True)
class Spec:
    kind: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    unit: str = ""
    doc: str = ""
    uniform: str | None = None  # the frame-uniform member (glsl/include/frame.glsl) this feeds, if any
    tunable: bool = True  # settable with --set and from presets


def param(
    default, lo=None, hi=None, *, doc: str, kind: str | None = None, choices=None, unit: str = "", uniform: str | None = None, tunable: bool = True
):
    """A dataclass field carrying its Spec. The kind follows the default unless given."""
    if kind is None:
        if isinstance(default, bool):
            kind = "bool"
        elif isinstance(default, int):
            kind = "int"
        elif isinstance(default, float):
            kind = "float"
        elif isinstance(default, str):
            kind = "str"
        elif isinstance(default, tuple) and len(default) == 3:
            kind = "vec3"
        else:
            raise TypeError(f"param(): give kind= for default {default!r}")
    if kind not in KINDS:  # a declaration's typo fails at import, not when a value is parsed
        raise TypeError(f"param(): unknown kind {kind!r} (one of {', '.join(KINDS)})")
    if kind == "color":
        lo, hi = 0.0, 1.0
    spec = Spec(kind, lo, hi, tuple(choices) if choices is not None else None, unit, doc, uniform, tunable)
    return field(default=default, metadata={"spec": spec})


def specs(obj_or_cls) -> list[tuple[str, Spec, object]]:
    """(field name, Spec, default) of a schema dataclass, in declaration order."""
    out = []
    for f in fields(obj_or_cls):
        spec = f.metadata.get("spec")
        if spec is not None:
            out.append((f.name, spec, f.default if f.default is not MISSING else f.default_factory()))
    return out


def fmt_num(x) -> str:
    return str(x) if isinstance(x, int) and not isinstance(x, bool) else f"{x:g}"


def _show(v) -> str:
    if isinstance(v, tuple) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        return ",".join(fmt_num(x) for x in v)
    return repr(v)


def range_text(spec: Spec) -> str:
    if spec.choices is not None:
        return ", ".join(str(c) for c in spec.choices)
    if spec.lo is None and spec.hi is None:
        return ""
    return f"{fmt_num(spec.lo)} .. {fmt_num(spec.hi)}"


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


# ---------------------------------------------------------------- validation
_VECTORS = ("vec2", "vec3", "color", "optvec3")


def check(key: str, spec: Spec, v) -> None:
    """ConfigError naming ``key`` unless ``v`` has the spec's type, is finite and in range."""
    k = spec.kind
    if k == "layers" or (v is None and k == "optvec3"):
        return  # (each layer is a schema dataclass of its own: checked by check_dataclass)
    _check_type(key, k, v)
    if spec.choices is not None:
        if v not in spec.choices:
            opts = [str(c) for c in spec.choices]
            what = f"{opts[0]} or {opts[1]}" if len(opts) == 2 else f"one of {', '.join(opts)}"
            raise ConfigError(f"{key} must be {what}, got {v!r}")
        return
    if spec.lo is None:
        return
    values = v if isinstance(v, tuple) else (v,)
    if all(spec.lo <= x <= spec.hi for x in values):
        return
    if k in (*_VECTORS, "cells"):
        srgb = " (sRGB)" if k == "color" else ""
        raise ConfigError(f"{key} components must be from {fmt_num(spec.lo)} to {fmt_num(spec.hi)}{srgb}, got {_show(v)}")
    noun = "an integer" if k == "int" else "a number"
    raise ConfigError(f"{key} must be {noun} from {fmt_num(spec.lo)} to {fmt_num(spec.hi)}, got {_show(v)}")


def _is_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _check_type(key: str, k: str, v) -> None:
    """ConfigError naming ``key`` unless ``v`` is of kind ``k`` (and finite)."""
    simple = {
        "bool": (lambda x: isinstance(x, bool), "true or false"),
        "str": (lambda x: isinstance(x, str), "a string"),
        "int": (_is_int, "an integer"),
        "float": (lambda x: _is_number(x) and math.isfinite(x), "a finite number"),
        "cells": (lambda x: isinstance(x, tuple) and all(_is_int(c) for c in x), "integers"),
    }
    if k in simple:
        ok, what = simple[k]
        if not ok(v):
            raise ConfigError(f"{key} must be {what}, got {v!r}")
    elif k in _VECTORS:
        n = 2 if k == "vec2" else 3
        if not isinstance(v, tuple) or len(v) != n or not all(_is_number(x) for x in v):
            raise ConfigError(f"{key} must be {n} numbers, got {v!r}")
        if not all(math.isfinite(x) for x in v):
            raise ConfigError(f"{key} must hold finite numbers, got {v!r}")


def check_dataclass(prefix: str, obj) -> None:
    """check() every schema field of ``obj``, and of the dataclasses it holds in lists."""
    for name, spec, _ in specs(obj):
        v = getattr(obj, name)
        check(f"{prefix}.{name}", spec, v)
        if spec.kind == "layers":
            if not isinstance(v, tuple):
                raise ConfigError(f"{prefix}.{name} must be a list, got {v!r}")
            for i, item in enumerate(v):
                if not is_dataclass(item):
                    raise ConfigError(f"{prefix}.{name}[{i}] must be a table, got {item!r}")
                check_dataclass(f"{prefix}.{name}[{i}]", item)


# ---------------------------------------------------------------- parsing: --set text and TOML values
def closest(key: str, options, cutoff: float = 0.4) -> str:
    close = difflib.get_close_matches(key, list(options), n=1, cutoff=cutoff)
    return f"; did you mean {close[0]}?" if close else f" (valid: {', '.join(options)})" if len(options) <= 12 else ""


def _text_number(text: str, integer: bool):
    t = text.strip()
    return int(t) if integer else float(t)


def coerce_text(key: str, spec: Spec, text: str, item_cls=None):
    """The value of ``--set key=text``: parsed by the spec's kind (ConfigError if it cannot be)."""
    k = spec.kind
    t = text.strip()
    try:
        if k == "bool":
            low = t.lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if k in ("int", "float"):
            return _text_number(t, k == "int")
        if k == "str":
            return t
        if k == "optvec3" and t.lower() == "none":
            return None
        if k in ("vec2", "vec3", "color", "optvec3"):
            vals = tuple(float(x) for x in t.split(","))
            if len(vals) != (2 if k == "vec2" else 3):
                raise ValueError
            return vals
        if k == "cells":
            return tuple(int(x) for x in t.split(","))
        if k == "layers":  # "1:1,2.7:0.55": tiling:weight per layer
            out = []
            for part in t.split(","):
                nums = [float(x) for x in part.split(":")]
                if not 1 <= len(nums) <= 2:
                    raise ValueError
                out.append(item_cls(*nums))
            return tuple(out)
    except (ValueError, TypeError):
        pass
    kinds = {
        "bool": "true or false",
        "int": "integer",
        "float": "number",
        "vec2": "2 comma-separated numbers",
        "vec3": "3 comma-separated numbers",
        "color": "3 comma-separated numbers",
        "optvec3": "3 comma-separated numbers (or none)",
        "cells": "comma-separated integers",
        "layers": "list of tiling:weight pairs like 1:1,2.7:0.55",
    }
    raise ConfigError(f"--set {key}: {text!r} is not a valid {kinds.get(k, k)}")


def _toml_number(x, path: str, integer: bool = False):
    if not _is_number(x) or (integer and not isinstance(x, int)):
        raise ConfigError(f"{path} must be {'an integer' if integer else 'a number'}, got {type(x).__name__} {x!r}")
    return int(x) if integer else float(x)


def _toml_list(key: str, k: str, v, item_cls):
    """A TOML array for a vector, a cell list or the layers' tables."""
    if k in _VECTORS:
        n = 2 if k == "vec2" else 3
        if not isinstance(v, list) or len(v) != n:
            got = f"{len(v)}" if isinstance(v, list) else f"{type(v).__name__} {v!r}"
            raise ConfigError(f"{key} must be a list of {n} numbers, got {got}")
        return tuple(_toml_number(x, key) for x in v)
    if k == "cells":
        if _is_int(v):
            return (v,)
        if not isinstance(v, list):
            raise ConfigError(f"{key} must be an integer or a list of integers, got {type(v).__name__} {v!r}")
        return tuple(_toml_number(x, key, True) for x in v)
    if not isinstance(v, list):
        raise ConfigError(f"{key} must be a list of tables, got {type(v).__name__} {v!r}")
    return tuple(item if isinstance(item, item_cls) else coerce_table(f"{key}[{i}]", item_cls, item) for i, item in enumerate(v))


def coerce_toml(key: str, spec: Spec, v, item_cls=None):
    """A TOML value for ``key``, type-checked by the spec's kind (ConfigError if it does not fit)."""
    k = spec.kind
    if isinstance(v, tuple) and k in (*_VECTORS, "cells", "layers"):
        v = list(v)  # Python callers (vkclouds.api) pass tuples where TOML has arrays
    if k == "bool":
        if not isinstance(v, bool):
            raise ConfigError(f"{key} must be true or false, got {type(v).__name__} {v!r}")
        return v
    if k in ("int", "float"):
        return _toml_number(v, key, k == "int")
    if k == "str":
        if not isinstance(v, str):
            raise ConfigError(f"{key} must be a string, got {type(v).__name__} {v!r}")
        return v
    if k == "optvec3" and (v is False or v == "none"):
        return None
    if k in (*_VECTORS, "cells", "layers"):
        return _toml_list(key, k, v, item_cls)
    raise ConfigError(f"{key} cannot be set")


# keys that existed once: a preset or --set that still names one is told why it went
REMOVED = {"clouds.chunk": "it never changed the picture (the GPU culls each patch); delete it"}


def unknown_key(key: str, options, name: str | None = None, cutoff: float = 0.4) -> str:
    """The ConfigError text for an unknown ``key``: why it was removed, or the valid one closest
    to ``name`` (default: the key) among ``options``."""
    if key in REMOVED:
        return f"{key!r} was removed: {REMOVED[key]}"
    return f"unknown key {key!r}{closest(name or key, options, cutoff)}"


def coerce_table(path: str, cls, table):
    """A schema dataclass ``cls`` from a TOML table: unknown keys get the closest valid one."""
    if not isinstance(table, dict):
        raise ConfigError(f"{path} must be a table, got {type(table).__name__} {table!r}")
    known = {name: (spec, default) for name, spec, default in specs(cls)}
    values = {}
    for name, v in table.items():
        if name not in known:
            raise ConfigError(unknown_key(f"{path}.{name}", list(known), name, 0.5))
        spec, _ = known[name]
        values[name] = coerce_toml(f"{path}.{name}", spec, v, getattr(cls, "ITEM", {}).get(name))
    return cls(**values)
