"""SPIR-V loading from the packaged spirv/ folder, and shader modules.

The package never runs glslang: SPIR-V is a build artefact compiled by tools/compile_shaders.py
and shipped inside the wheel (vkclouds/_spirv) or, in a source checkout, read from ../spirv.
"""

from __future__ import annotations

import os
from pathlib import Path

from vkclouds.errors import ShaderError
from vkclouds.gpu._vk import GpuObject, call, vk

SPIRV_MAGIC = 0x07230203


def spirv_dir() -> Path:
    """Where the SPIR-V lives: $VKCLOUDS_SPIRV_DIR, the wheel's package data, or the checkout's spirv/."""
    env = os.environ.get("VKCLOUDS_SPIRV_DIR")
    if env:
        return Path(env)
    here = Path(__file__).resolve().parent.parent
    packaged = here / "_spirv"
    if packaged.is_dir() and any(packaged.glob("*.spv")):
        return packaged
    return here.parent / "spirv"


def load_spirv(name: str, directory: Path | None = None) -> bytes:
    """Bytes of ``spirv/NAME.spv`` (e.g. ``noise.comp``), checked to be a SPIR-V module."""
    path = (directory or spirv_dir()) / f"{name}.spv"
    try:
        code = path.read_bytes()
    except FileNotFoundError:
        raise ShaderError(f"{path} not found: run tools/compile_shaders.py (or reinstall vkclouds)") from None
    check_spirv(code, str(path))
    return code


def check_spirv(code: bytes, label: str) -> None:
    if len(code) < 20 or len(code) % 4 or int.from_bytes(code[:4], "little") != SPIRV_MAGIC:
        raise ShaderError(f"{label} is not a SPIR-V module (bad magic or length {len(code)})")


class ShaderModule(GpuObject):
    """A VkShaderModule; the driver may reject SPIR-V that compiled, so the error names the file."""

    def __init__(self, ctx, code: bytes, label: str):
        check_spirv(code, label)
        super().__init__(ctx, label)
        self._code = code  # the create info points into this buffer
        info = vk.VkShaderModuleCreateInfo(codeSize=len(code), pCode=code)
        dev = ctx.device
        self.handle = self.own(
            "VkShaderModule",
            call(vk.vkCreateShaderModule, dev, info, None, what=f"creating the shader module {label}"),
            lambda h: vk.vkDestroyShaderModule(dev, h, None),
        )
