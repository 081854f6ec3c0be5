"""Colour management for 8-bit outputs with OpenColorIO (the ``ocio`` extra): a display/view
transform of an OCIO config (OCIO's built-in CG config unless ``render.ocio_config`` or $OCIO
names another), from the renderer's scene-linear Rec.709, baked to a 3D LUT with OCIO's own
processor and applied on the GPU in a final pass (vkclouds/renderer/display.py,
glsl/display.frag). ``render.view`` empty (the default) is no transform: standard sRGB, the
pictures as they always were.

The LUT is indexed through a shaper, a log curve with a linear toe (ACEScct's, moved so that
linear 0 is the first grid point): 0 .. 222 in scene-linear spans the LUT, the toe keeps the
blacks exact and the log part keeps each cell's change small, so trilinear filtering of a 65^3
LUT lands within a fraction of an 8-bit step of OCIO's CPU processor."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from vkclouds.errors import ConfigError
from vkclouds.extras import need

LUT_SIZE = 65
BUILTIN_CONFIG = "ocio://default"
INPUT_SPACE = "Linear Rec.709 (sRGB)"  # what the renderer writes (its aliases: lin_rec709, lin_srgb ...)
# ACEScct's curve, offset so that u(0) = 0 (a grid point) and scaled so that u(222.86) = 1
_CCT_A, _CCT_B, _CCT_BREAK = 10.5402377416545, 0.0729055341958355, 0.0078125
_SPAN = 1.0 - _CCT_B
_U_BREAK = (_CCT_A * _CCT_BREAK) / _SPAN


def shaper(x) -> np.ndarray:
    """Scene-linear (clamped at 0) -> the LUT's coordinate in 0 .. 1 (glsl/display.frag's
    ``shaper`` is the same curve)."""
    x = np.maximum(np.asarray(x, np.float64), 0.0)
    cct = np.where(x <= _CCT_BREAK, _CCT_A * x + _CCT_B, (np.log2(np.maximum(x, 1e-30)) + 9.72) / 17.52)
    return np.clip((cct - _CCT_B) / _SPAN, 0.0, 1.0)


def shaper_inverse(u) -> np.ndarray:
    u = np.asarray(u, np.float64)
    cct = u * _SPAN + _CCT_B
    return np.where(u <= _U_BREAK, (cct - _CCT_B) / _CCT_A, 2.0 ** (cct * 17.52 - 9.72))


@dataclass(frozen=True)
class DisplayView:
    """A resolved display/view of an OCIO config, ready to bake; ``source`` names the config."""

    source: str
    display: str
    view: str
    processor: object  # OCIO's CPU processor, scene-linear Rec.709 -> the display's encoding

    def apply(self, rgb) -> np.ndarray:
        """OCIO's CPU processor on float [..., 3] scene-linear values (the reference the GPU pass
        is tested against)."""
        a = np.ascontiguousarray(np.asarray(rgb, np.float32).reshape(-1, 3))
        self.processor.applyRGB(a)
        return a.reshape(np.shape(rgb))

    def bake(self, size: int = LUT_SIZE) -> np.ndarray:
        """The 3D LUT as float16 [b, g, r, 4] (a sampler3D's z, y, x), alpha 1: OCIO's processor
        at each grid point's scene-linear value."""
        u = np.arange(size) / (size - 1)
        lin = shaper_inverse(u)
        b, g, r = np.meshgrid(lin, lin, lin, indexing="ij")
        out = self.apply(np.stack([r, g, b], axis=-1))
        lut = np.ones((size, size, size, 4), np.float32)
        lut[..., :3] = out
        return lut.astype(np.float16)

    @property
    def label(self) -> str:
        return f"{self.view} on {self.display} ({self.source})"


def config_source(path: str | None) -> str:
    """The OCIO config to use: ``path`` (render.ocio_config), else $OCIO, else the built-in."""
    return path or os.environ.get("OCIO") or BUILTIN_CONFIG


def resolve_view(view: str, display: str = "", config: str = "") -> DisplayView | None:
    """The display/view to bake (None: no view asked, standard sRGB); ConfigError naming the
    config, display or view that does not exist (with the ones that do)."""
    if not view:
        if display:
            raise ConfigError("render.display names a display for render.view: give --view too (e.g. --view 'ACES 2.0 - SDR 100 nits (Rec.709)')")
        return None
    ocio = need("PyOpenColorIO", "--view (OpenColorIO display transforms)")
    source = config_source(config)
    if source != BUILTIN_CONFIG and not source.startswith("ocio://") and not os.path.isfile(source):
        if os.path.isdir(source):
            raise ConfigError(f"OCIO config {source}: a folder, not a config file (name its config.ocio)")
        raise ConfigError(f"OCIO config {source}: no such file")
    try:
        cfg = ocio.Config.CreateFromFile(source)
    except Exception as exc:  # OCIO raises its own Exception type for every parse problem
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"OCIO config {source} does not parse: {first}") from None
    displays = list(cfg.getDisplays())
    display = display or cfg.getDefaultDisplay()
    if display not in displays:
        raise ConfigError(f"OCIO config {source} has no display {display!r}: choose from {', '.join(displays)}")
    views = list(cfg.getViews(display))
    if view not in views:
        raise ConfigError(f"display {display!r} of OCIO config {source} has no view {view!r}: choose from {', '.join(views)}")
    if cfg.getColorSpace(INPUT_SPACE) is None:
        raise ConfigError(f"OCIO config {source} has no {INPUT_SPACE!r} colour space (or alias such as lin_rec709): the renderer's linear light")
    try:
        proc = cfg.getProcessor(INPUT_SPACE, display, view, ocio.TRANSFORM_DIR_FORWARD).getDefaultCPUProcessor()
    except Exception as exc:
        raise ConfigError(f"OCIO cannot build {view!r} on {display!r} from {source}: {str(exc).strip().splitlines()[0]}") from None
    return DisplayView(source, display, view, proc)
