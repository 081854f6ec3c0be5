"""Engine exports of the noise volume: KTX 2.0 and DDS 3D textures (with mip chains), slice
atlases for Unity / Unreal / Godot, and raw bytes with a JSON sidecar. Pure numpy and struct:
the containers are encoded here from their specifications (KTX 2.0, the Khronos Data Format
1.3 basic descriptor block, DirectX's DDS_HEADER / DDS_HEADER_DXT10) and written atomically
through vkclouds.writers."""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import numpy as np

from vkclouds._version import __version__
from vkclouds.colour import linear_to_srgb_u8, srgb_to_linear
from vkclouds.errors import ConfigError, OutputError
from vkclouds.extras import need
from vkclouds.noise_params import FORMATS, to_float, to_stored
from vkclouds.vdb import Grid, openvdb_python, write_vdb
from vkclouds.writers import atomic_group, check_writable, write_bytes, write_exr, write_image, write_npy

NOISE_CONTAINERS = (".npy", ".ktx2", ".dds", ".png", ".exr", ".raw", ".vdb")
WITH_LEVELS = (".ktx2", ".dds")

# stored format -> (VkFormat, DXGI_FORMAT, bits per channel, float?)
FORMAT_CODES = {
    "r8": (9, 61, 8, False),  # VK_FORMAT_R8_UNORM, DXGI_FORMAT_R8_UNORM
    "rgba8": (37, 28, 8, False),  # VK_FORMAT_R8G8B8A8_UNORM, DXGI_FORMAT_R8G8B8A8_UNORM
    "r16f": (76, 54, 16, True),  # VK_FORMAT_R16_SFLOAT, DXGI_FORMAT_R16_FLOAT
    "rgba16f": (97, 10, 16, True),  # VK_FORMAT_R16G16B16A16_SFLOAT, DXGI_FORMAT_R16G16B16A16_FLOAT
    "r32f": (100, 41, 32, True),  # VK_FORMAT_R32_SFLOAT, DXGI_FORMAT_R32_FLOAT
    "rgba32f": (109, 2, 32, True),  # VK_FORMAT_R32G32B32A32_SFLOAT, DXGI_FORMAT_R32G32B32A32_FLOAT
}
# block codecs: bytes a 4x4 block, VkFormat (unorm, srgb), DXGI_FORMAT (unorm, srgb), the KDFS
# colour model (KHR_DF_MODEL_BC4 / _BC7), the channels it holds
BLOCK_CODECS = {
    "bc4": (8, (139, None), (80, None), 131, 1),  # VK_FORMAT_BC4_UNORM_BLOCK, DXGI_FORMAT_BC4_UNORM
    "bc7": (16, (145, 146), (98, 99), 134, 4),  # VK_FORMAT_BC7_UNORM/SRGB_BLOCK, DXGI_FORMAT_BC7_UNORM(_SRGB)
}
COMPRESSIONS = ("zstd", *BLOCK_CODECS)
ZSTD_LEVEL = 19
KTX2_IDENTIFIER = bytes([0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A])


def texels(data: np.ndarray, fmt: str) -> np.ndarray:
    """The stored texels as the container holds them: [z, y, x, C] with C the format's channel
    count (a 1-channel volume in an RGBA format is padded with zeros)."""
    comps = FORMATS[fmt][0]
    arr = data if data.ndim == 4 else data[..., None]
    if arr.shape[-1] < comps:
        pad = np.zeros(arr.shape[:3] + (comps - arr.shape[-1],), arr.dtype)
        arr = np.concatenate([arr, pad], axis=-1)
    return np.ascontiguousarray(arr.astype(FORMATS[fmt][1], copy=False))


def mip_chain(data: np.ndarray, fmt: str, mips: bool) -> list[np.ndarray]:
    """Level 0 and, with ``mips``, each 2x2x2 box-filtered level below it (in float, then stored
    as ``fmt``) while the size stays even. Averaging aligned 2x2x2 blocks of a volume that tiles
    with an even period gives a volume that tiles with half the period: every level tiles."""
    levels = [texels(data, fmt)]
    if not mips:
        return levels
    f = to_float(levels[0]).astype(np.float64)
    while f.shape[0] % 2 == 0 and f.shape[0] > 1:
        n = f.shape[0] // 2
        f = f.reshape(n, 2, n, 2, n, 2, -1).mean(axis=(1, 3, 5))
        levels.append(to_stored(f, fmt))
    return levels


def _align(n: int, a: int) -> int:
    return -(-n // a) * a


# ---------------------------------------------------------------- compression
def parse_compress(text: str | None) -> tuple[str, ...]:
    """``--compress`` (``zstd``, ``bc4``, ``bc7``, comma-combined: ``bc7,zstd``) as a tuple, block
    codec first; ConfigError for an unknown name or two block codecs."""
    if not text:
        return ()
    names = tuple(dict.fromkeys(n.strip().lower() for n in str(text).split(",") if n.strip()))
    for n in names:
        if n not in COMPRESSIONS:
            raise ConfigError(f"unknown compression {n!r}: choose from {', '.join(COMPRESSIONS)} (comma-combined, e.g. bc7,zstd)")
    blocks = [n for n in names if n in BLOCK_CODECS]
    if len(blocks) > 1:
        raise ConfigError(f"one block codec at a time: {' and '.join(blocks)} (BC4 holds one channel, BC7 four)")
    return (*blocks, *(n for n in names if n == "zstd"))


def block_codec(compress: tuple[str, ...]) -> str | None:
    return next((n for n in compress if n in BLOCK_CODECS), None)


def check_compress(path: str, ext: str, compress: tuple[str, ...], fmt: str | None, what: str = "volume") -> None:
    """ConfigError before any GPU work unless ``compress`` suits the container ``ext`` and the
    stored format ``fmt`` (None: a cube map's 8-bit sRGB faces)."""
    if not compress:
        return
    codec = block_codec(compress)
    if codec == "bc4":
        need("quicktex", "BC4 blocks")
    elif codec:
        need("etcpak", "BC7 blocks")
    if "zstd" in compress:
        need("zstandard", "zstd supercompression")
    if ext not in (".ktx2", ".dds"):
        raise ConfigError(f"--compress applies to .ktx2 and .dds, not {ext or 'a name without an extension'} ({path})")
    if "zstd" in compress and ext != ".ktx2":
        raise ConfigError(f"zstd supercompression is KTX2's: write {Path(path).with_suffix('.ktx2').name}, or drop zstd for .dds")
    codec = block_codec(compress)
    if codec is None:
        return
    if fmt in (None, "hdr"):  # a cube map: RGBA 8-bit sRGB faces, or half floats with --hdr
        if codec == "bc4":
            raise ConfigError("BC4 holds one channel: a cube map's colour faces take bc7")
        if codec and fmt == "hdr":
            raise ConfigError(f"{codec.upper()} encodes 8-bit texels: an HDR cube map stays half float (zstd still applies to .ktx2)")
        return
    comps, (_, _, bits, is_float) = FORMATS[fmt][0], FORMAT_CODES[fmt]
    want = "r8" if codec == "bc4" else "rgba8"
    if is_float or bits != 8:
        raise ConfigError(f"{codec.upper()} encodes 8-bit unorm texels, and --format {fmt} is float: use --format {want} with --compress {codec}")
    if comps != BLOCK_CODECS[codec][4]:
        raise ConfigError(f"{codec.upper()} holds {BLOCK_CODECS[codec][4]} channel(s), and --format {fmt} has {comps}: use --format {want}")


def encode_blocks(image: np.ndarray, codec: str) -> bytes:
    """One uint8 image [h, w, C] as 4x4 blocks, rows of blocks top-down; an edge that is not a
    multiple of 4 (the last mips) is padded by repeating its last texel. BC4 is quicktex's
    encoder (on a 64^3 noise volume 44.7 dB and at most 7/255, where etcpak's gives 42.3 dB and
    11/255), BC7 etcpak's bc7enc."""
    h, w = image.shape[:2]
    rgba = np.zeros((h, w, 4), np.uint8)
    rgba[..., 3] = 255
    rgba[..., : image.shape[2]] = image
    ph, pw = -h % 4, -w % 4
    if ph or pw:
        rgba = np.pad(rgba, ((0, ph), (0, pw), (0, 0)), mode="edge")
    data = np.ascontiguousarray(rgba).tobytes()
    if codec == "bc4":
        quicktex = need("quicktex", "BC4 blocks")
        bc4 = need("quicktex.s3tc.bc4", "BC4 blocks")
        return bc4.BC4Encoder(0).encode(quicktex.RawTexture.frombytes(data, w + pw, h + ph)).tobytes()
    etcpak = need("etcpak", "BC7 blocks")
    blocks = _bc7(etcpak, data, w + pw, h + ph)
    if image.shape[2] < 4 or (image[..., 3] == 255).all():
        blocks = _opaque_bc7(etcpak, data, w + pw, h + ph, blocks)
    return blocks


def _bc7(etcpak, data: bytes, w: int, h: int, modes: int | None = None) -> bytes:
    params = etcpak.BC7CompressBlockParams()
    params.init_linear_weights()  # data, not a photograph: every channel weighs the same
    params.m_uber_level = 1
    if modes is not None:
        params.m_mode_mask = modes
    return etcpak.compress_bc7(data, w, h, params)


# the BC7 modes whose alpha is 255 by construction (0-3: no alpha) or exactly (5: 8-bit alpha endpoints)
_OPAQUE_MODES = (1 << 1) | (1 << 5)


def _opaque_bc7(etcpak, data: bytes, w: int, h: int, blocks: bytes) -> bytes:
    """BC7 blocks of an opaque image that decode opaque: bc7enc's mode 6 (RGBA, 7-bit endpoints
    and a p-bit) often gives an opaque block alpha 254. Such a block is replaced by the image's
    block in a mode that keeps 255 (_OPAQUE_MODES); a mode-6 block whose alpha endpoints both
    decode to 255 is kept. The colour pays for mode 6's finer endpoints: the default scene's
    32x32 faces go from 43.2-56.2 dB (with alpha 254) to 42.6-50.7, most on the smooth sky; a
    128x128 face from 50.4 to 49.1."""
    b = np.frombuffer(blocks, np.uint8).reshape(-1, 16)
    lo = b[:, :8].copy().view("<u8")[:, 0]
    hi = b[:, 8:].copy().view("<u8")[:, 0]
    low_bit = lo & (~lo + np.uint64(1))  # the mode is the place of the first set bit
    alpha = ((lo >> np.uint64(49)) & np.uint64(0x3FFF)) == np.uint64(0x3FFF)  # mode 6's A0 and A1: 127 each
    pbits = ((lo >> np.uint64(63)) & np.uint64(1)) & (hi & np.uint64(1))  # ... with both p-bits set
    keep = ((low_bit <= np.uint64(1 << 3)) & (low_bit != 0)) | ((low_bit == np.uint64(1 << 6)) & alpha & (pbits == 1))
    if keep.all():
        return blocks
    opaque = np.frombuffer(_bc7(etcpak, data, w, h, _OPAQUE_MODES), np.uint8).reshape(-1, 16)
    return np.where(keep[:, None], b, opaque).tobytes()


def block_level(level: np.ndarray, codec: str) -> bytes:
    """A level [z, y, x, C] (or [y, x, C]) as blocks, slice by slice (blocks are 4x4x1)."""
    slices = level if level.ndim == 4 else level[None]
    return b"".join(encode_blocks(sl, codec) for sl in slices)


def zstd_compress(data: bytes) -> bytes:
    zstandard = need("zstandard", "zstd supercompression")
    return zstandard.ZstdCompressor(level=ZSTD_LEVEL).compress(data)


# ---------------------------------------------------------------- KTX 2.0
def _dfd_blocks(codec: str, srgb: bool) -> bytes:
    """The Data Format Descriptor of a BC format: one basic block of the codec's colour model,
    4x4x1 texel blocks, one sample spanning the whole block (KDFS 1.3, section 5.6)."""
    size, _, _, model, _ = BLOCK_CODECS[codec]
    sample = struct.pack("<HBB4BII", 0, size * 8 - 1, 0, 0, 0, 0, 0, 0, 0xFFFFFFFF)
    block = struct.pack("<IHH4B4B8B", 0, 2, 24 + len(sample), model, 1, 2 if srgb else 1, 0, 3, 3, 0, 0, size, 0, 0, 0, 0, 0, 0, 0) + sample
    return struct.pack("<I", 4 + len(block)) + block


def _dfd(comps: int, bits: int, is_float: bool, srgb: bool = False) -> bytes:
    """The Data Format Descriptor: one basic block (RGBSDA, BT.709 primaries, a linear or sRGB
    transfer), one sample per channel; unorm samples span 0..2^bits - 1, float samples are flagged
    FLOAT|SIGNED with -1..1; with the sRGB transfer, alpha is flagged LINEAR."""
    channel_ids = [0, 1, 2, 15][:comps]  # R, G, B, A
    texel = comps * bits // 8
    samples = b""
    for i, cid in enumerate(channel_ids):
        if is_float:
            qualifiers, lower, upper = 0x80 | 0x40, 0xBF800000, 0x3F800000
        else:
            qualifiers, lower, upper = 0x10 if srgb and cid == 15 else 0, 0, (1 << bits) - 1
        samples += struct.pack("<HBB4BII", i * bits, bits - 1, cid | qualifiers, 0, 0, 0, 0, lower, upper)
    block_size = 24 + len(samples)
    transfer = 2 if srgb else 1
    block = struct.pack("<IHH4B4B8B", 0, 2, block_size, 1, 1, transfer, 0, 0, 0, 0, 0, texel, 0, 0, 0, 0, 0, 0, 0) + samples
    return struct.pack("<I", 4 + len(block)) + block


def _kvd(pairs: list[tuple[str, str]]) -> bytes:
    out = b""
    for key, value in sorted(pairs):
        kv = key.encode() + b"\0" + value.encode() + b"\0"
        entry = struct.pack("<I", len(kv)) + kv
        out += entry + b"\0" * (_align(len(entry), 4) - len(entry))
    return out


def _ktx2(
    vk_format: int,
    type_size: int,
    extent: tuple[int, int, int],
    faces: int,
    levels: list[bytes],
    texel: int,
    dfd: bytes,
    orientation: str,
    writer: str,
    zstd: bool = False,
) -> bytes:
    """The one KTX 2.0 container: ``levels`` (largest first, each with its ``faces`` faces in a
    row) stored smallest first, each aligned to lcm(texel or block size, 4); with ``zstd``, each
    level Zstandard-supercompressed (supercompressionScheme 2) and stored unaligned."""
    count = len(levels)
    sizes = [len(lv) for lv in levels]
    if zstd:
        levels = [zstd_compress(lv) for lv in levels]
    header_size = 80 + 24 * count
    kvd = _kvd([("KTXorientation", orientation), ("KTXwriter", writer)])
    dfd_offset = header_size
    kvd_offset = dfd_offset + len(dfd)
    align = 1 if zstd else math.lcm(texel, 4)
    offsets = [0] * count
    pos = kvd_offset + len(kvd)
    blobs = []
    for i in reversed(range(count)):
        start = _align(pos, align)
        blobs.append(b"\0" * (start - pos))
        offsets[i] = start
        blobs.append(levels[i])
        pos = start + len(levels[i])
    width, height, depth = extent
    head = KTX2_IDENTIFIER + struct.pack("<9I", vk_format, type_size, width, height, depth, 0, faces, count, 2 if zstd else 0)
    index = struct.pack("<4I2Q", dfd_offset, len(dfd), kvd_offset, len(kvd), 0, 0)
    level_index = b"".join(struct.pack("<3Q", offsets[i], len(levels[i]), sizes[i]) for i in range(count))
    out = head + index + level_index
    assert len(out) == header_size
    return out + dfd + kvd + b"".join(blobs)


def encode_ktx2(levels: list[np.ndarray], fmt: str, writer: str, compress: tuple[str, ...] = ()) -> bytes:
    """A KTX 2.0 3D texture of the volume's mip ``levels`` (largest first) in ``fmt``, or with
    ``compress`` in a BC format (each z-slice 4x4 blocks) and/or Zstd-supercompressed."""
    vk_format, _, bits, is_float = FORMAT_CODES[fmt]
    n = levels[0].shape[0]
    comps = levels[0].shape[-1]
    codec = block_codec(compress)
    zstd = "zstd" in compress
    if codec:
        size, (vk_unorm, _), _, _, _ = BLOCK_CODECS[codec]
        data = [block_level(lv, codec) for lv in levels]
        return _ktx2(vk_unorm, 1, (n, n, n), 1, data, size, _dfd_blocks(codec, False), "rdi", writer, zstd)
    dfd = _dfd(FORMATS[fmt][0], bits, is_float)
    return _ktx2(vk_format, bits // 8, (n, n, n), 1, [lv.tobytes() for lv in levels], levels[0].dtype.itemsize * comps, dfd, "rdi", writer, zstd)


def cube_rgba(faces: list[np.ndarray]) -> list[np.ndarray]:
    """Six RGB(A) uint8 faces as RGBA (alpha 255 where they have none)."""
    out = []
    for f in faces:
        a = np.full(f.shape[:2] + (4,), 255, np.uint8)
        a[..., : f.shape[2]] = f[..., :4]
        out.append(a)
    return out


def cube_mips(faces: list[np.ndarray], mips: bool) -> list[list[np.ndarray]]:
    """Levels of six RGBA sRGB uint8 faces (or float linear faces: HDR, as float16), largest
    first: with ``mips``, each face 2x2 box-filtered in linear light (sRGB decoded, averaged,
    encoded; alpha as data) while its size stays even."""
    if faces[0].dtype.kind == "f":
        lin = []
        for f in faces:
            a = np.ones(f.shape[:2] + (4,), np.float64)
            a[..., : f.shape[2]] = f[..., :4]
            lin.append(a)
        levels = [[x.astype(np.float16) for x in lin]]
        while mips and lin[0].shape[0] % 2 == 0 and lin[0].shape[0] > 1:
            n = lin[0].shape[0] // 2
            lin = [f.reshape(n, 2, n, 2, 4).mean(axis=(1, 3)) for f in lin]
            levels.append([x.astype(np.float16) for x in lin])
        return levels
    levels = [cube_rgba(faces)]
    if not mips:
        return levels
    lin = [np.concatenate([srgb_to_linear(f[..., :3] / 255.0), f[..., 3:] / 255.0], axis=2) for f in levels[0]]
    while lin[0].shape[0] % 2 == 0 and lin[0].shape[0] > 1:
        n = lin[0].shape[0] // 2
        lin = [f.reshape(n, 2, n, 2, 4).mean(axis=(1, 3)) for f in lin]
        levels.append(
            [np.concatenate([linear_to_srgb_u8(f[..., :3]), np.clip(np.floor(f[..., 3:] * 255 + 0.5), 0, 255).astype(np.uint8)], axis=2) for f in lin]
        )
    return levels


def encode_ktx2_cube(faces: list[np.ndarray], writer: str, *, mips: bool = False, compress: tuple[str, ...] = ()) -> bytes:
    """A KTX 2.0 cube map (faceCount 6, pixelDepth 0) of six square RGB(A) uint8 sRGB faces in
    the +X -X +Y -Y +Z -Z order, as VK_FORMAT_R8G8B8A8_SRGB or (``compress`` bc7)
    VK_FORMAT_BC7_SRGB_BLOCK, or of float faces (an HDR render) as R16G16B16A16_SFLOAT, linear;
    with ``mips`` its mip chain, Zstd-supercompressed with zstd."""
    size = faces[0].shape[0]
    levels = cube_mips(faces, mips)
    zstd = "zstd" in compress
    if levels[0][0].dtype == np.float16:
        data = [b"".join(f.tobytes() for f in lv) for lv in levels]
        return _ktx2(97, 2, (size, size, 0), 6, data, 8, _dfd(4, 16, True), "rd", writer, zstd)
    if block_codec(compress) == "bc7":
        data = [b"".join(encode_blocks(f, "bc7") for f in lv) for lv in levels]
        return _ktx2(146, 1, (size, size, 0), 6, data, 16, _dfd_blocks("bc7", True), "rd", writer, zstd)
    data = [b"".join(f.tobytes() for f in lv) for lv in levels]
    return _ktx2(43, 1, (size, size, 0), 6, data, 4, _dfd(4, 8, False, srgb=True), "rd", writer, zstd)


def encode_dds_cube(faces: list[np.ndarray], *, mips: bool = False, compress: tuple[str, ...] = ()) -> bytes:
    """A DDS cube map (DDSCAPS2_CUBEMAP with all six faces, the DX10 header's TEXTURECUBE flag)
    of six RGB(A) uint8 sRGB faces, DXGI_FORMAT_R8G8B8A8_UNORM_SRGB or (bc7) BC7_UNORM_SRGB, or
    of float faces (HDR) as R16G16B16A16_FLOAT; face by face, each face's levels largest first."""
    size = faces[0].shape[0]
    levels = cube_mips(faces, mips)
    bc7 = block_codec(compress) == "bc7"
    if levels[0][0].dtype == np.float16:
        images = [[lv[f].tobytes() for lv in levels] for f in range(6)]
        pitch, dxgi = size * 8, 10
    elif bc7:
        images = [[encode_blocks(lv[f], "bc7") for lv in levels] for f in range(6)]
        pitch, dxgi = max(1, -(-size // 4)) * max(1, -(-size // 4)) * 16, 99
    else:
        images = [[lv[f].tobytes() for lv in levels] for f in range(6)]
        pitch, dxgi = size * 4, 29
    mipped = len(levels) > 1
    flags = (
        0x1 | 0x2 | 0x4 | 0x1000 | (0x80000 if bc7 else 0x8) | (0x20000 if mipped else 0)
    )  # CAPS HEIGHT WIDTH PIXELFORMAT LINEARSIZE|PITCH [MIPMAPCOUNT]
    # CUBEMAP and its six faces; TEXTURE2D, RESOURCE_MISC_TEXTURECUBE
    return _dds(flags, size, 0, pitch, len(levels), 0x200 | 0xFC00, 3, 0x4, dxgi, [b"".join(face) for face in images])


# ---------------------------------------------------------------- DDS
def encode_dds(levels: list[np.ndarray], fmt: str, compress: tuple[str, ...] = ()) -> bytes:
    """DDS_HEADER + DDS_HEADER_DXT10 for a 3D texture, largest level first; with a block codec
    in ``compress``, each z-slice as 4x4 blocks (pitchOrLinearSize: one top-level slice's bytes,
    as DirectXTex writes it)."""
    _, dxgi, _, _ = FORMAT_CODES[fmt]
    n = levels[0].shape[0]
    texel = levels[0].dtype.itemsize * levels[0].shape[-1]
    mipped = len(levels) > 1
    codec = block_codec(compress)
    if codec:
        size, _, (dxgi, _), _, _ = BLOCK_CODECS[codec]
        data = [block_level(lv, codec) for lv in levels]
        blocks = -(-n // 4)
        flags = 0x1 | 0x2 | 0x4 | 0x80000 | 0x1000 | 0x800000 | (0x20000 if mipped else 0)  # ... LINEARSIZE ... DEPTH
        return _dds(flags, n, n, blocks * blocks * size, len(levels), 0x200000, 4, 0, dxgi, data)  # VOLUME, TEXTURE3D
    flags = 0x1 | 0x2 | 0x4 | 0x8 | 0x1000 | 0x800000 | (0x20000 if mipped else 0)  # CAPS HEIGHT WIDTH PITCH PIXELFORMAT DEPTH [MIPMAPCOUNT]
    return _dds(flags, n, n, n * texel, len(levels), 0x200000, 4, 0, dxgi, [level.tobytes() for level in levels])  # VOLUME, TEXTURE3D


def _dds(flags: int, size: int, depth: int, pitch: int, count: int, caps2: int, dimension: int, misc: int, dxgi: int, data: list[bytes]) -> bytes:
    """DDS_HEADER (square ``size``, ``count`` levels) + DDS_HEADER_DXT10 (``dimension``,
    ``misc`` flags, one array element) + ``data``, largest level first."""
    caps = 0x1000 | 0x8 | (0x400000 if count > 1 else 0)  # TEXTURE, COMPLEX (volumes and cube maps), [MIPMAP]
    pixel_format = struct.pack("<8I", 32, 0x4, int.from_bytes(b"DX10", "little"), 0, 0, 0, 0, 0)
    header = struct.pack("<7I", 124, flags, size, size, pitch, depth, count) + b"\0" * 44 + pixel_format
    header += struct.pack("<5I", caps, caps2, 0, 0, 0)
    assert len(header) == 124
    dx10 = struct.pack("<5I", dxgi, dimension, misc, 1, 0)
    return b"DDS " + header + dx10 + b"".join(data)


# ---------------------------------------------------------------- atlas and raw
def atlas_grid(n: int) -> tuple[int, int]:
    """(columns, rows) with columns x rows exactly ``n``: the factor pair closest to square, the
    wider side across (128 -> 16 x 8, 32 -> 8 x 4, 36 -> 6 x 6; a prime is one strip). Unity
    (columns x rows), Godot (horizontal x vertical) and Unreal (from the tile size) all take the
    depth to be the grid's cell count, so a grid with empty cells adds black slices and breaks
    tiling in z."""
    rows = math.isqrt(n)
    while n % rows:
        rows -= 1
    return n // rows, rows


def atlas_image(data: np.ndarray, fmt: str) -> np.ndarray:
    """All z-slices in a columns x rows grid, row-major from the top-left (slice z at row
    z // columns, column z % columns): 8-bit grey or RGBA for the unorm formats, 16-bit grey or
    RGBA for the float ones."""
    arr = data if data.ndim == 4 else data[..., None]
    n, chans = arr.shape[0], arr.shape[-1]
    columns, rows = atlas_grid(n)
    f = to_float(arr)
    sixteen = FORMAT_CODES[fmt][3]
    if sixteen:
        px = np.clip(np.floor(f * 65535.0 + 0.5), 0, 65535).astype(np.uint16)
    else:
        px = np.clip(np.floor(f * 255.0 + 0.5), 0, 255).astype(np.uint8)
    if chans > 1:  # RGBA (unused channels 0, alpha 1 where the volume has fewer than four)
        full = np.zeros(arr.shape[:3] + (4,), px.dtype)
        full[..., 3] = np.iinfo(px.dtype).max
        full[..., :chans] = px
        px = full
    out = np.zeros((rows * n, columns * n) + px.shape[3:] if chans > 1 else (rows * n, columns * n), px.dtype)
    for z in range(n):
        r, c = divmod(z, columns)
        out[r * n : (r + 1) * n, c * n : (c + 1) * n] = px[z] if chans > 1 else px[z, :, :, 0]
    return out


def atlas_values(data: np.ndarray) -> np.ndarray:
    """The slice grid as float values [rows * n, columns * n(, channels)] (for EXR)."""
    arr = to_float(data if data.ndim == 4 else data[..., None])
    n, chans = arr.shape[0], arr.shape[-1]
    columns, rows = atlas_grid(n)
    out = np.zeros((rows * n, columns * n, chans), np.float32)
    for z in range(n):
        r, c = divmod(z, columns)
        out[r * n : (r + 1) * n, c * n : (c + 1) * n] = arr[z]
    return out[..., 0] if chans == 1 else out


def sidecar(params, means, kind: str, extra: dict | None = None) -> dict:
    n = params.size
    columns, rows = atlas_grid(n)
    info = {
        "generator": "vkclouds",
        "container": kind,
        "size": [n, n, n],
        "cells": list(params.cells),
        "seed": params.seed,
        "supersample": params.supersample,
        "mapping": params.mapping,
        "invert": params.invert,
        "format": params.stored,
        "channel_means": [float(m) for m in means],
        "tiling": f"tiles every {n} voxels on every axis ({', '.join(map(str, params.cells))} cells per channel)",
        "layout": "[z][y][x][channel], x fastest",
    }
    if kind == "atlas":
        info["grid"] = {"columns": columns, "rows": rows, "tile": [n, n]}
        info["slice_order"] = "row-major from the top-left: slice z at row z // columns, column z % columns"
    info.update(extra or {})
    return info


def import_settings(n: int, ext: str = ".png", bits: int = 8) -> list[str]:
    """The import options that matter, per engine: the atlas is data (linear, uncompressed or
    single-channel BC4, alpha not premultiplied or derived), at full size."""
    columns, rows = atlas_grid(n)
    width = columns * n
    unity_max = 1 << max(width - 1, 1).bit_length()
    lines = [
        f"Unity: Texture Shape 3D, Columns {columns}, Rows {rows}; sRGB (Color Texture) off, "
        f"Alpha Source None (Input Texture Alpha for RGBA), Alpha Is Transparency off, Max Size {unity_max} or more, "
        "Compression None (or BC4 for one channel), Generate Mip Maps off, Wrap Mode Repeat",
        f"Unreal: Volume Texture from the atlas, Tile Size X {n}, Tile Size Y {n}; sRGB off, "
        "Compression Settings Grayscale or Uncompressed (or Alpha for one channel as BC4), Mip Gen Settings NoMipmaps, Never Stream",
        f"Godot: import as Texture3D, Slices Horizontal {columns}, Vertical {rows}; Compress Mode Lossless, Mipmaps off, "
        "Detect 3D off, Normal Map Disabled, Fix Alpha Border off",
    ]
    if ext == ".png" and bits == 16:
        lines.append("Godot reads 16-bit PNGs as 8 bits: write the atlas as .exr for Godot (its EXR import keeps half floats)")
    return lines


def check_target(path: str, mips: bool, compress: tuple[str, ...] = (), fmt: str | None = None) -> str:
    """The container of ``path`` (its extension), or OutputError before any GPU work."""
    check_writable(path)  # a folder, a device node, a missing folder: said first
    ext = Path(path).suffix.lower()
    if ext not in NOISE_CONTAINERS:
        got = f"'{ext}' is not a container vkclouds writes" if ext else "the name has no extension to tell the container"
        raise OutputError(f"cannot write a noise volume to {path}: {got}; use {', '.join(NOISE_CONTAINERS)}")
    if mips and ext not in WITH_LEVELS:
        raise OutputError(f"cannot write mips to {path}: {ext} holds one level; use .ktx2 or .dds for a mip chain")
    check_writable(path, "noise")
    check_compress(path, ext, compress, fmt)
    if ext in (".png", ".exr", ".raw"):
        check_writable(sidecar_path(path))
    if ext == ".vdb":
        openvdb_python()  # OpenVDB is there, before any GPU work
    return ext


def sidecar_path(path: str) -> str:
    """An atlas's or raw volume's sidecar: the container's own name plus .json (w.png.json,
    w.raw.json), so one export never overwrites another's."""
    return str(path) + ".json"


def write_volume(
    path: str,
    data: np.ndarray,
    params,
    means,
    *,
    mips: bool = False,
    as_float: bool = False,
    compress: tuple[str, ...] = (),
    voxel: float | None = None,
) -> list[str]:
    """Write the volume to ``path`` in the container its extension names; returns what was
    written (and lines to print: the engines' import settings for an atlas). ``voxel``: a .vdb's
    voxel size (default 1 / size: the tile one unit across)."""
    with atomic_group():  # the container and its sidecar land together or not at all
        if Path(path).suffix.lower() == ".vdb":
            check_target(path, mips, compress, params.stored)
            return write_noise_vdb(path, data, params, means, voxel)
        return _write_volume(path, data, params, means, mips=mips, as_float=as_float, compress=compress)


VDB_CHANNEL_NAMES = ("density", "octave_1", "octave_2", "octave_3")  # a .vdb's grid a channel


def write_noise_vdb(path: str, data: np.ndarray, params, means, voxel: float | None = None) -> list[str]:
    """The noise volume as OpenVDB float grids (vkclouds/vdb.py): ``density`` (the first channel)
    and, for octaves, ``octave_1`` .. ``octave_3``, each of ``voxel`` metres (default 1 / size),
    the first voxel's centre at half a voxel from the origin, so the tile spans [0, size x voxel]
    on every axis. The values are the stored ones as floats (0..1); zeros are left inactive (the
    background, 0)."""
    n = params.size
    v = 1.0 / n if voxel is None else float(voxel)
    values = to_float(data)
    info = sidecar(params, means, "vdb")
    info.pop("layout")
    grids = [
        Grid(
            VDB_CHANNEL_NAMES[c],
            np.ascontiguousarray(values[..., c].transpose(2, 1, 0)),  # [z, y, x] -> OpenVDB's [i, j, k]
            v,
            (0.5 * v,) * 3,
            fog=False,
            meta={"cells": int(params.cells[c]), "channel_mean": float(means[c])},
        )
        for c in range(params.channels)
    ]
    write_vdb(path, grids, {k: val for k, val in info.items() if k != "channel_means"})
    return [f"{len(grids)} grid(s) ({', '.join(g.name for g in grids)}), voxel {v:g} m, tiles every {n * v:g} m"]


def _write_volume(path: str, data: np.ndarray, params, means, *, mips: bool, as_float: bool, compress: tuple[str, ...]) -> list[str]:
    ext = check_target(path, mips, compress, params.stored)
    fmt = params.stored
    if ext == ".npy":
        out = to_float(data) if as_float else data
        write_npy(path, out[..., 0] if params.channels == 1 else out)
        return []
    if as_float:
        raise OutputError(f"cannot write {path}: --float applies to .npy; pick --format r32f or rgba32f for float texels")
    if ext == ".ktx2":
        levels = mip_chain(data, fmt, mips)
        write_bytes(path, encode_ktx2(levels, fmt, f"vkclouds {__version__}", compress))
        return [f"{len(levels)} level(s)" + (f", {'+'.join(compress)}" if compress else "")]
    if ext == ".dds":
        levels = mip_chain(data, fmt, mips)
        write_bytes(path, encode_dds(levels, fmt, compress))
        return [f"{len(levels)} level(s)" + (f", {'+'.join(compress)}" if compress else "")]
    side = sidecar_path(path)
    if ext == ".exr":  # the atlas as half floats, one channel per volume channel
        write_exr(path, atlas_values(data))
        info = sidecar(params, means, "atlas", {"bits": 16, "sample": "half float"})
        write_bytes(side, (json.dumps(info, indent=1) + "\n").encode())
        return [f"sidecar {side}", *import_settings(params.size, ext, 16)]
    if ext == ".png":
        img = atlas_image(data, fmt)
        write_image(path, img)
        bits = 16 if img.dtype == np.uint16 else 8
        info = sidecar(params, means, "atlas", {"bits": bits})
        write_bytes(side, (json.dumps(info, indent=1) + "\n").encode())
        return [f"sidecar {side}", *import_settings(params.size, ext, bits)]
    write_bytes(path, texels(data, fmt).tobytes())
    extra = {"channels": FORMATS[fmt][0], "bytes_per_channel": FORMAT_CODES[fmt][2] // 8, "byte_order": "little-endian"}
    write_bytes(side, (json.dumps(sidecar(params, means, "raw", extra), indent=1) + "\n").encode())
    return [f"sidecar {side}"]
