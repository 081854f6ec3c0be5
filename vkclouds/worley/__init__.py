"""The tileable Worley noise volume: the numpy reference (reference.py), the GPU generator
(volume.py) and its on-disk cache (cache.py). The engine layer: it imports vkclouds.gpu, never the API or the jobs (``vkclouds.noise()`` is the API's
function, vkclouds/api.py). Its parameters are the config layer's (vkclouds/noise_params.py)."""
