"""The Worley volume on lavapipe against the numpy reference: agreement, tiling, seeds, cache."""

from __future__ import annotations

import numpy as np
import pytest

from vkclouds.errors import ConfigError
from vkclouds.gpu import live_objects
from vkclouds.noise_params import NoiseParams, to_stored
from vkclouds.worley import cache
from vkclouds.worley.reference import reference_volume
from vkclouds.worley.volume import generate


def gpu_volume(ctx, p, use_cache=False):
    vol = generate(ctx, p, use_cache=use_cache)
    try:
        return vol.data.copy(), vol.means, vol.from_cache
    finally:
        vol.close()


FLOAT_CASES = [
    NoiseParams(size=16, cells=(4,), supersample=1, format="r32f"),
    NoiseParams(size=20, cells=(3,), supersample=3, seed=11, format="r32f"),  # 20/3: voxels straddle cells
    NoiseParams(size=16, cells=(2, 4, 8), supersample=2, seed=5, format="rgba32f"),
    NoiseParams(size=12, cells=(1, 6), supersample=4, mapping="linear", invert=True, format="rgba32f"),
]


@pytest.mark.parametrize("p", FLOAT_CASES, ids=lambda p: f"n{p.size}-c{'_'.join(map(str, p.cells))}-s{p.supersample}-{p.mapping}")
def test_float_volume_matches_reference(ctx, p):
    data, means, _ = gpu_volume(ctx, p)
    ref = reference_volume(p)
    assert data.shape == ref.shape and data.dtype == np.float32
    assert np.abs(data - ref).max() < 1e-5
    np.testing.assert_allclose(means, ref.reshape(-1, p.channels).mean(axis=0), atol=1e-6)


@pytest.mark.parametrize("fmt", ["r8", "rgba8", "r16f", "rgba16f"])
def test_stored_formats_match_reference(ctx, fmt):
    cells = (4,) if fmt.startswith("r") and not fmt.startswith("rgba") else (4, 8)
    p = NoiseParams(size=16, cells=cells, supersample=2, seed=3, format=fmt)
    data, _, _ = gpu_volume(ctx, p)
    ref = reference_volume(p)
    if fmt.endswith("8"):
        assert data.dtype == np.uint8
        assert np.abs(data.astype(int) - to_stored(ref, fmt).astype(int)).max() <= 1  # 1 LSB
    else:
        assert data.dtype == np.float16
        # within one half-precision step of the float reference
        assert np.all(np.abs(data.astype(np.float32) - ref) <= np.spacing(ref.astype(np.float16)).astype(np.float32))


def test_default_volume_matches_reference_at_sampled_voxels(ctx):
    """The real default (128^3, 8 cells, 5^3 sub-samples): random voxels equal the reference maths
    (the whole reference volume takes minutes, so 64 voxels are checked point by point)."""
    from vkclouds.noise_params import channel_key
    from vkclouds.worley.reference import f1

    data, means, _ = gpu_volume(ctx, NoiseParams(format="r32f"))
    assert data.shape == (128, 128, 128, 1)
    idx = np.random.default_rng(0).integers(0, 128, size=(64, 3))  # z, y, x
    s = (np.arange(5) + 0.5) / 5
    so = np.stack(np.meshgrid(s, s, s, indexing="ij"), -1).reshape(-1, 3)
    pts = ((idx[:, None, ::-1] + so[None]) * (8 / 128)).reshape(-1, 3)
    expect = np.clip(np.cos(f1(pts, 8, channel_key(0, 0))), 0, 1).reshape(64, -1).mean(axis=1)
    assert np.abs(data[idx[:, 0], idx[:, 1], idx[:, 2], 0] - expect).max() < 1e-5
    assert 0.8 < means[0] < 0.9


def test_tiles_exactly_and_seams_are_smooth(ctx):
    p = NoiseParams(size=32, cells=(4, 8), supersample=2, seed=9, format="rgba32f")
    base, _, _ = gpu_volume(ctx, p)
    for origin in ((32, 0, 0), (0, 32, 0), (0, 0, 64), (32, 64, 96)):
        shifted, _, _ = gpu_volume(ctx, NoiseParams(size=32, cells=(4, 8), supersample=2, seed=9, format="rgba32f", origin=origin))
        np.testing.assert_array_equal(shifted, base)
    # a domain shifted by half a period is a different (overlapping) region: the shift is real
    half, _, _ = gpu_volume(ctx, NoiseParams(size=32, cells=(4, 8), supersample=2, seed=9, format="rgba32f", origin=(16, 0, 0)))
    np.testing.assert_allclose(half[:, :, :16], base[:, :, 16:], atol=1e-6)
    assert np.abs(half - base).max() > 0.05
    for axis in (0, 1, 2):  # the wrap step N-1 -> 0 is no larger than the steepest interior step
        interior = np.abs(np.diff(base, axis=axis)).max()
        seam = np.abs(np.take(base, 0, axis=axis) - np.take(base, -1, axis=axis)).max()
        assert seam <= interior * 1.001
        assert seam > 0  # and it is a real neighbour step, not a copy


def test_seed_reproducible_and_distinct(ctx):
    a, _, _ = gpu_volume(ctx, NoiseParams(size=16, cells=(4,), supersample=2, seed=1, format="r8"))
    b, _, _ = gpu_volume(ctx, NoiseParams(size=16, cells=(4,), supersample=2, seed=1, format="r8"))
    c, _, _ = gpu_volume(ctx, NoiseParams(size=16, cells=(4,), supersample=2, seed=2, format="r8"))
    big, _, _ = gpu_volume(ctx, NoiseParams(size=16, cells=(4,), supersample=2, seed=2**40 + 1, format="r8"))
    assert a.tobytes() == b.tobytes()
    assert (a != c).mean() > 0.5 and (a != big).mean() > 0.5
    for v in (a, c):
        assert v.min() > 0 and v.max() <= 255 and v.std() > 5


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"size": 3}, "noise.size must be an integer from 4 to"),
        ({"cells": ()}, "give 1 to 4 cell counts"),
        ({"cells": (1, 2, 3, 4, 5)}, "give 1 to 4 cell counts"),
        ({"size": 16, "cells": (9,)}, "from 1 to size/2 = 8"),
        ({"cells": (0,)}, "from 1 to size/2"),
        ({"supersample": 0}, "noise.supersample must be an integer from 1 to 8"),
        ({"supersample": 9}, "noise.supersample must be an integer from 1 to 8"),
        ({"seed": -1}, "noise.seed must be an integer from 0 to 18446744073709551615"),
        ({"mapping": "sin"}, "noise.mapping must be cos or linear"),
        ({"format": "bc7"}, "noise.format must be one of"),
        ({"cells": (4, 8), "format": "r16f"}, "holds 1 channel but 2 cell counts"),
    ],
)
def test_invalid_parameters_refused_before_any_allocation(ctx, kwargs, message):
    before = live_objects()
    with pytest.raises(ConfigError, match=message.replace("^", r"\^")):
        generate(ctx, NoiseParams(**kwargs))
    assert live_objects() == before


def test_a_size_beyond_the_devices_3d_limit_is_refused_before_any_allocation(ctx):
    """The largest size is the device's maxImageDimension3D (4096 on lavapipe, 16384 on an H200)."""
    limit = ctx.limits.maxImageDimension3D
    before = live_objects()
    with pytest.raises(ConfigError, match=rf"^noise.size must be an integer from 4 to {limit} \(maxImageDimension3D\), got {limit + 1}$"):
        generate(ctx, NoiseParams(size=limit + 1))
    assert live_objects() == before


def test_cache_reuses_and_rejects_corrupt_files(ctx):
    p = NoiseParams(size=16, cells=(4,), supersample=2, seed=4)
    first, means, hit = gpu_volume(ctx, p, use_cache=True)
    assert not hit
    again, means2, hit = gpu_volume(ctx, p, use_cache=True)
    assert hit and again.tobytes() == first.tobytes() and means2 == means
    from vkclouds.worley.volume import shader_digest

    path = cache.cache_path(p.cache_key(shader_digest()))
    raw = bytearray(path.read_bytes())
    raw[-10] ^= 0xFF  # flip payload bits: checksum mismatch
    path.write_bytes(bytes(raw))
    data, _, hit = gpu_volume(ctx, p, use_cache=True)
    assert not hit and data.tobytes() == first.tobytes()
    path.write_bytes(path.read_bytes()[:-100])  # truncated
    data, _, hit = gpu_volume(ctx, p, use_cache=True)
    assert not hit and data.tobytes() == first.tobytes()
    path.write_bytes(b"garbage")
    assert cache.load(p.cache_key(shader_digest()), (16, 16, 16, 1), np.uint8, p) is None
    assert not path.exists()  # a bad file is removed
    # other parameters, other address
    assert NoiseParams(size=16, cells=(4,), supersample=2, seed=5).cache_key("x") != p.cache_key("x")
