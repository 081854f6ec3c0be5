"""A small still of a world's scene, with its noise volume and its mean."""

from __future__ import annotations

from vkclouds.renderer.scene import Scene

W, H = 320, 180


def render(ctx, cfg, **kw):
    s = Scene.open(ctx, cfg)
    try:
        img = s.render(**kw)[..., :3].astype(int)
        return img, s.volume.as_float()[..., 0], s.volume.means[0]
    finally:
        s.close()
