"""The cloud renderer (clouds.py: the sea, objects, sky and background clouds, their pipelines and
per-frame resources) and the offscreen scene that draws it into a target (scene.py). The engine
layer: it imports vkclouds.gpu, vkclouds.scene and vkclouds.worley, never the API or the jobs."""
