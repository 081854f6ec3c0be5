"""Compressed exports (vkclouds/exports.py, `--compress`): BC4 and BC7 blocks decoded by an
independent decoder (texture2ddecoder) and compared with the uncompressed texels (PSNR), Zstd
supercompression decompressed (zstandard) to the uncompressed levels byte for byte, every header
field by the KTX 2.0 and DDS specifications, DDS cube maps and cube-map mips."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from support import assert_one_line_error, cli
from support.exports import ktx2_header

from vkclouds.colour import linear_to_srgb_u8, srgb_to_linear
from vkclouds.scene.camera import CUBE_FACES

t2d = pytest.importorskip("texture2ddecoder")


zstandard = pytest.importorskip("zstandard")


N = 32


NOISE = ["--size", str(N), "--supersample", "1"]


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def decode(blocks: bytes, w: int, h: int, codec: str) -> np.ndarray:
    """texture2ddecoder's BGRA -> our channels: R for BC4, RGBA for BC7 (blocks padded to 4)."""
    pw, ph = -(-w // 4) * 4, -(-h // 4) * 4
    bgra = np.frombuffer((t2d.decode_bc4 if codec == "bc4" else t2d.decode_bc7)(blocks, pw, ph), np.uint8).reshape(ph, pw, 4)[:h, :w]
    return bgra[..., 2:3] if codec == "bc4" else bgra[..., [2, 1, 0, 3]]


def _levels(raw: bytes, h: dict) -> list[bytes]:
    out = []
    for off, length, ulength in h["levels"]:
        data = raw[off : off + length]
        if h["supercompression"] == 2:
            data = zstandard.ZstdDecompressor().decompress(data, max_output_size=ulength)
            assert len(data) == ulength
        out.append(data)
    return out


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    """The uncompressed KTX2 volumes with mips, the reference texels."""
    d = tmp_path_factory.mktemp("plain")
    out = {}
    for fmt, cells in (("r8", "4"), ("rgba8", "4,8")):
        assert cli("noise", "-o", d / f"{fmt}.ktx2", *NOISE, "--cells", cells, "--format", fmt, "--mips").returncode == 0
        raw = (d / f"{fmt}.ktx2").read_bytes()
        h = ktx2_header(raw)
        comps = 1 if fmt == "r8" else 4
        out[fmt] = [np.frombuffer(lv, np.uint8).reshape(N >> i, N >> i, N >> i, comps) for i, lv in enumerate(_levels(raw, h))]
    return out


@pytest.mark.parametrize(
    "fmt,cells,codec,zstd", [("r8", "4", "bc4", False), ("r8", "4", "bc4", True), ("rgba8", "4,8", "bc7", False), ("rgba8", "4,8", "bc7", True)]
)
def test_ktx2_block_compressed_volume(tmp_path, plain, fmt, cells, codec, zstd):
    out = tmp_path / "n.ktx2"
    compress = codec + (",zstd" if zstd else "")
    proc = cli("noise", "-o", out, *NOISE, "--cells", cells, "--format", fmt, "--mips", "--compress", compress)
    assert proc.returncode == 0 and compress.replace(",", "+") in proc.stdout, proc.stderr
    raw = out.read_bytes()
    h = ktx2_header(raw)
    block = 8 if codec == "bc4" else 16
    assert (h["vkFormat"], h["typeSize"], h["pixelWidth"], h["pixelHeight"], h["pixelDepth"]) == (139 if codec == "bc4" else 145, 1, N, N, N)
    assert (h["faceCount"], h["levelCount"], h["supercompression"]) == (1, 6, 2 if zstd else 0)
    for i, (off, length, ulength) in enumerate(h["levels"]):
        n = N >> i
        assert ulength == n * (-(-n // 4)) ** 2 * block  # n slices of ceil(n/4)^2 blocks
        assert zstd or (length == ulength and off % block == 0)
    # the DFD: one basic block of the BC colour model, 4x4x1 texel blocks, one sample over the block
    d = h["dfdOffset"]
    total, _, version, size = struct.unpack_from("<IIHH", raw, d)
    assert total == h["dfdLength"] == 4 + 24 + 16 and version == 2 and size == 40
    assert struct.unpack_from("<4B", raw, d + 12) == (131 if codec == "bc4" else 134, 1, 1, 0)
    assert struct.unpack_from("<4B", raw, d + 16) == (3, 3, 0, 0) and struct.unpack_from("<8B", raw, d + 20) == (block, 0, 0, 0, 0, 0, 0, 0)
    off, length, ctype, *_pos, lower, upper = struct.unpack_from("<HBB4BII", raw, d + 28)
    assert (off, length, ctype, lower, upper) == (0, block * 8 - 1, 0, 0, 0xFFFFFFFF)
    # the blocks, decoded independently, are the texels within the codec's usual error
    for i, data in enumerate(_levels(raw, h)):
        n = N >> i
        per = (-(-n // 4)) ** 2 * block
        got = np.stack([decode(data[z * per : (z + 1) * per], n, n, codec) for z in range(n)])
        want = plain[fmt][i]
        assert got.shape == want.shape
        if n >= 4:
            assert psnr(got, want) > (38 if codec == "bc4" else 35 if i == 0 else 31), (i, psnr(got, want))  # BC7 ~37 dB on 4-voxel features
        else:
            assert np.abs(got.astype(int) - want.astype(int)).max() <= 24


def test_zstd_alone_is_lossless(tmp_path):
    plain, packed = tmp_path / "a.ktx2", tmp_path / "b.ktx2"
    for out, extra in ((plain, []), (packed, ["--compress", "zstd"])):
        assert cli("noise", "-o", out, *NOISE, "--cells", "4", "--format", "r16f", "--mips", *extra).returncode == 0
    a, b = plain.read_bytes(), packed.read_bytes()
    ha, hb = ktx2_header(a), ktx2_header(b)
    assert hb["supercompression"] == 2 and ha["supercompression"] == 0 and len(b) < 0.8 * len(a)
    assert (hb["vkFormat"], hb["typeSize"]) == (ha["vkFormat"], ha["typeSize"])
    assert a[ha["dfdOffset"] : ha["dfdOffset"] + ha["dfdLength"]] == b[hb["dfdOffset"] : hb["dfdOffset"] + hb["dfdLength"]]
    assert _levels(a, ha) == _levels(b, hb)


@pytest.mark.parametrize("fmt,cells,codec,dxgi", [("r8", "4", "bc4", 80), ("rgba8", "4,8", "bc7", 98)])
def test_dds_block_compressed_volume(tmp_path, plain, fmt, cells, codec, dxgi):
    out = tmp_path / "n.dds"
    assert cli("noise", "-o", out, *NOISE, "--cells", cells, "--format", fmt, "--mips", "--compress", codec).returncode == 0
    raw = out.read_bytes()
    size, flags, height, width, pitch, depth, mips = struct.unpack_from("<7I", raw, 4)
    block = 8 if codec == "bc4" else 16
    assert (size, height, width, depth, mips) == (124, N, N, N, 6) and pitch == (N // 4) ** 2 * block
    assert flags & 0x80000 and not flags & 0x8 and flags & 0x800000  # LINEARSIZE, not PITCH; DEPTH
    assert struct.unpack_from("<5I", raw, 128) == (dxgi, 4, 0, 1, 0)
    pos = 148
    for i in range(6):
        n = N >> i
        per = (-(-n // 4)) ** 2 * block
        got = np.stack([decode(raw[pos + z * per : pos + (z + 1) * per], n, n, codec) for z in range(n)])
        pos += n * per
        if n >= 4:
            assert psnr(got, plain[fmt][i]) > (38 if codec == "bc4" else 35 if i == 0 else 31)
    assert pos == len(raw)


@pytest.fixture(scope="module")
def cube_png(tmp_path_factory):
    from PIL import Image

    d = tmp_path_factory.mktemp("cube")
    assert cli("capture", "--cubemap", "-o", d / "s_{face}.png", "--width", 32, "--msaa", "1").returncode == 0
    return [np.asarray(Image.open(d / f"s_{name}.png").convert("RGBA")) for name, *_ in CUBE_FACES]


def _box_srgb(face: np.ndarray) -> np.ndarray:
    n = face.shape[0] // 2
    lin = srgb_to_linear(face[..., :3] / 255.0).reshape(n, 2, n, 2, 3).mean(axis=(1, 3))
    return linear_to_srgb_u8(lin)


def test_dds_cube_map_with_mips(tmp_path, cube_png):
    out = tmp_path / "sky.dds"
    assert cli("capture", "--cubemap", "-o", out, "--width", 32, "--msaa", "1", "--mips").returncode == 0
    raw = out.read_bytes()
    size, flags, height, width, pitch, depth, mips = struct.unpack_from("<7I", raw, 4)
    assert (size, height, width, pitch, mips) == (124, 32, 32, 32 * 4, 6) and flags & 0x8 and flags & 0x20000 and not flags & 0x800000
    caps, caps2 = struct.unpack_from("<2I", raw, 4 + 104)
    assert caps & 0x1000 and caps & 0x8 and caps & 0x400000 and caps2 == 0x200 | 0xFC00  # CUBEMAP and all six faces
    assert struct.unpack_from("<5I", raw, 128) == (29, 3, 0x4, 1, 0)  # R8G8B8A8_UNORM_SRGB, TEXTURE2D, TEXTURECUBE, one cube
    pos = 148
    for f in range(6):  # face-major: each face's levels, largest first
        for i in range(6):
            n = 32 >> i
            img = np.frombuffer(raw, np.uint8, n * n * 4, pos).reshape(n, n, 4)
            if i == 0:
                assert np.array_equal(img, cube_png[f])
            if i == 1:
                assert np.abs(img[..., :3].astype(int) - _box_srgb(cube_png[f]).astype(int)).max() <= 1
            pos += n * n * 4
    assert pos == len(raw)


def test_ktx2_bc7_zstd_cube_map(tmp_path, cube_png):
    out = tmp_path / "sky.ktx2"
    assert cli("capture", "--cubemap", "-o", out, "--width", 32, "--msaa", "1", "--mips", "--compress", "bc7,zstd").returncode == 0
    raw = out.read_bytes()
    h = ktx2_header(raw)
    assert (h["vkFormat"], h["typeSize"], h["pixelWidth"], h["pixelDepth"], h["faceCount"], h["levelCount"], h["supercompression"]) == (
        146,
        1,
        32,
        0,
        6,
        6,
        2,
    )
    d = h["dfdOffset"]
    assert struct.unpack_from("<4B", raw, d + 12) == (134, 1, 2, 0)  # BC7, BT709, sRGB
    levels = _levels(raw, h)
    per = (32 // 4) ** 2 * 16
    assert len(levels[0]) == 6 * per
    for f in range(6):
        got = decode(levels[0][f * per : (f + 1) * per], 32, 32, "bc7")
        assert psnr(got[..., :3], cube_png[f][..., :3]) > 38, f
        assert (got[..., 3] == 255).all(), (f, int((got[..., 3] != 255).sum()))  # opaque faces decode opaque
    got1 = decode(levels[1][: (16 // 4) ** 2 * 16], 16, 16, "bc7")
    assert psnr(got1[..., :3], _box_srgb(cube_png[0])) > 36
    for lv, level in enumerate(levels):  # every mip level of every face
        size = max(1, 32 >> lv)
        n = (-(-size // 4)) ** 2 * 16
        for f in range(6):
            assert (decode(level[f * n : (f + 1) * n], size, size, "bc7")[..., 3] == 255).all(), (lv, f)


def test_opaque_bc7_blocks_decode_opaque(cube_png):
    """bc7enc's mode 6 gives many blocks of an opaque image alpha 254: those are encoded again
    in modes that keep 255 (exports._opaque_bc7), the rest kept. The colour pays for mode 6's
    finer endpoints, most on the smooth sky (56.2 -> 50.7 dB here), least on the clouds (43.2 ->
    42.6): within 6 dB of the plain encoder's, and above 40."""
    from vkclouds import exports

    for face in cube_png:
        rgb = np.ascontiguousarray(face[..., :3])
        h, w = rgb.shape[:2]
        plain = decode(exports._bc7(__import__("etcpak"), np.dstack([rgb, np.full((h, w), 255, np.uint8)]).tobytes(), w, h), w, h, "bc7")
        fixed = decode(exports.encode_blocks(rgb, "bc7"), w, h, "bc7")
        assert (plain[..., 3] != 255).any()  # what the plain encoder does (else this test shows nothing)
        assert (fixed[..., 3] == 255).all()
        assert psnr(fixed[..., :3], rgb) > max(40.0, psnr(plain[..., :3], rgb) - 6.0)
    translucent = np.dstack([cube_png[0][..., :3], np.full(cube_png[0].shape[:2], 128, np.uint8)])
    assert exports.encode_blocks(translucent, "bc7") == exports._bc7(__import__("etcpak"), translucent.tobytes(), 32, 32)  # not opaque: as it was


@pytest.mark.parametrize(
    "args,contains",
    [
        (["noise", "-o", "n.ktx2", "--format", "rgba16f", "--compress", "bc7"], "--format rgba16f is float"),
        (["noise", "-o", "n.ktx2", "--format", "r16f", "--compress", "bc4"], "--format r16f is float"),
        (["noise", "-o", "n.ktx2", "--format", "rgba8", "--compress", "bc4"], "BC4 holds 1 channel"),
        (["noise", "-o", "n.dds", "--format", "r8", "--compress", "zstd"], "zstd supercompression is KTX2's"),
        (["noise", "-o", "n.png", "--format", "r8", "--compress", "bc4"], "applies to .ktx2 and .dds"),
        (["noise", "-o", "n.ktx2", "--format", "r8", "--compress", "bc4,bc7"], "one block codec at a time"),
        (["noise", "-o", "n.ktx2", "--format", "r8", "--compress", "lz4"], "unknown compression 'lz4'"),
        (["capture", "--cubemap", "-o", "n.ktx2", "--compress", "bc4"], "cube map's colour faces take bc7"),
        (["capture", "-o", "n.png", "--compress", "bc7"], "applies to cube maps"),
        (["capture", "--cubemap", "-o", "n_{face}.png", "--mips"], "one .ktx2 or .dds cube map"),
    ],
)
def test_compression_bad_input(tmp_path, args, contains):
    args = [str(tmp_path / a) if a.startswith("n.") or a.startswith("n_") else a for a in args]
    assert_one_line_error(cli(*args, "--width" if args[0] == "capture" else "--size", "16"), 2, [contains])
    assert not [p for p in tmp_path.iterdir() if p.name != "cache"]


def test_hdr_cube_maps_in_ktx2_and_dds(tmp_path):
    """--hdr: a KTX2 (R16G16B16A16_SFLOAT, float DFD) or DDS (R16G16B16A16_FLOAT) cube map whose
    faces are exactly the .exr faces of the same render, the sun unclipped; mips in linear light."""
    import OpenEXR

    assert cli("capture", "--cubemap", "-o", tmp_path / "s_{face}.exr", "--width", 32, "--msaa", "1").returncode == 0
    exr = []
    for name, *_ in CUBE_FACES:
        with OpenEXR.File(str(tmp_path / f"s_{name}.exr")) as f:
            exr.append(f.channels()["RGB"].pixels)
    k, d = tmp_path / "sky.ktx2", tmp_path / "sky.dds"
    for out in (k, d):
        proc = cli("capture", "--cubemap", "--hdr", "--mips", "-o", out, "--width", 32, "--msaa", "1")
        assert proc.returncode == 0, proc.stderr
    raw = k.read_bytes()
    h = ktx2_header(raw)
    assert (h["vkFormat"], h["typeSize"], h["faceCount"], h["levelCount"]) == (97, 2, 6, 6)
    assert struct.unpack_from("<4B", raw, h["dfdOffset"] + 12) == (1, 1, 1, 0)  # RGBSDA, BT709, linear
    lv0 = np.frombuffer(_levels(raw, h)[0], np.float16).reshape(6, 32, 32, 4)
    for i in range(6):
        assert np.array_equal(lv0[i, ..., :3], exr[i]) and np.all(lv0[i, ..., 3] == 1)
    assert lv0.max() > 1  # unclipped (the glow; the 1-degree disc falls between 32-pixel faces' texels)
    lv1 = np.frombuffer(_levels(raw, h)[1], np.float16).reshape(6, 16, 16, 4).astype(np.float64)
    box = lv0.astype(np.float64).reshape(6, 16, 2, 16, 2, 4).mean(axis=(2, 4))
    assert np.allclose(lv1, box, rtol=2e-3, atol=1e-4)
    draw = d.read_bytes()
    assert struct.unpack_from("<5I", draw, 128) == (10, 3, 0x4, 1, 0)  # R16G16B16A16_FLOAT, TEXTURE2D, TEXTURECUBE
    assert struct.unpack_from("<7I", draw, 4)[4] == 32 * 8  # pitch: 8 bytes a texel
    first = np.frombuffer(draw, np.float16, 32 * 32 * 4, 148).reshape(32, 32, 4)
    assert np.array_equal(first[..., :3], exr[0])


@pytest.mark.parametrize(
    "args,contains",
    [
        (["--hdr", "-o", "n.png"], "--hdr applies to cube maps"),
        (["--cubemap", "--hdr", "-o", "n_{face}.png"], "six .exr faces are HDR already"),
        (["--cubemap", "--hdr", "--compress", "bc7", "-o", "n.ktx2"], "an HDR cube map stays half float"),
    ],
)
def test_hdr_cube_map_bad_input(tmp_path, args, contains):
    args = [str(tmp_path / a) if a.startswith(("n.", "n_")) else a for a in args]
    assert_one_line_error(cli("capture", *args, "--width", "16"), 2, [contains])
    assert not [p for p in tmp_path.iterdir() if p.name != "cache"]


def test_bc4_is_encoded_as_well_as_an_encoder_made_for_it(tmp_path):
    """A 64^3 volume's BC4 (the issue's measure): quicktex's BC4 encoder gives 44.7 dB and at
    most 7/255 there, etcpak's 42.3 dB and 11/255. The export does at least as well as the
    former on every slice together, and on the level's worst texel."""
    n = 64
    for name, extra in (("plain", []), ("bc4", ["--compress", "bc4"])):
        assert cli("noise", "-o", tmp_path / f"{name}.ktx2", "--size", str(n), "--format", "r8", *extra).returncode == 0
    plain_raw, bc4_raw = (tmp_path / "plain.ktx2").read_bytes(), (tmp_path / "bc4.ktx2").read_bytes()
    want = np.frombuffer(_levels(plain_raw, ktx2_header(plain_raw))[0], np.uint8).reshape(n, n, n, 1)
    data = _levels(bc4_raw, ktx2_header(bc4_raw))[0]
    per = (n // 4) ** 2 * 8
    got = np.stack([decode(data[z * per : (z + 1) * per], n, n, "bc4") for z in range(n)])
    err = np.abs(got.astype(int) - want.astype(int))
    assert psnr(got, want) >= 44.5 and err.max() <= 7, (psnr(got, want), err.max())
