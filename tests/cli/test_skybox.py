"""Skyboxes: cube maps in Vulkan's face order and orientation (their edges meet), KTX2 cube
files, and equirectangular panoramas that wrap and agree with a direct capture."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from support import assert_one_line_error, cli

from vkclouds.scene.camera import CUBE_FACES, cube_lookup

SIZE = 64


@pytest.fixture(scope="module")
def faces(tmp_path_factory):
    from PIL import Image

    d = tmp_path_factory.mktemp("cube")
    proc = cli("capture", "--cubemap", "-o", d / "sky_{face}.png", "--width", SIZE, "--msaa", "1", "--time", "2")
    assert proc.returncode == 0, proc.stderr
    return [np.asarray(Image.open(d / f"sky_{name}.png")).astype(int) for name, *_ in CUBE_FACES]


def _border_mismatch(faces) -> float:
    """Mean colour difference between every border pixel and the pixel just across the edge on
    the neighbouring face (found by the spec's face selection)."""
    diffs = []
    k = (np.arange(SIZE) + 0.5) / SIZE
    for i, (_, r, u, f) in enumerate(CUBE_FACES):
        r, u, f = (np.asarray(v, float) for v in (r, u, f))
        for s, t, s_out, t_out in (
            (np.zeros(SIZE) + 0.5 / SIZE, k, -0.5 / SIZE, k),
            (np.ones(SIZE) - 0.5 / SIZE, k, 1 + 0.5 / SIZE, k),
            (k, np.zeros(SIZE) + 0.5 / SIZE, k, -0.5 / SIZE),
            (k, np.ones(SIZE) - 0.5 / SIZE, k, 1 + 0.5 / SIZE),
        ):
            so = np.broadcast_to(s_out, k.shape)
            to = np.broadcast_to(t_out, k.shape)
            d = f + (2 * so[:, None] - 1) * r - (2 * to[:, None] - 1) * u
            face, ns, nt = cube_lookup(d)
            assert (face != i).all()
            inside = faces[i][np.clip((t * SIZE).astype(int), 0, SIZE - 1), np.clip((s * SIZE).astype(int), 0, SIZE - 1)]
            across = np.stack([faces[fc][min(int(y * SIZE), SIZE - 1), min(int(x * SIZE), SIZE - 1)] for fc, x, y in zip(face, ns, nt, strict=True)])
            diffs.append(np.abs(inside - across).mean())
    return float(np.mean(diffs))


def test_cube_faces_meet_at_their_edges(faces):
    good = _border_mismatch(faces)
    assert good < 6.0, good
    wrong = [f[:, ::-1] for f in faces]  # every face mirrored: the edges no longer meet
    assert _border_mismatch(wrong) > 2 * good + 2


def test_ktx2_cube_map(tmp_path, faces):
    out = tmp_path / "sky.ktx2"
    assert cli("capture", "--cubemap", "-o", out, "--width", SIZE, "--msaa", "1", "--time", "2").returncode == 0
    raw = out.read_bytes()
    vk_format, type_size, w, h, depth, layers, face_count, levels, sc = struct.unpack_from("<9I", raw, 12)
    assert (vk_format, type_size, w, h, depth, layers, face_count, levels, sc) == (43, 1, SIZE, SIZE, 0, 0, 6, 1, 0)  # R8G8B8A8_SRGB
    offset, length, _ = struct.unpack_from("<3Q", raw, 80)
    assert length == 6 * SIZE * SIZE * 4 and offset % 4 == 0 and offset + length == len(raw)
    data = np.frombuffer(raw, np.uint8, length, offset).reshape(6, SIZE, SIZE, 4)
    for i in range(6):
        assert np.array_equal(data[i, ..., :3], faces[i]) and (data[i, ..., 3] == 255).all()
    dfd = struct.unpack_from("<IIHH4B", raw, struct.unpack_from("<I", raw, 48)[0])
    assert dfd[4:8] == (1, 1, 2, 0)  # RGBSDA, BT709, sRGB


def test_panorama_wraps_and_matches_a_direct_capture(tmp_path):
    from PIL import Image

    pano_path, direct_path = tmp_path / "p.png", tmp_path / "d.png"
    assert cli("capture", "--panorama", "-o", pano_path, "--width", 512, "--msaa", "1", "--time", "2").returncode == 0
    pano = np.asarray(Image.open(pano_path)).astype(int)
    assert pano.shape == (256, 512, 3)
    wrap = np.abs(pano[:, 0] - pano[:, -1]).mean()
    assert wrap < 4.0 and wrap * 4 < np.abs(pano[:, 0] - pano[:, 256]).mean()
    # the view straight down -z at 90 degrees, rendered directly, against the panorama's middle
    assert (
        cli(
            "capture", "-o", direct_path, "--width", 128, "--height", 128, "--msaa", "1", "--time", "2", "--yaw", "0", "--pitch", "0", "--fov", "90"
        ).returncode
        == 0
    )
    direct = np.asarray(Image.open(direct_path)).astype(int)
    ys, xs = np.mgrid[96:160, 224:288]  # panorama pixels within +-22 degrees of the view axis
    lon = ((xs + 0.5) / 512 * 2 - 1) * np.pi
    lat = (0.5 - (ys + 0.5) / 256) * np.pi
    d = np.stack([np.sin(lon) * np.cos(lat), np.sin(lat), -np.cos(lon) * np.cos(lat)], -1)
    px = ((d[..., 0] / -d[..., 2] + 1) / 2 * 128).astype(int)
    py = ((-d[..., 1] / -d[..., 2] + 1) / 2 * 128).astype(int)
    diff = np.abs(pano[ys, xs] - direct[py, px]).mean()
    assert diff < 6.0, diff


@pytest.mark.parametrize(
    "args,contains",
    [
        (["--cubemap", "--panorama", "-o", "s.png"], "either --cubemap or --panorama"),
        (["--cubemap", "-o", "s.png"], "--cubemap writes a .ktx2 or .dds cube map or six images"),
        (["--cubemap", "-o", "s_{face}.bmp"], "'.bmp' is not a format"),
        (["--panorama", "-o", "s.ktx2"], "'.ktx2' is not a format"),
        (["--cubemap", "-o", "s.ktx2", "--frames", "3"], "put the frame number in the name, like sky_{face}_%04d.png or sky_%04d.ktx2"),
        (["--cubemap", "-o", "s_{face}.png", "--frames", "3"], "put the frame number in the name"),
        (["--cubemap", "-o", "s_{face}_%d_%d.png", "--frames", "3"], "it must hold one %d"),
        (["--cubemap", "-o", "s_%04d.ktx2", "--frames", "0"], "must be an integer from 1 to 100000"),
        (["--panorama", "-o", "s.png", "--frames", "3"], "cannot write an animation"),
    ],
)
def test_skybox_bad_input(tmp_path, args, contains):
    args = [str(tmp_path / a) if a.startswith("s") and "." in a else a for a in args]
    assert_one_line_error(cli("capture", *args, "--width", "32", "--msaa", "1"), 2, [contains])
    assert [p.name for p in tmp_path.iterdir() if p.name != "cache"] == []


def test_animated_panorama(tmp_path):
    import imageio.v3 as iio

    out = tmp_path / "p.mp4"
    proc = cli("capture", "--panorama", "-o", out, "--width", "128", "--msaa", "1", "--frames", "4", "--fps", "4")
    assert proc.returncode == 0 and "4 panorama frames of 128x64" in proc.stdout, proc.stderr
    frames = list(iio.imiter(out))
    assert len(frames) == 4 and frames[0].shape == (64, 128, 3)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.2  # the clouds move


def test_animated_cube_map(tmp_path, faces):
    """One cube map a frame: six images by a {face} and frame pattern, or a KTX2 cube a frame.
    Frame i is the still cube map at t = render.time + i / fps, and the clouds move."""
    from PIL import Image

    proc = cli(
        "capture", "--cubemap", "-o", tmp_path / "s_{face}_%02d.png", "--width", SIZE, "--msaa", "1", "--time", "2", "--frames", "3", "--fps", "2"
    )
    assert proc.returncode == 0 and "3 cube maps of 6 faces" in proc.stdout, proc.stderr
    names = sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".png")
    assert names == sorted(f"s_{n}_{i:02d}.png" for n, *_ in CUBE_FACES for i in range(3))
    first = [np.asarray(Image.open(tmp_path / f"s_{n}_00.png")).astype(int) for n, *_ in CUBE_FACES]
    for a, b in zip(first, faces, strict=True):
        assert np.array_equal(a, b)  # frame 0 is the still at t = 2
    last = [np.asarray(Image.open(tmp_path / f"s_{n}_02.png")).astype(int) for n, *_ in CUBE_FACES]
    assert np.mean([np.abs(a - b).mean() for a, b in zip(first, last, strict=True)]) > 0.2  # t = 3: moved
    proc = cli(
        "capture", "--cubemap", "-o", tmp_path / "k_{frame}.ktx2", "--width", SIZE, "--msaa", "1", "--time", "2", "--frames", "2", "--fps", "2"
    )
    assert proc.returncode == 0, proc.stderr
    for i in range(2):
        raw = (tmp_path / f"k_{i}.ktx2").read_bytes()
        assert struct.unpack_from("<9I", raw, 12)[6] == 6  # faceCount
    raw = (tmp_path / "k_0.ktx2").read_bytes()
    offset, length, _ = struct.unpack_from("<3Q", raw, 80)
    data = np.frombuffer(raw, np.uint8, length, offset).reshape(6, SIZE, SIZE, 4)
    assert all(np.array_equal(data[i, ..., :3], faces[i]) for i in range(6))


# ---------------------------------------------------------------- engine conventions
# Each engine's own lookup maths, written from its documentation and shader sources (not from
# vkclouds/scene/skybox.py): where does that engine look for our sun?
SUN = (30.0, -60.0)  # the default light: elevation, azimuth from -z, positive right


def _sun_ours():
    el, az = np.radians(SUN)
    return np.array([np.sin(az) * np.cos(el), np.sin(el), -np.cos(az) * np.cos(el)])


def _engine_dir(engine, d):
    """Our world's direction ``d`` in the engine's own world coordinates."""
    x, y, z = d
    return {
        "vulkan": (x, y, z),
        "three": (x, y, z),  # right-handed, y up, -z ahead: ours
        "godot": (x, y, z),  # likewise
        "unity": (x, y, -z),  # left-handed, +z ahead
        "unreal": (-z, x, y),  # left-handed: X ahead, Y right, Z up
    }[engine]


def _cube_lookup_vector(engine, e):
    if engine == "three":  # envmap_fragment: textureCube(envMap, vec3(flipEnvMap * r.x, r.yz)), flipEnvMap -1 for a CubeTexture
        return (-e[0], e[1], e[2])
    return e  # texCUBE / TextureCubeSample / texture(samplerCube) with the world vector


def _gl_face(r):
    """OpenGL 4.6 table 8.19 (D3D's is the same): face index (+X -X +Y -Y +Z -Z), s, t."""
    rx, ry, rz = r
    ax = np.abs(r)
    if ax[0] >= ax[1] and ax[0] >= ax[2]:
        f, sc, tc, ma = (0, -rz, -ry, ax[0]) if rx >= 0 else (1, rz, -ry, ax[0])
    elif ax[1] >= ax[2]:
        f, sc, tc, ma = (2, rx, rz, ax[1]) if ry >= 0 else (3, rx, -rz, ax[1])
    else:
        f, sc, tc, ma = (4, rx, -ry, ax[2]) if rz >= 0 else (5, -rx, -ry, ax[2])
    return f, (sc / ma + 1) / 2, (tc / ma + 1) / 2


def _panorama_uv(engine, e):
    """(u across from the left, v down from the top row) where the engine's panorama lookup
    samples the direction ``e`` (the engine's world)."""
    x, y, z = e
    if engine == "three":  # common.glsl equirectUv; textures flipY: v = 1 is the top row
        return np.arctan2(z, x) / (2 * np.pi) + 0.5, 1 - (np.arcsin(y) / np.pi + 0.5)
    if engine == "unity":  # Skybox/Panoramic ToRadialCoords: float2(0.5, 1.0) - (atan2(z, x), acos(y)) / (2pi, pi); v = 1 top
        return 0.5 - np.arctan2(z, x) / (2 * np.pi), np.arccos(y) / np.pi
    if engine == "unreal":  # long-lat import: cube vector with y and z swapped, then (1 + atan2(X, -Z) / pi) / 2, acos(Y) / pi
        w = (x, z, y)
        return (1 + np.arctan2(w[0], -w[2]) / np.pi) / 2, np.arccos(w[1]) / np.pi
    if engine == "godot":  # sky.glsl: (atan(x, -z) wrapped to 0..2pi, acos(y)) / (2pi, pi)
        return (np.arctan2(x, -z) % (2 * np.pi)) / (2 * np.pi), np.arccos(y) / np.pi
    return 0.5 + np.arctan2(x, -z) / (2 * np.pi), np.arccos(y) / np.pi  # ours: -z in the middle, +x right


ENGINES = ("vulkan", "three", "unity", "unreal", "godot")


@pytest.mark.parametrize("engine", ENGINES)
def test_cube_faces_put_the_sun_where_each_engine_looks(tmp_path, engine):
    import OpenEXR

    n = 64
    proc = cli("capture", "--cubemap", "-o", tmp_path / "s_{face}.exr", "--width", n, "--msaa", "1", "--convention", engine)
    assert proc.returncode == 0, proc.stderr
    faces = []
    for name, *_ in CUBE_FACES:
        with OpenEXR.File(str(tmp_path / f"s_{name}.exr")) as f:
            faces.append(f.channels()["RGB"].pixels.astype(np.float32).mean(axis=2))
    f, s, t = _gl_face(np.asarray(_cube_lookup_vector(engine, _engine_dir(engine, _sun_ours()))))
    got = int(np.argmax([fc.max() for fc in faces]))
    row, col = np.unravel_index(np.argmax(faces[got]), (n, n))
    assert got == f, (engine, got, f)
    assert abs(col + 0.5 - s * n) < 1.5 and abs(row + 0.5 - t * n) < 1.5, (engine, row, col, s * n, t * n)


@pytest.mark.parametrize("engine", ENGINES)
def test_panoramas_put_the_sun_where_each_engine_looks(tmp_path, engine):
    import OpenEXR

    w = 256
    proc = cli("capture", "--panorama", "-o", tmp_path / "p.exr", "--width", w, "--msaa", "1", "--convention", engine)
    assert proc.returncode == 0, proc.stderr
    with OpenEXR.File(str(tmp_path / "p.exr")) as f:
        lum = f.channels()["RGB"].pixels.astype(np.float32).mean(axis=2)
    u, v = _panorama_uv(engine, np.asarray(_engine_dir(engine, _sun_ours())))
    row, col = np.unravel_index(np.argmax(lum), lum.shape)
    assert abs(col + 0.5 - u * w) < 1.5 and abs(row + 0.5 - v * w / 2) < 1.5, (engine, row, col, u * w, v * w / 2)


def test_the_python_api_skybox(tmp_path):
    """vkclouds.skybox: the cube faces capture --cubemap writes, and an HDR panorama as float32
    with the sun unclipped where the engine's convention puts it."""
    from PIL import Image

    import vkclouds

    assert cli("capture", "--cubemap", "-o", tmp_path / "s_{face}.png", "--width", 16, "--msaa", 1, "--convention", "unity").returncode == 0
    faces = vkclouds.skybox("cube", size=16, overrides={"render.msaa": 1}, convention="unity")
    assert list(faces) == ["px", "nx", "py", "ny", "pz", "nz"]
    for name, img in faces.items():
        assert img.shape == (16, 16, 3) and img.dtype == np.uint8
        assert np.array_equal(img, np.asarray(Image.open(tmp_path / f"s_{name}.png"))), name
    pano = vkclouds.skybox("panorama", size=512, hdr=True, overrides={"render.msaa": 1}, convention="three")
    assert pano.shape == (256, 512, 3) and pano.dtype == np.float32 and pano.max() > 100
    _, col = np.unravel_index(pano.mean(axis=2).argmax(), pano.shape[:2])
    u, _ = _panorama_uv("three", np.asarray(_engine_dir("three", _sun_ours())))
    assert abs(col + 0.5 - u * 512) < 2
    with pytest.raises(vkclouds.ConfigError, match="unknown convention 'babylon': choose from vulkan, three"):
        vkclouds.skybox("cube", size=16, convention="babylon")
    with pytest.raises(vkclouds.ConfigError, match="'cube' or 'panorama'"):
        vkclouds.skybox("sphere")


@pytest.mark.parametrize("view", [None, "ACES 2.0 - SDR 100 nits (Rec.709)"])
def test_an_8_bit_panorama_is_filtered_in_linear_light(tmp_path, view):
    """The 8-bit panorama is the HDR one, filtered in linear light and encoded after (sRGB, or
    the OpenColorIO view), not a bilinear filter of 8-bit sRGB faces: at every pixel, high-contrast
    edges included, it is within one 8-bit step of the .exr's encoding; so are the Python API's
    and an animated panorama's frames."""
    import OpenEXR
    from PIL import Image

    from vkclouds.colour import linear_to_srgb_u8

    if view is not None:
        pytest.importorskip("PyOpenColorIO")
    flags = ["--panorama", "--width", 256, "--msaa", 1, "--time", 3, "--set", "light.sun_elevation=8"]
    flags += ["--view", view] if view else []
    png, exr = tmp_path / "pano.png", tmp_path / "pano.exr"
    for out in (png, exr):
        assert cli("capture", *flags, "-o", out).returncode == 0
    lin = np.asarray(OpenEXR.File(str(exr)).channels()["RGB"].pixels, np.float32)
    if view is None:
        want = linear_to_srgb_u8(lin).astype(int)
    else:
        from vkclouds.display import resolve_view

        want = np.floor(np.clip(resolve_view(view).apply(lin), 0, 1) * 255 + 0.5).astype(int)
    got = np.asarray(Image.open(png))[..., :3].astype(int)
    assert got.shape == want.shape == (128, 256, 3)
    assert np.abs(got - want).max() <= 1, np.abs(got - want).max()
    if view is None:
        import vkclouds

        api = vkclouds.skybox("panorama", size=256, time=3, overrides={"light.sun_elevation": 8, "render.msaa": 1})
        assert np.abs(api.astype(int) - want).max() <= 1
        seq = tmp_path / "p_%02d.png"
        assert cli("capture", *flags, "--frames", 1, "-o", seq).returncode == 0
        assert np.abs(np.asarray(Image.open(tmp_path / "p_00.png"))[..., :3].astype(int) - want).max() <= 1
