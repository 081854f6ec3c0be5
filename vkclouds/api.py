"""The Python API: arrays, not files. `vkclouds capture` renders its stills and animations
through ``Renderer`` (vkclouds/cli.py); errors are the CLI's error classes (vkclouds.errors:
ConfigError for a bad parameter, NoVulkanDriver, ...).

    import vkclouds
    img = vkclouds.render(width=640, height=360, time=2.0, overrides={"clouds.displacement": 10})
    with vkclouds.Renderer(width=320, height=180) as r:      # many frames on one context
        frames = [r.render(time=t / 30) for t in range(30)]
    vol = vkclouds.noise(size=64, cells=(4, 8))               # the stored texels, [z, y, x, channel]
"""

from __future__ import annotations

import contextlib
import numbers
import os
from collections.abc import Mapping

import numpy as np

from vkclouds.colour import linear_to_srgb_u8
from vkclouds.config import Config, resolve, schema_rows
from vkclouds.display import resolve_view
from vkclouds.errors import ConfigError, RendererClosed
from vkclouds.gpu import Context
from vkclouds.gpu.selection import noise_requirements
from vkclouds.noise_params import NoiseParams, to_float
from vkclouds.presets import describe
from vkclouds.presets import load_preset as _load
from vkclouds.renderer.scene import Scene
from vkclouds.scene.camera import Camera, face_cameras
from vkclouds.scene.skybox import convention as check_convention
from vkclouds.scene.skybox import engine_faces, panorama
from vkclouds.worley.volume import generate

__all__ = ["Renderer", "render", "noise", "list_presets", "load_preset", "params"]


def list_presets() -> dict[str, str]:
    """The built-in presets: name -> description."""
    return dict(describe())


def load_preset(name_or_path: str | None = None):
    """A validated Config (frozen dataclasses: cfg.clouds.displacement, cfg.objects, ...)."""
    return _load(name_or_path)


def params() -> list[dict]:
    """Every parameter: key, type, default, range, unit, doc (as `vkclouds params --json`)."""
    return schema_rows()


def _integer(name: str, v) -> int:
    """An integer argument: int or numpy integer (not bool, not a float)."""
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise ConfigError(f"{name} must be an integer, got {v!r}")
    return int(v)


def _number(name: str, v) -> float:
    """A real argument: int, float or numpy number (not bool, not text)."""
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise ConfigError(f"{name} must be a number, got {v!r}")
    return float(v)


def _point(name: str, v) -> tuple[float, float, float]:
    """Three numbers (a tuple, list or numpy array)."""
    if isinstance(v, str | bytes) or not hasattr(v, "__len__") or len(v) != 3:
        raise ConfigError(f"{name} must be three numbers (x, y, z), got {v!r}")
    return tuple(_number(name, x) for x in v)


def _config(preset, overrides, width, height, msaa, time, camera, look_at, yaw, pitch):
    """The arguments checked as Python values, then the config through the CLI's boundary
    (config.resolve: the preset's values where an argument is None, overrides last, validated once)."""
    if isinstance(preset, Config):
        cfg = preset
    elif preset is None or isinstance(preset, str | os.PathLike):
        cfg = load_preset(None if preset is None else os.fspath(preset))
    else:
        raise ConfigError(f"preset must be a built-in preset's name, a TOML file's path or a Config, got {preset!r}")
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ConfigError(f"overrides must be a dict of key: value, like {{'clouds.displacement': 10}}, got {overrides!r}")
    items = []
    for key, value in (overrides or {}).items():
        if not isinstance(key, str):
            raise ConfigError(f"overrides: a key is a parameter's name, like 'clouds.displacement', got {key!r}")
        if isinstance(value, np.generic):
            value = value.item()
        elif isinstance(value, np.ndarray):
            value = value.tolist()
        items.append((key, value, isinstance(value, str)))
    return resolve(
        cfg,
        overrides=items,
        width=None if width is None else _integer("width", width),
        height=None if height is None else _integer("height", height),
        msaa=None if msaa is None else _integer("msaa", msaa),
        time=None if time is None else _number("time", time),
        position=None if camera is None else _point("camera", camera),
        look_at=None if look_at is None else _point("look_at", look_at),
        yaw=None if yaw is None else _number("yaw", yaw),
        pitch=None if pitch is None else _number("pitch", pitch),
    )


def _gpu(gpu):
    if gpu is not None and not isinstance(gpu, str):
        raise ConfigError(f"gpu must be (part of) a device's name, like 'NVIDIA' or 'llvmpipe', got {gpu!r}")
    return gpu


class Renderer:
    """One Vulkan context, noise volume and renderer for many frames of one size and sample
    count. ``render()`` takes per-frame time, camera and overrides (a changed noise, size or
    plane radius or ring cell needs a new Renderer).

    Thread-safe: ``render()``, ``render_config()`` and ``close()`` may be called from any thread.
    Frames are rendered one at a time (a lock of the Vulkan context, shared by every Renderer
    on that context), so two threads get the right pixels each but no speed-up; ``close()``
    waits for a frame in progress. Any use after ``close()`` raises RendererClosed."""

    def __init__(
        self,
        *,
        preset=None,
        overrides: dict | None = None,
        width: int | None = None,
        height: int | None = None,
        msaa: int | None = None,
        camera=None,
        look_at=None,
        yaw=None,
        pitch=None,
        gpu: str | None = None,
        validation: bool | None = None,
        use_cache: bool = True,
        ctx=None,
        hdr: bool = False,
    ):
        """``preset``: a built-in name, a TOML path or a Config; ``ctx``: an open
        vkclouds.gpu.Context to render on (its owner closes it), else one of our own; ``hdr``:
        render to a float target, and return float32 linear-light RGBA, unclipped (the sun's disc
        at thousands), instead of 8-bit sRGB."""
        if not isinstance(hdr, bool):
            raise ConfigError(f"hdr must be True or False, got {hdr!r}")
        self.hdr = hdr
        self.cfg = _config(preset, overrides, width, height, msaa, None, camera, look_at, yaw, pitch)
        self._own_ctx = ctx is None
        self.scene = None
        self.ctx = Context(validation=validation, gpu=_gpu(gpu)) if ctx is None else ctx
        self._lock = self.ctx.lock
        try:
            self.cfg = self.cfg.validate(self.ctx.limits.maxImageDimension2D)
            r = self.cfg.render
            view = None if hdr else resolve_view(r.view, r.display, r.ocio_config)
            self.view = view  # the OpenColorIO display/view 8-bit frames go through (None: sRGB)
            self.scene = Scene.open(self.ctx, self.cfg, use_cache=use_cache, hdr=hdr, lut=None if view is None else view.bake())
        except BaseException:
            if self._own_ctx:
                self.ctx.close(check=False)
            raise

    @property
    def device(self) -> str:
        with self._lock:
            return self._open().ctx.device_name

    def _open(self) -> Renderer:
        if self.scene is None:
            raise RendererClosed("this vkclouds.Renderer is closed: make a new one (or render inside its with block)")
        return self

    def render(self, time: float | None = None, *, camera=None, look_at=None, yaw=None, pitch=None, overrides: dict | None = None, aovs=()):
        """One frame as an (height, width, 4) uint8 sRGB array (float32 linear light for an
        ``hdr`` Renderer); with ``aovs`` (any of "depth",
        "normal", "mask"), a dict of it ("beauty") and those render passes as float32 arrays:
        depth [H, W] in metres along the camera's axis (inf: sky), normal [H, W, 3] the
        geometric world normal, mask [H, W, 4] the coverage of sea, background clouds, objects
        and sky."""
        with self._lock:
            cfg = _config(self._open().cfg, overrides, None, None, None, time, camera, look_at, yaw, pitch)
            return self.render_config(cfg, aovs=aovs)

    def set_weather(self, texels) -> None:
        """Paint the weather map from a numpy array instead of clouds.weather_map's file: float or
        integer [h, w], [h, w, 3] or [h, w, 4] (red: where there are clouds, green: how deep the
        valleys sink; 0 to 1, or the integer type's range), placed by clouds.weather_origin and
        clouds.weather_extent. None goes back to the file. Bad arrays raise ConfigError."""
        self._open().scene.renderer.set_weather(texels)

    def render_config(self, cfg, aovs=()):
        """One frame of a whole Config (of this Renderer's size, msaa, radius, ring cell, noise and objects);
        ``aovs`` as for render()."""
        names = aov_names(aovs)
        with self._lock:
            self._open()
            image = self._render_config(cfg)
            if not names:
                return image
            return {"beauty": image, **self.scene.render_aovs(cfg, names)}

    def cube_faces(self, time: float | None = None, *, camera=None, overrides: dict | None = None) -> dict[str, np.ndarray]:
        """The scene from the camera's position as the six 90-degree faces of a cube map, +X -X
        +Y -Y +Z -Z named px nx py ny pz nz (in that order), each (size, size, 4) uint8 sRGB
        (float32 linear for an ``hdr`` Renderer); the Renderer must be square (width == height:
        the face size)."""
        with self._lock:
            cfg = _config(self._open().cfg, overrides, None, None, None, time, camera, None, None, None)
            if cfg.render.width != cfg.render.height:
                raise ConfigError(
                    f"cube faces are square: make the Renderer with width == height (the face size), not {cfg.render.width}x{cfg.render.height}"
                )
            self._check_fixed(cfg)
            eye = Camera.from_config(cfg.camera)
            return {name: self._pixels(self.scene.render_view(cfg, cam)) for name, cam in face_cameras(eye.position, eye.near, eye.far)}

    def _check_fixed(self, cfg) -> None:
        def fixed(c):
            r = c.render
            return (r.width, r.height, r.msaa, r.view, r.display, r.ocio_config, c.clouds.radius, c.clouds.ring_cell, c.noise, c.objects)

        if fixed(cfg) != fixed(self.cfg):
            raise ConfigError(
                "size, msaa, the view (render.view, display, ocio_config), clouds.radius, clouds.ring_cell, noise and objects are fixed "
                "per Renderer; make a new one"
            )

    def _render_config(self, cfg) -> np.ndarray:
        self._check_fixed(cfg)
        return self._pixels(self.scene.render(cfg))

    def _pixels(self, px: np.ndarray) -> np.ndarray:
        """A copy of the target's pixels: float32 for an HDR target (float16 there)."""
        return px.astype(np.float32) if self.hdr else px.copy()

    def close(self) -> None:
        """Free the GPU resources (and the context, if this Renderer made it); idempotent. Waits
        for a frame another thread is rendering."""
        self._close(check=True)

    def _close(self, check: bool) -> None:
        lock = getattr(self, "_lock", None)
        with lock if lock is not None else contextlib.nullcontext():
            if getattr(self, "scene", None) is not None:
                self.scene.close()
                self.scene = None
            if getattr(self, "ctx", None) is not None:
                if self._own_ctx:
                    self.ctx.close(check=check)
                self.ctx = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self._close(check=exc_type is None)  # after an error, keep the original one; still free everything


def render(
    *,
    width: int | None = None,
    height: int | None = None,
    time: float | None = None,
    msaa: int | None = None,
    preset=None,
    overrides: dict | None = None,
    camera=None,
    look_at=None,
    yaw=None,
    pitch=None,
    gpu: str | None = None,
    validation: bool | None = None,
    aovs=(),
    hdr: bool = False,
):
    """One frame of the scene as an (height, width, 4) uint8 sRGB array (what `vkclouds capture`
    writes, plus alpha), or with ``hdr`` float32 linear light, unclipped (what `capture -o
    x.exr` writes); with ``aovs``, a dict of it and the render passes (Renderer.render).
    Size, samples and time left out are the preset's (1280x720, 4x MSAA, t = 0 by default)."""
    with Renderer(
        preset=preset,
        overrides=overrides,
        width=width,
        height=height,
        msaa=msaa,
        camera=camera,
        look_at=look_at,
        yaw=yaw,
        pitch=pitch,
        gpu=gpu,
        validation=validation,
        hdr=hdr,
    ) as r:
        return r.render(time, aovs=aovs)


def skybox(
    kind: str = "panorama",
    *,
    size: int = 2048,
    time: float | None = None,
    preset=None,
    overrides: dict | None = None,
    camera=None,
    convention: str = "vulkan",
    hdr: bool = False,
    gpu: str | None = None,
    validation: bool | None = None,
):
    """The scene from the camera's position as a skybox, what `vkclouds capture --cubemap` or
    `--panorama` writes: ``kind="cube"`` gives a dict of the six (size, size, 3) faces px nx py
    ny pz nz, ``"panorama"`` one (size / 2, size, 3) equirectangular image, arranged as the
    engine ``convention`` samples them (vkclouds.scene.skybox.CONVENTIONS); uint8 sRGB, or
    float32 linear light, unclipped, with ``hdr``."""
    if kind not in ("cube", "panorama"):
        raise ConfigError(f"skybox kind must be 'cube' or 'panorama', got {kind!r}")
    check_convention(convention)  # an unknown one is refused before any GPU work
    face = skybox_face(kind, _integer("size", size))
    linear = hdr or kind == "panorama"  # (a panorama is filtered in linear light: panorama_image)
    with Renderer(preset=preset, overrides=overrides, width=face, height=face, camera=camera, gpu=gpu, validation=validation, hdr=linear) as r:
        view = None if hdr else display_view(r.cfg)  # (a bad view: said before any frame)
        faces = [img[..., :3] for img in r.cube_faces(time).values()]
    if kind == "cube":
        return dict(zip(("px", "nx", "py", "ny", "pz", "nz"), engine_faces(faces, convention), strict=True))
    return panorama_image(faces, size, convention, hdr=hdr, view=view)


def display_view(cfg):
    """The OpenColorIO display/view ``cfg``'s 8-bit outputs go through (None: sRGB)."""
    r = cfg.render
    return resolve_view(r.view, r.display, r.ocio_config)


def encode_8bit(linear: np.ndarray, view=None) -> np.ndarray:
    """Linear light -> 8 bits as vkclouds' 8-bit outputs are: sRGB, or ``view`` (an OpenColorIO
    display/view: its CPU processor, which the GPU's LUT is held to within an 8-bit step)."""
    if view is None:
        return linear_to_srgb_u8(linear)
    return np.floor(np.clip(view.apply(linear), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def panorama_image(faces: list[np.ndarray], width: int, convention: str = "vulkan", *, hdr: bool = False, view=None) -> np.ndarray:
    """The equirectangular panorama of float (linear light) cube ``faces``: float32 with ``hdr``,
    else filtered in linear light first and encoded after (encode_8bit), so that its 8 bits are
    the HDR panorama's to within a step, high-contrast edges included (filtering 8-bit sRGB faces
    darkens an edge's blend, by up to 33/255 against the sky)."""
    pano = panorama(faces, width, convention)
    return pano if hdr else encode_8bit(pano, view)


def skybox_face(kind: str, size: int, name: str = "size") -> int:
    """The side of the faces rendered for a skybox of ``size`` (a cube's face; a panorama's width,
    ``size`` x ``size``/2, is sampled from faces of a quarter of it). ConfigError (naming the
    caller's ``name`` for the size) for a size that cannot be written; `capture --cubemap` and
    `--panorama` check theirs here too."""
    least = 1 if kind == "cube" else 2
    if size < least:
        shape = f"a panorama is {name} x {name}/2: " if kind == "panorama" else ""
        raise ConfigError(f"{shape}{name} must be at least {least}, got {size}")
    return size if kind == "cube" else max(16, size // 4)


AOV_NAMES = ("depth", "normal", "mask")


def aov_names(aovs) -> tuple[str, ...]:
    """``aovs`` (names, or one comma-separated string) checked: ConfigError for an unknown one."""
    if isinstance(aovs, str):
        aovs = [a.strip() for a in aovs.split(",") if a.strip()]
    try:
        names = tuple(dict.fromkeys(aovs))
    except TypeError:
        raise ConfigError(f"aovs must be names from {', '.join(AOV_NAMES)}, got {aovs!r}") from None
    for n in names:
        if n not in AOV_NAMES:
            raise ConfigError(f"unknown AOV {n!r}: choose from {', '.join(AOV_NAMES)}")
    return names


def noise(
    size: int = 128,
    cells=8,
    supersample: int = 5,
    seed: int = 0,
    format: str = "auto",
    mapping: str = "cos",
    invert: bool = False,
    *,
    gpu: str | None = None,
    validation: bool | None = None,
    use_cache: bool = True,
    as_float: bool = False,
) -> np.ndarray:
    """The tileable Worley volume: the stored texels (float32 with ``as_float``), [z, y, x] for
    one channel, [z, y, x, channel] for several, exactly what `vkclouds noise -o v.npy` stores."""
    p = NoiseParams(size=size, cells=cells, supersample=supersample, seed=seed, format=format, mapping=mapping, invert=invert).validate()
    with Context(validation=validation, gpu=_gpu(gpu), requirements=noise_requirements(p.stored)) as ctx:
        vol = generate(ctx, p, use_cache=use_cache)
        data = vol.data
        vol.close()
    out = to_float(data) if as_float else data
    return out[..., 0] if p.channels == 1 else out
