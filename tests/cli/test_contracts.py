"""One declaration per host-GPU contract (vkclouds/scene/contracts.py): the generated includes
are what the declarations say, and the committed SPIR-V agrees with the numpy dtypes the host
fills: push-constant member offsets and sizes, specialisation-constant ids, descriptor layouts."""

from __future__ import annotations

import pytest

from vkclouds.errors import ShaderError
from vkclouds.gpu.pipelines import reflected_bindings


def test_conflicting_bindings_name_both_modules(tmp_path):
    """A binding one stage declares as a uniform buffer and another as a sampler: one error,
    both modules named, before any driver call."""
    import subprocess

    (tmp_path / "a.vert").write_text("#version 450\nlayout(set=0, binding=0) uniform U { vec4 v; } u;\nvoid main() { gl_Position = u.v; }\n")
    (tmp_path / "a.frag").write_text(
        "#version 450\nlayout(set=0, binding=0) uniform sampler2D t;\nlayout(location=0) out vec4 o;\nvoid main() { o = texture(t, vec2(0.5)); }\n"
    )
    code = {}
    for stage in ("vert", "frag"):
        out = tmp_path / f"a.{stage}.spv"
        subprocess.run(["glslangValidator", "-V", "-o", str(out), str(tmp_path / f"a.{stage}")], check=True, capture_output=True)
        code[f"a.{stage}"] = out.read_bytes()
    with pytest.raises(ShaderError, match="binding 0 is a uniform_buffer in a.vert but a sampled_image in a.frag"):
        reflected_bindings(code)
