"""``vkclouds preview FILE...``: a page that shows vkclouds' exports in three.js (cube maps,
panoramas, baked glTF, noise volumes), served on this machine and opened in the browser
(vkclouds/web/preview.html, preview.js).

The page imports three.js THREE_VERSION from a CDN, or with ``three`` (--three DIR) from a local
copy of the npm package (offline use; the tests serve the one npm installs). Each file is loaded
as a three.js user would load it; where three.js's own loaders cannot take a file as vkclouds
writes it, the page (and the export, on stderr) says which file to give three.js instead:

- an uncompressed or half-float KTX2 cube map: KTX2Loader (r188) makes a 2D texture of its first
  face. The page reads the six faces itself; three.js takes the BC7 one (--compress bc7, a
  CompressedCubeTexture), six images (-o sky_{face}.png, CubeTextureLoader) or a panorama;
- a BC4 or BC7 KTX2 volume: KTX2Loader refuses compressed 3D textures ("Unsupported
  pixelDepth"). It takes the volume without --compress (or with zstd alone) as a Data3DTexture;
  preview refuses a compressed one with that line.
"""

from __future__ import annotations

import http.server
import json
import mimetypes
import struct
import threading
import webbrowser
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from urllib.parse import quote, unquote, urlsplit

from PIL import Image, UnidentifiedImageError

from vkclouds.errors import ConfigError
from vkclouds.scene.camera import CUBE_FACES

THREE_VERSION = "0.188.0"
THREE_CDN = f"https://cdn.jsdelivr.net/npm/three@{THREE_VERSION}/"

KTX2_MAGIC = b"\xabKTX 20\xbb\r\n\x1a\n"
KTX2_UNCOMPRESSED_CUBE = (
    "three.js's KTX2Loader reads an uncompressed KTX2 cube map as a 2D texture of its first face: this page reads the six "
    "faces itself; give three.js the BC7 one (--compress bc7: a CompressedCubeTexture), six images (-o sky_{face}.png: "
    "CubeTextureLoader) or a panorama (.png, .hdr, .exr)"
)
KTX2_COMPRESSED_VOLUME = (
    "three.js's KTX2Loader refuses compressed 3D textures ('Unsupported pixelDepth'): give three.js the volume written "
    "without --compress (or with --compress zstd alone), a Data3DTexture"
)
BLOCK_FORMATS = {139: "BC4", 140: "BC4", 145: "BC7", 146: "BC7"}  # VkFormat: BC4 unorm/snorm, BC7 unorm/srgb
PICTURES = (".png", ".jpg", ".jpeg", ".webp")


@dataclass
class Item:
    """One thing the page shows: its kind (panorama, faces, ktx2-cube, volume, gltf), the files
    it is served from and the notes the page prints beside it."""

    name: str
    kind: str
    paths: list
    notes: list = field(default_factory=list)


def _ktx2(path: Path) -> dict:
    with open(path, "rb") as f:
        head = f.read(48)  # (the header alone: a volume or cube map may be hundreds of MB)
    if len(head) < 48 or head[:12] != KTX2_MAGIC:
        raise ConfigError(f"cannot preview {path}: not a KTX 2.0 file")
    vk_format, _type, _w, _h, depth, _layers, faces, _levels, scheme = struct.unpack_from("<9I", head, 12)
    return {"vkFormat": vk_format, "depth": depth, "faces": faces, "scheme": scheme}


def _picture_size(path: Path) -> tuple[int, int]:
    ext = path.suffix.lower()
    if ext == ".hdr":
        with open(path, "rb") as f:
            for _ in range(64):
                line = f.readline()
                if line.startswith((b"-Y", b"+Y")):
                    parts = line.split()
                    return int(parts[3]), int(parts[1])
        raise ConfigError(f"cannot preview {path}: not a Radiance .hdr picture (no size line)")
    if ext == ".exr":
        import OpenEXR

        try:
            with OpenEXR.File(str(path), header_only=True) as f:
                (x0, y0), (x1, y1) = f.header()["dataWindow"]
        except Exception as exc:  # noqa: BLE001 - OpenEXR's own errors: one line
            raise ConfigError(f"cannot preview {path}: not an OpenEXR picture ({exc})") from None
        return int(x1 - x0 + 1), int(y1 - y0 + 1)
    try:
        with Image.open(path) as im:
            return im.size
    except (UnidentifiedImageError, OSError) as exc:
        raise ConfigError(f"cannot preview {path}: not a picture Pillow reads ({exc})") from None


def classify(name: str) -> Item:
    """What ``name`` is to the page, or a one-line ConfigError: a file it cannot show says why
    and what to give instead."""
    if "{face}" in name:
        paths = [Path(name.replace("{face}", f)) for f, *_ in CUBE_FACES]
        missing = [str(p) for p in paths if not p.is_file()]
        if missing:
            raise ConfigError(f"cannot preview {name}: the cube map's faces {', '.join(missing)} are not there")
        return Item(name, "faces", paths)
    path = Path(name)
    if not path.is_file():
        raise ConfigError(f"cannot preview {name}: no such file")
    ext = path.suffix.lower()
    if ext in (".glb", ".gltf"):
        return Item(path.name, "gltf", [path])
    if ext in PICTURES + (".hdr", ".exr"):
        w, h = _picture_size(path)
        if w != 2 * h:
            raise ConfigError(
                f"cannot preview {name}: a {w} x {h} picture is not an equirectangular panorama (2:1); give a panorama, "
                "a cube map's six faces as sky_{face}.png, a .ktx2 cube map or volume, or a .glb"
            )
        return Item(path.name, "panorama", [path])
    if ext == ".ktx2":
        h = _ktx2(path)
        if h["faces"] == 6:
            if h["vkFormat"] in BLOCK_FORMATS:  # BC7: three.js's own KTX2Loader
                return Item(path.name, "ktx2-cube", [path])
            if h["scheme"] != 0:
                raise ConfigError(f"cannot preview {name}: {KTX2_UNCOMPRESSED_CUBE}; the page reads the faces only without zstd")
            return Item(path.name, "ktx2-cube", [path], [KTX2_UNCOMPRESSED_CUBE])
        if h["depth"] > 0:
            if h["vkFormat"] in BLOCK_FORMATS:
                raise ConfigError(f"cannot preview {name}: {KTX2_COMPRESSED_VOLUME}")
            return Item(path.name, "volume", [path])
        raise ConfigError(f"cannot preview {name}: a 2D KTX2 texture is neither a cube map nor a volume")
    if ext == ".dds":
        raise ConfigError(f"cannot preview {name}: three.js's DDSLoader reads DXT1 to DXT5, not the DX10 header vkclouds writes; preview the .ktx2")
    raise ConfigError(f"cannot preview {name}: '{ext or name}' is not a file the page shows (panoramas, cube maps, .ktx2, .glb, .gltf)")


def _page(items: list[Item], three_base: str) -> bytes:
    files = []
    for i, it in enumerate(items):
        urls = [f"/f/{i}/{k}/{quote(p.name)}" for k, p in enumerate(it.paths)]
        entry = {"name": it.name, "kind": it.kind, "url": urls[0], "notes": it.notes}
        if it.kind == "faces":
            entry["faces"] = urls
        files.append(entry)
    text = resources.files("vkclouds.web").joinpath("preview.html").read_text()
    text = text.replace("@THREE@", three_base).replace("@REVISION@", THREE_VERSION.split(".")[1])
    return text.replace("@FILES@", json.dumps(files).replace("</", "<\\/")).encode()


class PreviewServer:
    """The page and ``items`` over HTTP on 127.0.0.1:``port`` (0: any free port), three.js from
    ``three`` (a folder holding the npm package's build/ and examples/) or the CDN."""

    def __init__(self, items: list[Item], three: str | None = None, port: int = 0):
        self.items = items
        self.three = Path(three).resolve() if three else None
        if self.three is not None and not (self.three / "build" / "three.module.js").is_file():
            raise ConfigError(f"--three {three}: no build/three.module.js there (give the folder of the npm package three)")
        page = _page(items, "/three/" if self.three else THREE_CDN)
        script = resources.files("vkclouds.web").joinpath("preview.js").read_bytes()
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args):  # quiet: the page's requests are not the user's output
                pass

            def do_GET(self):  # noqa: N802 - http.server's name
                path = unquote(urlsplit(self.path).path)
                if path in ("/", "/index.html"):
                    return self._send(page, "text/html; charset=utf-8")
                if path == "/preview.js":
                    return self._send(script, "text/javascript")
                if path.startswith("/f/"):
                    parts = path.split("/")
                    try:
                        file = server.items[int(parts[2])].paths[int(parts[3])]
                    except (ValueError, IndexError):
                        return self.send_error(404)
                    return self._send(file.read_bytes(), mimetypes.guess_type(file.name)[0] or "application/octet-stream")
                if path.startswith("/three/") and server.three is not None:
                    file = (server.three / path[len("/three/") :]).resolve()
                    if server.three in file.parents and file.is_file():
                        kind = "text/javascript" if file.suffix == ".js" else mimetypes.guess_type(file.name)[0] or "application/octet-stream"
                        return self._send(file.read_bytes(), kind)
                return self.send_error(404)

            def _send(self, body: bytes, kind: str):
                self.send_response(200)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

        try:
            self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", port), Handler)
        except OSError as exc:
            raise ConfigError(f"cannot serve the preview on port {port}: {exc.strerror or exc}") from None
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/"
        self.thread = None

    def start(self) -> PreviewServer:
        self.thread = threading.Thread(target=self.httpd.serve_forever, name="vkclouds preview", daemon=True)
        self.thread.start()
        return self

    def close(self) -> None:
        if self.thread is not None:
            self.httpd.shutdown()
            self.thread.join()
        self.httpd.server_close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()


def preview(names: list[str], *, three: str | None = None, port: int = 0, browser: bool = True, say=print) -> None:
    """Serve ``names`` until interrupted (Ctrl-C), opening the page in the browser."""
    items = [classify(n) for n in names]
    with PreviewServer(items, three, port) as server:
        say(f"serving {len(items)} file(s) in three.js r{THREE_VERSION.split('.')[1]} at {server.url} (Ctrl-C to stop)")
        for it in items:
            for n in it.notes:
                say(f"  {it.name}: {n}")
        if browser:
            webbrowser.open(server.url)
        try:
            server.thread.join()
        except KeyboardInterrupt:
            pass
