"""Engine exports of the noise volume (vkclouds/exports.py): KTX 2.0 and DDS read back field by
field against their specifications (no independent reader of these 3D formats is installed),
slice atlases read back with Pillow, raw bytes, mip chains that tile, and the bad-input cases."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from support import assert_one_line_error, cli
from support.exports import ktx2_header, stored_volume, vdb_grid_array

from vkclouds.exports import FORMAT_CODES, mip_chain, texels
from vkclouds.noise_params import FORMATS, NoiseParams, to_stored
from vkclouds.worley.reference import reference_volume

SMALL = ["--size", "16", "--cells", "2", "--supersample", "1"]


@pytest.mark.parametrize("fmt,cells", [("r8", "2"), ("rgba8", "2,4"), ("r16f", "2"), ("rgba16f", "2,4,8"), ("r32f", "2"), ("rgba32f", "2,4")])
def test_ktx2_3d_texture_fields(tmp_path, fmt, cells):
    out = tmp_path / "n.ktx2"
    proc = cli("noise", "-o", out, "--size", "16", "--cells", cells, "--supersample", "1", "--format", fmt, "--mips")
    assert proc.returncode == 0, proc.stderr
    raw = out.read_bytes()
    h = ktx2_header(raw)
    vk_format, _, bits, is_float = FORMAT_CODES[fmt]
    comps = FORMATS[fmt][0]
    texel = comps * bits // 8
    assert (h["vkFormat"], h["typeSize"], h["pixelWidth"], h["pixelHeight"], h["pixelDepth"]) == (vk_format, bits // 8, 16, 16, 16)
    assert (h["layerCount"], h["faceCount"], h["levelCount"], h["supercompression"]) == (0, 1, 5, 0)
    assert h["dfdOffset"] == 80 + 24 * 5 and h["sgdOffset"] == h["sgdLength"] == 0
    # levels: byte lengths of each size, offsets aligned to lcm(texel, 4), smallest level first in the file
    offsets = [o for o, _, _ in h["levels"]]
    for i, (off, length, ulength) in enumerate(h["levels"]):
        n = 16 >> i
        assert length == ulength == n**3 * texel and off % np.lcm(texel, 4) == 0
    assert offsets == sorted(offsets, reverse=True) and offsets[-1] >= h["kvdOffset"] + h["kvdLength"]
    assert h["levels"][0][0] + h["levels"][0][1] == len(raw)
    # level data = the mip chain of the stored volume
    lv0 = np.frombuffer(raw, FORMATS[fmt][1], 16**3 * comps, h["levels"][0][0]).reshape(16, 16, 16, comps)
    lv1 = np.frombuffer(raw, FORMATS[fmt][1], 8**3 * comps, h["levels"][1][0]).reshape(8, 8, 8, comps)
    assert np.array_equal(mip_chain(lv0, fmt, True)[1], lv1)
    # the Data Format Descriptor
    d = h["dfdOffset"]
    total, word0, version, block = struct.unpack_from("<IIHH", raw, d)
    assert total == h["dfdLength"] == 4 + 24 + 16 * comps and word0 == 0 and version == 2 and block == 24 + 16 * comps
    model, primaries, transfer, flags = struct.unpack_from("<4B", raw, d + 12)
    assert (model, primaries, transfer, flags) == (1, 1, 1, 0)  # RGBSDA, BT709, LINEAR, straight alpha
    assert struct.unpack_from("<4B", raw, d + 16) == (0, 0, 0, 0) and struct.unpack_from("<8B", raw, d + 20)[0] == texel
    for i in range(comps):
        off, length, ctype, *_pos, lower, upper = struct.unpack_from("<HBB4BII", raw, d + 28 + 16 * i)
        assert off == i * bits and length == bits - 1 and ctype & 0x0F == [0, 1, 2, 15][i]
        if is_float:
            assert ctype & 0xC0 == 0xC0 and (lower, upper) == (0xBF800000, 0x3F800000)
        else:
            assert ctype & 0xC0 == 0 and (lower, upper) == (0, 255)
    # key/value data, sorted, each entry padded to 4 bytes
    kvd = raw[h["kvdOffset"] : h["kvdOffset"] + h["kvdLength"]]
    entries, pos = {}, 0
    while pos < len(kvd):
        (n,) = struct.unpack_from("<I", kvd, pos)
        key, value = kvd[pos + 4 : pos + 4 + n].split(b"\0", 1)
        entries[key.decode()] = value.rstrip(b"\0").decode()
        pos += 4 + n + (-(4 + n)) % 4
    assert list(entries) == ["KTXorientation", "KTXwriter"] and entries["KTXorientation"] == "rdi" and entries["KTXwriter"].startswith("vkclouds ")


@pytest.mark.parametrize(
    "fmt,cells,dxgi", [("r8", "2", 61), ("rgba8", "2,4", 28), ("r16f", "2", 54), ("rgba16f", "2,4", 10), ("r32f", "2", 41), ("rgba32f", "2", 2)]
)
def test_dds_volume_fields(tmp_path, fmt, cells, dxgi):
    out = tmp_path / "n.dds"
    proc = cli("noise", "-o", out, "--size", "16", "--cells", cells, "--supersample", "1", "--format", fmt, "--mips")
    assert proc.returncode == 0, proc.stderr
    raw = out.read_bytes()
    assert raw[:4] == b"DDS "
    size, flags, height, width, pitch, depth, mips = struct.unpack_from("<7I", raw, 4)
    texel = FORMATS[fmt][0] * np.dtype(FORMATS[fmt][1]).itemsize
    assert (size, height, width, depth, mips, pitch) == (124, 16, 16, 16, 5, 16 * texel)
    assert flags & 0x1 and flags & 0x2 and flags & 0x4 and flags & 0x1000 and flags & 0x800000 and flags & 0x20000
    pf_size, pf_flags, fourcc = struct.unpack_from("<3I", raw, 4 + 72)
    assert pf_size == 32 and pf_flags == 0x4 and fourcc.to_bytes(4, "little") == b"DX10"
    caps, caps2 = struct.unpack_from("<2I", raw, 4 + 104)
    assert caps & 0x1000 and caps & 0x8 and caps & 0x400000 and caps2 == 0x200000  # TEXTURE, COMPLEX, MIPMAP; VOLUME
    assert struct.unpack_from("<5I", raw, 128) == (dxgi, 4, 0, 1, 0)  # DXGI format, TEXTURE3D, array size 1
    assert len(raw) == 148 + sum((16 >> i) ** 3 * texel for i in range(5))  # largest level first, packed


def test_slice_atlas_and_sidecar(tmp_path):
    out = tmp_path / "atlas.png"
    proc = cli("noise", "-o", out, "--size", "16", "--cells", "2", "--supersample", "1", "--format", "r8")
    assert proc.returncode == 0, proc.stderr
    assert "Unity: Texture Shape 3D, Columns 4, Rows 4" in proc.stdout and "Tile Size X 16" in proc.stdout
    assert "Slices Horizontal 4, Vertical 4" in proc.stdout
    from PIL import Image

    img = np.asarray(Image.open(out))
    vol = stored_volume("r8")[..., 0]
    assert img.shape == (64, 64) and img.dtype == np.uint8
    for z in range(16):
        r, c = divmod(z, 4)
        assert np.array_equal(img[r * 16 : (r + 1) * 16, c * 16 : (c + 1) * 16], vol[z]), z
    side = json.loads((tmp_path / "atlas.png.json").read_text())
    assert side["grid"] == {"columns": 4, "rows": 4, "tile": [16, 16]} and side["format"] == "r8" and side["cells"] == [2]
    assert side["slice_order"].startswith("row-major from the top-left") and len(side["channel_means"]) == 1
    # a one-channel float volume is a 16-bit grey atlas
    out16 = tmp_path / "a16.png"
    assert cli("noise", "-o", out16, *SMALL).returncode == 0
    img16 = np.asarray(Image.open(out16))
    assert img16.dtype in (np.uint16, np.int32) and img16.max() > 255 and json.loads((tmp_path / "a16.png.json").read_text())["bits"] == 16


def test_atlas_reads_back_as_an_engine_does_and_still_tiles(tmp_path):
    """32 slices (not a square count): the engine's reading (depth = columns x rows cells,
    row-major) gives back exactly the volume, which tiles in z (no black slice appended)."""
    from PIL import Image

    out = tmp_path / "a.png"
    proc = cli("noise", "-o", out, "--size", "32", "--cells", "4", "--supersample", "1", "--format", "r8")
    assert proc.returncode == 0, proc.stderr
    side = json.loads((tmp_path / "a.png.json").read_text())
    columns, rows = side["grid"]["columns"], side["grid"]["rows"]
    assert (columns, rows) == (8, 4) and f"Columns {columns}, Rows {rows}" in proc.stdout
    img = np.asarray(Image.open(out))
    assert img.shape == (rows * 32, columns * 32)
    vol = np.stack([img[(z // columns) * 32 : (z // columns + 1) * 32, (z % columns) * 32 : (z % columns + 1) * 32] for z in range(columns * rows)])
    ref = to_stored(reference_volume(NoiseParams(size=32, cells=(4,), supersample=1, format="r8")), "r8")[..., 0]
    assert np.abs(vol.astype(int) - ref.astype(int)).max() <= 1
    wrap = np.abs(vol[-1].astype(float) - vol[0].astype(float)).mean()  # the z seam
    inner = np.mean([np.abs(vol[z + 1].astype(float) - vol[z].astype(float)).mean() for z in range(31)])
    assert wrap < 2 * inner
    # the settings that matter, named
    for words in ("sRGB (Color Texture) off", "Max Size 256", "Compression None", "sRGB off", "Compress Mode Lossless"):
        assert words in proc.stdout, words


def test_16_bit_png_atlas_points_godot_at_exr(tmp_path):
    proc = cli("noise", "-o", tmp_path / "a.png", *SMALL)
    assert proc.returncode == 0 and "write the atlas as .exr for Godot" in proc.stdout, proc.stderr
    proc = cli("noise", "-o", tmp_path / "b.png", *SMALL, "--format", "r8")
    assert proc.returncode == 0 and ".exr for Godot" not in proc.stdout


def test_16_bit_rgba_atlas_reads_back_with_openimageio(tmp_path):
    """A multi-channel float volume is a 16-bit RGBA atlas (pypng); OpenImageIO, an independent
    reader, finds every slice's texels in it to 16-bit precision, alpha 1 past the channels."""
    oiio = pytest.importorskip("OpenImageIO")
    out = tmp_path / "a.png"
    proc = cli("noise", "-o", out, "--size", "16", "--cells", "2,4", "--supersample", "1", "--format", "rgba16f")
    assert proc.returncode == 0, proc.stderr
    inp = oiio.ImageInput.open(str(out))
    assert inp is not None, oiio.geterror()
    spec = inp.spec()
    assert (spec.width, spec.height, spec.nchannels, str(spec.format)) == (64, 64, 4, "uint16")
    img = inp.read_image(format="uint16")
    inp.close()
    vol = stored_volume("rgba16f", cells=(2, 4)).astype(np.float64)[..., :2]  # the numpy reference, stored as half
    for z in range(16):
        r, c = divmod(z, 4)
        tile = img[r * 16 : (r + 1) * 16, c * 16 : (c + 1) * 16].astype(np.float64) / 65535
        assert np.abs(tile[..., :2] - vol[z]).max() < 2e-3, z  # GPU vs reference, half -> 16 bits
        assert np.all(tile[..., 2] == 0.0)
        assert np.all(tile[..., 3] == 1.0)
    assert json.loads((tmp_path / "a.png.json").read_text())["bits"] == 16


def test_raw_bytes_and_sidecar(tmp_path):
    out = tmp_path / "n.raw"
    proc = cli("noise", "-o", out, "--size", "16", "--cells", "2,4", "--supersample", "1", "--format", "rgba16f")
    assert proc.returncode == 0, proc.stderr
    side = json.loads((tmp_path / "n.raw.json").read_text())
    assert side["channels"] == 4 and side["format"] == "rgba16f" and side["layout"].startswith("[z][y][x][channel]")
    assert side["byte_order"] == "little-endian" and side["bytes_per_channel"] == 2
    data = np.frombuffer(out.read_bytes(), np.float16).reshape(16, 16, 16, 4)
    ref = reference_volume(NoiseParams(size=16, cells=(2, 4), supersample=1, format="rgba16f"))
    assert np.abs(data[..., :2].astype(np.float32) - ref).max() < 1e-3 and not data[..., 2:].any()
    assert texels(data, "rgba16f").shape == (16, 16, 16, 4)


@pytest.mark.parametrize(
    "args,contains",
    [
        (["-o", "n.vtf"], "'.vtf' is not a container vkclouds writes"),
        (["-o", "n"], "no extension to tell the container"),
        (["-o", "n.png", "--mips"], ".png holds one level"),
        (["-o", "n.npy", "--mips"], ".npy holds one level"),
        (["-o", "n.ktx2", "--float"], "--float applies to .npy"),
    ],
)
def test_export_bad_input(tmp_path, args, contains):
    args = [str(tmp_path / a) if a.startswith("n") else a for a in args]
    assert_one_line_error(cli("noise", *args, *SMALL), 2, [contains])
    assert not list(tmp_path.iterdir()) or [p.name for p in tmp_path.iterdir()] == ["cache"]


def test_dds_rgba8_volume_reads_back_with_openimageio(tmp_path):
    """OpenImageIO, an independent reader, opens our RGBA8 DDS volume (it reads no R8 or float
    DDS volumes) as 16x16x16 RGBA8 and finds the texels we wrote in its first slice (OpenImageIO
    3.2.2 hands back slice 0 for every z of a DDS volume, ours or not, so the deeper slices are
    checked field by field above)."""
    oiio = pytest.importorskip("OpenImageIO")
    out = tmp_path / "n.dds"
    assert cli("noise", "-o", out, "--size", "16", "--cells", "2,4", "--supersample", "1", "--format", "rgba8", "--mips").returncode == 0
    inp = oiio.ImageInput.open(str(out))
    assert inp is not None, oiio.geterror()
    spec = inp.spec()
    assert (spec.width, spec.height, spec.depth, spec.nchannels) == (16, 16, 16, 4)
    first = np.asarray(inp.read_scanlines(0, 0, 0, 16, 0, 0, 4, oiio.UINT8)).reshape(16, 16, 4)
    inp.close()
    vol = texels(stored_volume("rgba8", cells=(2, 4)), "rgba8")
    assert np.array_equal(first, vol[0]) and not np.array_equal(first, vol[1])


def test_exr_atlas_reads_back_with_openexr(tmp_path):
    import OpenEXR

    out = tmp_path / "atlas.exr"
    proc = cli("noise", "-o", out, "--size", "16", "--cells", "2,4", "--supersample", "1", "--format", "rgba32f")
    assert proc.returncode == 0 and "Columns 4, Rows 4" in proc.stdout, proc.stderr
    with OpenEXR.File(str(out)) as f:
        ch = f.channels()
        assert sorted(ch) == ["G", "R"] and ch["R"].pixels.dtype == np.float16 and ch["R"].pixels.shape == (64, 64)
        r = ch["R"].pixels.astype(np.float32)
    ref = reference_volume(NoiseParams(size=16, cells=(2, 4), supersample=1, format="rgba32f"))
    for z in (0, 5, 15):
        row, col = divmod(z, 4)
        assert np.abs(r[row * 16 : (row + 1) * 16, col * 16 : (col + 1) * 16] - ref[z, :, :, 0]).max() < 1e-3
    assert json.loads((tmp_path / "atlas.exr.json").read_text())["sample"] == "half float"


def test_exr_stills_are_hdr_and_agree_with_the_8_bit_picture(tmp_path):
    """An .exr still is rendered to a float target: linear light, half float, agreeing with the
    PNG of the same frame wherever the PNG is not clipped (within a step of its 8 bits)."""
    import OpenEXR
    from PIL import Image

    png, exr = tmp_path / "c.png", tmp_path / "c.exr"
    for out in (png, exr):
        assert cli("capture", "-o", out, "--width", "48", "--height", "27", "--msaa", "1").returncode == 0
    with OpenEXR.File(str(exr)) as f:
        lin = f.channels()["RGB"].pixels.astype(np.float32)
    srgb = np.asarray(Image.open(png)).astype(np.float32) / 255
    expect = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    step = np.where(srgb <= 0.04045, 1 / 255 / 12.92, 2.4 / 1.055 * ((srgb + 0.055) / 1.055) ** 1.4 / 255)  # d(linear) per 8-bit step
    unclipped = lin.max(axis=2, keepdims=True) < 0.95
    assert lin.shape == (27, 48, 3) and unclipped.mean() > 0.5
    assert np.all((np.abs(lin - expect) <= step + 1e-4) | ~unclipped)


@pytest.fixture(scope="module")
def hdr_panorama(tmp_path_factory):
    import OpenEXR

    d = tmp_path_factory.mktemp("hdr")
    assert cli("capture", "--panorama", "-o", d / "p.exr", "--width", "256", "--msaa", "1").returncode == 0
    with OpenEXR.File(str(d / "p.exr")) as f:
        return d, f.channels()["RGB"].pixels.astype(np.float32)


def test_hdr_panorama_holds_the_sun_unclipped(hdr_panorama):
    """The sun's disc is far above 1.0 and at least 20x the sky's mean, where the sun is (the
    default light: elevation 30, azimuth -60 from -z, to the left of the panorama's centre)."""
    _, pano = hdr_panorama
    assert pano.shape == (128, 256, 3) and pano.max() > 1.0
    lum = pano.mean(axis=2)
    sun = lum > 100
    rows, cols = np.nonzero(sun)
    assert sun.any() and lum[sun].mean() > 20 * lum[:64].mean()
    lon = ((cols.mean() + 0.5) / 256 * 2 - 1) * 180
    lat = (0.5 - (rows.mean() + 0.5) / 128) * 180
    assert abs(lon + 60) < 3 and abs(lat - 30) < 3, (lon, lat)


def test_radiance_hdr_reads_back_with_openimageio(tmp_path, hdr_panorama):
    """.hdr (Radiance RGBE, run-length scanlines) of the same panorama: OpenImageIO, an
    independent reader, finds the EXR's values within RGBE's 8-bit mantissa."""
    oiio = pytest.importorskip("OpenImageIO")
    _, pano = hdr_panorama
    out = tmp_path / "p.hdr"
    assert cli("capture", "--panorama", "-o", out, "--width", "256", "--msaa", "1").returncode == 0
    inp = oiio.ImageInput.open(str(out))
    assert inp is not None, oiio.geterror()
    img = inp.read_image(format="float")
    inp.close()
    assert img.shape == pano.shape
    top = pano.max(axis=2, keepdims=True)
    assert np.all(np.abs(img - pano) <= top / 128 + 2e-3 * top + 1e-6)
    assert img.max() > 1000


@pytest.mark.parametrize(
    "args,contains",
    [
        (["--aov", "depth", "-o", "x.hdr"], "--aov writes one multi-layer OpenEXR"),
        (["--frames", "3", "-o", "x.hdr"], "x.hdr"),
        (["--convention", "three", "-o", "x.png"], "give --cubemap or --panorama"),
        (["--panorama", "--convention", "babylon", "-o", "x.png"], "three"),
    ],
)
def test_hdr_and_convention_bad_input(tmp_path, args, contains):
    args = [str(tmp_path / a) if a.startswith("x.") else a for a in args]
    assert_one_line_error(cli("capture", *args, "--width", "16", "--height", "16"), 2, [contains])
    assert not [p for p in tmp_path.iterdir() if p.name != "cache"]


def _openvdb_or_skip():
    from vkclouds.vdb import openvdb_python

    try:
        return openvdb_python()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"OpenVDB's Python module is missing: {exc}")


@pytest.mark.parametrize("cells", ["4", "2,4,8"])
def test_noise_vdb_grids_hold_the_npy_values(tmp_path, cells):
    """`noise -o w.vdb`: a float grid named density (and one an octave), its voxel size, read
    back by OpenVDB equal to the .npy's values at every voxel."""
    from vkclouds.vdb import read_vdb

    _openvdb_or_skip()
    args = ["--size", "16", "--cells", cells, "--supersample", "1"]
    assert cli("noise", "-o", tmp_path / "w.npy", *args, "--float").returncode == 0
    proc = cli("noise", "-o", tmp_path / "w.vdb", *args, "--voxel", "0.5")
    assert proc.returncode == 0, proc.stderr
    npy = np.load(tmp_path / "w.npy")
    npy = npy[..., None] if npy.ndim == 3 else npy
    got = read_vdb(str(tmp_path / "w.vdb"))
    names = ["density", "octave_1", "octave_2", "octave_3"][: npy.shape[-1]]
    assert [g["name"] for g in got["grids"]] == names and got["meta"]["generator"] == "vkclouds"
    for c, g in enumerate(got["grids"]):
        assert g["type"] == "float" and g["voxel"] == [0.5] * 3 and g["origin"] == pytest.approx([0.25] * 3)
        assert g["meta"]["cells"] == int(cells.split(",")[c])
        full = vdb_grid_array(g, (16, 16, 16))
        assert np.array_equal(full, npy[..., c].transpose(2, 1, 0))  # [z, y, x] -> OpenVDB's (i, j, k) = (x, y, z)
    assert "tiles every 8 m" in proc.stdout


def test_vdb_without_openvdb_is_one_line(tmp_path):
    env = {"VKCLOUDS_OPENVDB_PYTHON": str(tmp_path / "no-python")}
    proc = cli("noise", "-o", tmp_path / "w.vdb", "--size", "8", "--cells", "2", "--supersample", "1", env=env)
    assert_one_line_error(proc, 2, ["VKCLOUDS_OPENVDB_PYTHON", "cannot import OpenVDB's pyopenvdb"])
    proc = cli("bake-volume", "-o", tmp_path / "r.vdb", "--region", "0,0,0,4,4,4", "--voxel", "1", env=env)
    assert_one_line_error(proc, 2, ["cannot import OpenVDB's pyopenvdb"])
    assert not list(tmp_path.iterdir())
    proc = cli("noise", "-o", tmp_path / "w.png", "--voxel", "1")
    assert_one_line_error(proc, 2, ["--voxel sets a .vdb's voxel size"])
