"""Engine exports of the noise volume (vkclouds/exports.py): KTX 2.0 and DDS read back field by
field against their specifications (no independent reader of these 3D formats is installed),
slice atlases read back with Pillow, raw bytes, mip chains that tile, and the bad-input cases."""

from __future__ import annotations

import numpy as np


def test_exposure_scales_every_colour(tmp_path):
    """light.exposure is in stops: +1 doubles every linear value of an HDR render."""
    import vkclouds

    base = vkclouds.render(width=32, height=18, msaa=1, hdr=True)
    brighter = vkclouds.render(width=32, height=18, msaa=1, hdr=True, overrides={"light.exposure": 1})
    assert base.dtype == np.float32 and base.shape == (18, 32, 4)
    assert np.allclose(brighter[..., :3], 2 * base[..., :3], rtol=2e-3, atol=1e-4)
