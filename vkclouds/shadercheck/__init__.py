"""`vkclouds check-shaders`: a client of the engine's GPU layer, in a subpackage of its own.

- check.py: discovery, the config (check-shaders.toml) and variants, the cache, parallel
  compiling and spirv-val, stage linking, the device checks (vkclouds/gpu/check.py);
- tools.py: bounded glslangValidator / spirv-val runs, stages, #include scanning, diagnostics;
- report.py: the output formats (text, json, github, sarif, junit; SARIF is an extra).
"""
