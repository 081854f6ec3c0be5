"""The optional dependencies, each behind an extra of the package (pyproject.toml): a missing
one is a one-line ExtraMissing naming the extra to install, raised when the feature that needs it
is asked for (before any GPU work), never an ImportError traceback.

    pip install 'vkclouds[viewer]'   # glfw: `vkclouds view`
    pip install 'vkclouds[video]'    # imageio-ffmpeg: .mp4 / .webm / .mkv / .mov captures and encode
    pip install 'vkclouds[sarif]'    # sarif-om, jschema-to-python: check-shaders --format sarif
    pip install 'vkclouds[compress]' # etcpak, quicktex, zstandard: --compress bc4|bc7|zstd for KTX2 and DDS
    pip install 'vkclouds[ocio]'     # opencolorio: --view, OpenColorIO display transforms
    pip install 'vkclouds[all]'      # all of them
"""

from __future__ import annotations

import importlib

from vkclouds.errors import ExtraMissing

# module -> (its distribution on PyPI, the extra that installs it)
EXTRAS = {
    "glfw": ("glfw", "viewer"),
    "imageio_ffmpeg": ("imageio-ffmpeg", "video"),
    "sarif_om": ("sarif-om", "sarif"),
    "jschema_to_python": ("jschema-to-python", "sarif"),
    "etcpak": ("etcpak", "compress"),
    "quicktex": ("quicktex", "compress"),
    "zstandard": ("zstandard", "compress"),
    "PyOpenColorIO": ("opencolorio", "ocio"),
    "pygltflib": ("pygltflib", "bake"),
    "imgui_bundle": ("imgui-bundle", "ui"),
    "slangpy": ("slangpy", "slang"),  # (its compiler library is found, never imported: shadercheck/slang.py)
}


def need(module: str, purpose: str):
    """Import ``module`` (a key of EXTRAS, or a submodule of one) for ``purpose`` ("the viewer"),
    or raise ExtraMissing with the pip command that installs it."""
    top = module.split(".")[0]
    dist, extra = EXTRAS[top]
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if exc.name is not None and exc.name.split(".")[0] == top:
            raise ExtraMissing(f"{purpose} needs {dist}, which is not installed: pip install 'vkclouds[{extra}]'") from None
        broken = exc  # the package is there, but something it imports is not
    except Exception as exc:  # noqa: BLE001 - an installed package that fails its own import: any error
        broken = exc
    why = str(broken).splitlines()[0] if str(broken) else ""
    raise ExtraMissing(
        f"{purpose} needs {dist}, which is installed but cannot be imported ({type(broken).__name__}: {why}): "
        f"pip install --force-reinstall 'vkclouds[{extra}]'"
    ) from None
