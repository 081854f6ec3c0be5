"""The cloud renderer and the one draw path (clouds.py).

The package is also the Python API's ``vkclouds.render(width=..., time=...)`` (vkclouds/api.py):
Python sets a package attribute to its subpackage on import, so a plain function of that name
would be replaced; instead calling the package renders a frame, and ``vkclouds.render.clouds``
stays the module.
"""

import sys
import types


class _CallableModule(types.ModuleType):
    def __call__(self, *args, **kwargs):
        from vkclouds.api import render

        return render(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
