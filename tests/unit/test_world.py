"""Fog beyond the mesh, background clouds, world objects and presets, on lavapipe."""

from __future__ import annotations

import numpy as np

from vkclouds.colour import srgb_to_linear
from vkclouds.config import WorldObject
from vkclouds.noise_params import to_float


def test_world_object_meshes():
    from vkclouds.scene.objects import object_vertices

    v = object_vertices(
        [WorldObject("box", (1, 2, 3), (2, 4, 6)), WorldObject("cylinder", (0, 0, 0), (2, 5, 0)), WorldObject("sphere", (0, 10, 0), (4, 0, 0))]
    )
    box, cyl, sph = v[:36], v[36 : 36 + 32 * 12], v[36 + 32 * 12 :]
    np.testing.assert_allclose(box["position"].min(0), [0, 2, 0], atol=1e-6)
    np.testing.assert_allclose(box["position"].max(0), [2, 6, 6], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(v["normal"], axis=1), 1, atol=1e-5)
    assert abs(np.hypot(cyl["position"][:, 0], cyl["position"][:, 2]).max() - 1) < 1e-6 and cyl["position"][:, 1].max() == 5
    np.testing.assert_allclose(np.linalg.norm(sph["position"] - [0, 10, 0], axis=1), 2, atol=1e-5)
    np.testing.assert_allclose(box["color"][0], srgb_to_linear([0.8, 0.8, 0.8]), atol=1e-6)
    assert to_float(np.array([255], np.uint8))[0] == 1.0
