# `vkclouds check-shaders` as a pre-commit hook (https://pre-commit.com). In your
# .pre-commit-config.yaml:
#
#   - repo: <this repository's URL>
#     rev: <a tag or commit>
#     hooks:
#       - id: check-shaders
#         args: [shaders/]          # the folders to check (default: the whole repository)
#
# It checks whole folders, not the staged files alone, so that a changed include re-checks the
# shaders that use it; the cache makes a run with nothing changed take well under a second.
# glslangValidator and spirv-val must be on PATH (Debian/Ubuntu: glslang-tools spirv-tools); with
# no Vulkan driver the device checks are skipped with a note.
- id: check-shaders
  name: check GLSL shaders (vkclouds check-shaders)
  entry: vkclouds check-shaders
  language: python
  pass_filenames: false
  args: ["."]
  files: '\.(vert|tesc|tese|geom|frag|comp|rgen|rint|rahit|rchit|rmiss|rcall|mesh|task|glsl|h|inc)$'
  require_serial: true
