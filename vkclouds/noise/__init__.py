"""The noise volume: parameters (params.py), the numpy reference (reference.py), the GPU
generator (volume.py) and its cache (cache.py).

The package is also the Python API's ``vkclouds.noise(size=..., cells=...)`` (vkclouds/api.py):
the name is both, so calling it returns a volume while ``vkclouds.noise.params`` stays the module.
"""

import sys
import types


class _CallableModule(types.ModuleType):
    def __call__(self, *args, **kwargs):
        from vkclouds.api import noise

        return noise(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
