"""Every render parameter in one validated, frozen configuration shared by capture and viewer.

``apply_overrides(cfg, ["clouds.displacement=4"])`` is what ``--set`` does: the key path must
exist (an unknown key gets the closest valid one), the value is parsed as the field's type, and
``validate()`` names the field and its allowed range.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field, fields, replace

from vkclouds.errors import ConfigError
from vkclouds.noise.params import NoiseParams

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Layer:
    """One displacement layer: noise tiling factor and weight (the seed's ``tile``)."""

    tiling: float = 1.0
    weight: float = 1.0


@dataclass(frozen=True)
class CameraConfig:
    position: Vec3 = (0.0, 13.0, 0.0)
    look_at: Vec3 | None = (0.0, 3.0, -45.0)  # None: use yaw/pitch
    yaw: float = 0.0  # degrees, 0 looks down -z, positive turns right
    pitch: float = -12.0  # degrees, negative looks down
    fov: float = 60.0  # vertical, degrees
    near: float = 0.1
    far: float = 2000.0


@dataclass(frozen=True)
class CloudConfig:
    radius: float = 60.0  # metres: the round plane of 1x1 m patches around the camera
    height: float = 0.0  # plane height (world y)
    displacement: float = 16.0  # metres, the seed's _Displacement
    bump: float = 16.0  # the seed's _BumpIntensity
    tiling: Vec3 = (1.6, 1.6, 1.6)  # the seed's _Tiling1 (noise periods per 100 m)
    scroll: Vec3 = (0.004, 0.010, 0.002)  # the seed's _Tiling2: noise units per second
    layers: tuple[Layer, ...] = (Layer(1.0, 1.0), Layer(2.7, 0.55))
    edge_px: float = 36.0  # tessellation target: projected edge length in pixels
    max_level: float = 64.0  # clamped further to the device's maxTessellationGenerationLevel
    chunk: int = 8  # metres per side of the CPU-culled chunks of the plane
    fade_start: float = 0.70  # fraction of the radius where the plane starts fading into fog
    fade_end: float = 0.92


@dataclass(frozen=True)
class LightConfig:
    sun_elevation: float = 30.0  # degrees above the horizon
    sun_azimuth: float = -60.0  # degrees from -z (the default view direction), positive right
    sun_color: Vec3 = (1.0, 0.96, 0.88)  # sRGB
    sun_intensity: float = 0.85
    wrap: float = 0.6  # wrapped diffuse: 0 Lambert, 1 half-Lambert
    albedo: Vec3 = (1.0, 1.0, 1.0)
    sky_ambient: Vec3 = (0.62, 0.76, 0.98)  # sRGB, ambient from above
    bounce_ambient: Vec3 = (0.78, 0.74, 0.86)  # sRGB, ambient from below (cloud bounce)
    ambient: float = 0.42
    sky_zenith: Vec3 = (0.20, 0.45, 0.90)  # sRGB
    sky_horizon: Vec3 = (0.70, 0.84, 0.98)  # sRGB


@dataclass(frozen=True)
class FogConfig:
    color: Vec3 = (0.84, 0.90, 0.98)  # sRGB, the solid fog colour
    start: float = 25.0  # metres from the camera
    end: float = 900.0
    band: float = 3.0  # metres: world geometry fades to fog over this band below the cloud surface
    clouds: bool = True  # estimate the cloud surface beyond the mesh from the noise (glsl/include/fog.glsl)


@dataclass(frozen=True)
class BackgroundConfig:
    """Distant noise-shaped cloud billboards around the horizon, lit through by the sun."""

    enabled: bool = True
    count: int = 12
    distance: float = 900.0  # metres from the camera (they follow it, like the sky)
    height: float = -40.0  # base height relative to the plane (below it: the base hides in the haze)
    size: float = 260.0  # billboard width in metres (height is half of it)
    azimuth: float = 0.0  # degrees: where the first one stands (0 = -z), the rest evenly around
    seed: int = 1
    coverage: float = 0.55  # 0..1: how much of each billboard is cloud
    color: Vec3 = (0.97, 0.97, 1.0)  # sRGB
    transmission: float = 1.2  # sun light through thin cloud, towards the sun
    phase_g: float = 0.6  # Henyey-Greenstein forward scattering
    silver: float = 1.6  # extra brightness of back-lit edges


@dataclass(frozen=True)
class WorldObject:
    """A simple mesh placed in the world: box (size = x, y, z extents), cylinder (size = diameter,
    height, unused) or sphere (size = diameter, unused, unused); position is the bottom centre
    (the centre for a sphere)."""

    kind: str = "box"
    position: Vec3 = (0.0, 0.0, 0.0)
    size: Vec3 = (1.0, 1.0, 1.0)
    color: Vec3 = (0.8, 0.8, 0.8)  # sRGB


OBJECT_KINDS = ("box", "cylinder", "sphere")


@dataclass(frozen=True)
class RenderConfig:
    width: int = 1280
    height: int = 720
    msaa: int = 4
    time: float = 0.0


@dataclass(frozen=True)
class Config:
    noise: NoiseParams = field(default_factory=lambda: NoiseParams(format="r16f"))
    clouds: CloudConfig = field(default_factory=CloudConfig)
    light: LightConfig = field(default_factory=LightConfig)
    fog: FogConfig = field(default_factory=FogConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    background: BackgroundConfig = field(default_factory=BackgroundConfig)
    objects: tuple[WorldObject, ...] = ()

    def validate(self, max_dimension: int | None = None) -> Config:
        r, c, cam, lt, fog = self.render, self.clouds, self.camera, self.light, self.fog
        self.noise.validate()
        _check_types_and_ranges(self)
        limit = max_dimension or 16384
        for name, v in (("render.width", r.width), ("render.height", r.height)):
            if not isinstance(v, int) or not 1 <= v <= limit:
                raise ConfigError(f"{name} must be an integer from 1 to {limit} (maxImageDimension2D), got {v!r}")
        if r.msaa not in (1, 4):
            raise ConfigError(f"render.msaa must be 1 or 4, got {r.msaa!r}")
        _range("render.time", r.time, -1e6, 1e6)
        _range("clouds.radius", c.radius, 2, 400)
        _range("clouds.displacement", c.displacement, 0, 100)
        _range("clouds.bump", c.bump, 0, 100)
        _range("clouds.edge_px", c.edge_px, 1, 1000)
        _range("clouds.max_level", c.max_level, 1, 64)
        _range("clouds.fade_start", c.fade_start, 0, 1)
        _range("clouds.fade_end", c.fade_end, c.fade_start, 1)
        if not 1 <= len(c.layers) <= 4:
            raise ConfigError(f"clouds.layers must hold 1 to 4 layers, got {len(c.layers)}")
        for i, layer in enumerate(c.layers):
            _range(f"clouds.layers[{i}].tiling", layer.tiling, 0.05, 64)
            _range(f"clouds.layers[{i}].weight", layer.weight, 0, 10)
        if not isinstance(c.chunk, int) or not 1 <= c.chunk <= 64:
            raise ConfigError(f"clouds.chunk must be an integer from 1 to 64, got {c.chunk!r}")
        _range("camera.fov", cam.fov, 5, 150)
        _range("camera.near", cam.near, 1e-3, 100)
        _range("camera.far", cam.far, cam.near * 2, 1e6)
        _range("camera.pitch", cam.pitch, -89.9, 89.9)
        if cam.look_at is not None and all(abs(a - b) < 1e-6 for a, b in zip(cam.look_at, cam.position, strict=True)):
            raise ConfigError("camera.look_at must differ from camera.position")
        _range("light.sun_elevation", lt.sun_elevation, -90, 90)
        _range("light.wrap", lt.wrap, 0, 1)
        _range("fog.start", fog.start, 0, 1e5)
        _range("fog.end", fog.end, fog.start + 1e-3, 1e6)
        _range("fog.band", fog.band, 0.01, 100)
        bg = self.background
        if not isinstance(bg.count, int) or not 0 <= bg.count <= 64:
            raise ConfigError(f"background.count must be an integer from 0 to 64, got {bg.count!r}")
        _range("background.distance", bg.distance, 50, cam.far * 0.95)
        _range("background.height", bg.height, -1000, 5000)
        _range("background.size", bg.size, 1, 5000)
        _range("background.coverage", bg.coverage, 0, 1)
        _range("background.transmission", bg.transmission, 0, 10)
        _range("background.phase_g", bg.phase_g, 0, 0.95)
        _range("background.silver", bg.silver, 0, 10)
        if len(self.objects) > 256:
            raise ConfigError(f"objects: at most 256, got {len(self.objects)}")
        for i, o in enumerate(self.objects):
            if o.kind not in OBJECT_KINDS:
                raise ConfigError(f"objects[{i}].kind must be one of {', '.join(OBJECT_KINDS)}, got {o.kind!r}")
            for x in o.size:
                _range(f"objects[{i}].size", x, 0.01, 10000)
            for x in o.color:
                _range(f"objects[{i}].color", x, 0, 1)
        for group in (lt, fog, bg):
            for f in fields(group):
                v = getattr(group, f.name)
                if isinstance(v, tuple) and f.name != "layers":
                    for x in v:
                        if not 0 <= x <= 1 and f.name.endswith(("color", "ambient", "zenith", "horizon", "albedo")):
                            raise ConfigError(f"{_section(group)}.{f.name} components must be from 0 to 1 (sRGB), got {v}")
        return self


# Fixed ranges of the fields not checked one by one in validate(); every number anywhere in the
# config must also be finite (NaN, inf and 1e30 are refused with the key's name).
RANGES = {
    "clouds.height": (-1e4, 1e4),
    "clouds.tiling": (1e-3, 1000.0),
    "clouds.scroll": (-10.0, 10.0),
    "light.sun_azimuth": (-3600.0, 3600.0),
    "light.sun_intensity": (0.0, 100.0),
    "light.ambient": (0.0, 10.0),
    "camera.position": (-1e6, 1e6),
    "camera.look_at": (-1e6, 1e6),
    "camera.yaw": (-3600.0, 3600.0),
    "background.azimuth": (-3600.0, 3600.0),
    "background.seed": (0, 2**31 - 1),
}
OBJECT_POSITION_RANGE = (-1e6, 1e6)


def _check_value(name: str, v, default) -> None:
    """Type (bool, int, float, tuples of numbers) as the default's; every number finite; the
    RANGES entry if there is one."""
    if isinstance(default, bool):
        if not isinstance(v, bool):
            raise ConfigError(f"{name} must be true or false, got {v!r}")
        return
    if isinstance(default, int):
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(f"{name} must be an integer, got {v!r}")
    elif isinstance(default, float):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{name} must be a finite number, got {v!r}")
    elif isinstance(default, tuple) or (default is None and name in OPTIONAL_KEYS):
        if v is None and name in OPTIONAL_KEYS:
            return
        if not isinstance(v, tuple) or (default is not None and len(v) != len(default)):
            raise ConfigError(f"{name} must be {len(default) if default else 3} numbers, got {v!r}")
        for x in v:
            if isinstance(x, (Layer, WorldObject)):
                continue
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise ConfigError(f"{name} must hold finite numbers, got {v!r}")
    else:
        return
    if name in RANGES:
        lo, hi = RANGES[name]
        for x in (v if isinstance(v, tuple) else (v,)):
            if not lo <= x <= hi:
                raise ConfigError(f"{name} must be from {_num(lo)} to {_num(hi)}, got {_show(v)}")


def _num(x) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _show(v) -> str:
    return ",".join(f"{x:g}" for x in v) if isinstance(v, tuple) else f"{v!r}"


def _check_types_and_ranges(cfg: Config) -> None:
    for sec in SECTIONS:
        if sec == "noise":
            continue
        group = getattr(cfg, sec)
        base = type(group)()
        for f in fields(group):
            if f.name == "layers":
                for i, layer in enumerate(group.layers):
                    if not isinstance(layer, Layer):
                        raise ConfigError(f"clouds.layers[{i}] must be a layer (tiling:weight), got {layer!r}")
                    for attr in ("tiling", "weight"):
                        x = getattr(layer, attr)
                        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                            raise ConfigError(f"clouds.layers[{i}].{attr} must be a finite number, got {x!r}")
                continue
            _check_value(f"{sec}.{f.name}", getattr(group, f.name), getattr(base, f.name))
    for i, o in enumerate(cfg.objects):
        if not isinstance(o, WorldObject):
            raise ConfigError(f"objects[{i}] must be a world object, got {o!r}")
        for attr in ("position", "size", "color"):
            v = getattr(o, attr)
            if not isinstance(v, tuple) or len(v) != 3 or any(
                    isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in v):
                raise ConfigError(f"objects[{i}].{attr} must be 3 finite numbers, got {v!r}")
        lo, hi = OBJECT_POSITION_RANGE
        if not all(lo <= x <= hi for x in o.position):
            raise ConfigError(f"objects[{i}].position must be from {lo:g} to {hi:g}, got {_show(o.position)}")


def _section(obj) -> str:
    return {CameraConfig: "camera", CloudConfig: "clouds", LightConfig: "light", FogConfig: "fog", RenderConfig: "render",
            BackgroundConfig: "background"}.get(type(obj), "?")


def _range(name: str, v, lo, hi) -> None:
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not lo <= v <= hi:
        raise ConfigError(f"{name} must be a number from {lo:g} to {hi:g}, got {v!r}")


# ---------------------------------------------------------------- --set key=value
OPTIONAL_KEYS = {"camera.look_at"}  # "none" unsets them (camera.look_at=none: use yaw/pitch)

SECTIONS = ("noise", "clouds", "light", "fog", "camera", "render", "background")


def all_keys(cfg: Config) -> list[str]:
    out = []
    for sec in SECTIONS:
        for f in fields(getattr(cfg, sec)):
            out.append(f"{sec}.{f.name}")
    return out


def _parse(text: str, current, key: str):
    text = text.strip()
    try:
        if isinstance(current, bool):
            low = text.lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if isinstance(current, int):
            return int(text)
        if isinstance(current, float):
            return float(text)
        if key.endswith(".layers"):
            # "1:1,2.7:0.55": tiling:weight per layer
            return tuple(Layer(*(float(x) for x in part.split(":"))) for part in text.split(",") if part)
        if key.endswith(".cells"):
            return tuple(int(x) for x in text.split(","))
        if isinstance(current, str) or current is None and key.endswith("format"):
            return text
        if isinstance(current, tuple) or current is None:
            if text.lower() == "none" and key in OPTIONAL_KEYS:
                return None
            vals = tuple(float(x) for x in text.split(","))
            if current is not None and len(vals) != len(current):
                raise ValueError
            if current is None and len(vals) != 3:
                raise ValueError
            return vals
    except (ValueError, TypeError):
        pass
    kind = type(current).__name__ if current is not None else "3 numbers"
    if isinstance(current, tuple):
        kind = f"{len(current)} comma-separated numbers"
    raise ConfigError(f"--set {key}: {text!r} is not a valid {kind}")


def apply_overrides(cfg: Config, items: list[str]) -> Config:
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set wants key=value (e.g. clouds.displacement=4), got {item!r}")
        key, value = item.split("=", 1)
        key = key.strip()
        keys = all_keys(cfg)
        if key not in keys:
            close = difflib.get_close_matches(key, keys, n=1, cutoff=0.4)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise ConfigError(f"--set: unknown key {key!r}{hint}")
        sec, name = key.split(".", 1)
        group = getattr(cfg, sec)
        new = _parse(value, getattr(group, name), key)
        try:
            group = replace(group, **{name: new})
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"--set {key}: {exc}") from None
        cfg = replace(cfg, **{sec: group})
    return cfg


def as_dict(cfg: Config) -> dict:
    return dataclasses.asdict(cfg)
