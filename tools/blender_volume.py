"""Render a baked cloud volume with Blender's Cycles (the README's picture of `bake-volume`).

    vkclouds bake-volume --preset clearings -o region.vdb --region -150,-45,-150,150,12,150 --voxel 1 --up z
    vkclouds capture --preset clearings --panorama --convention three -o sky.exr --width 2048 --camera -140,60,-90
    blender -b --python tools/blender_volume.py -- region.vdb sky.exr out.png [samples]

The volume is a Principled Volume of the grid ``density``; the world is the panorama (Blender's
Environment Texture centres +x as --convention three does); a sun lamp lights from vkclouds'
default sun (elevation 30, azimuth -60). Blender's axes are vkclouds' (x, -z, y), as its glTF
importer turns a scene and as --up z writes the volume."""

import math
import sys

import bpy
from mathutils import Vector

vdb, sky, out, *rest = sys.argv[sys.argv.index("--") + 1 :]
samples = int(rest[0]) if rest else 64

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = samples
scene.cycles.use_denoising = False
scene.cycles.volume_step_rate = 2.0
scene.cycles.volume_bounces = 6  # clouds are white by their many scatterings (the default, 0, leaves them grey)
scene.cycles.max_bounces = 8
scene.render.resolution_x, scene.render.resolution_y = 640, 360
scene.view_settings.view_transform = "Standard"


def blender_axes(x, y, z):
    return Vector((x, -z, y))


bpy.ops.object.volume_import(filepath=vdb)
volume = [o for o in scene.objects if o.type == "VOLUME"][0]
material = bpy.data.materials.new("clouds")
material.use_nodes = True
nodes = material.node_tree.nodes
for node in [n for n in nodes if n.type != "OUTPUT_MATERIAL"]:
    nodes.remove(node)
vol = nodes.new("ShaderNodeVolumePrincipled")
vol.inputs["Density"].default_value = 1.0  # a metre of mean free path: the surface reads as the renderer's
vol.inputs["Anisotropy"].default_value = 0.4
output = [n for n in nodes if n.type == "OUTPUT_MATERIAL"][0]
material.node_tree.links.new(vol.outputs["Volume"], output.inputs["Volume"])
volume.data.materials.append(material)

world = bpy.data.worlds.new("sky")
scene.world = world
world.use_nodes = True
env = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
env.image = bpy.data.images.load(sky)
world.node_tree.links.new(env.outputs["Color"], world.node_tree.nodes["Background"].inputs["Color"])

el, az = math.radians(30.0), math.radians(-60.0)
towards_sun = blender_axes(math.sin(az) * math.cos(el), math.sin(el), -math.cos(az) * math.cos(el))
sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
sun.data.energy = 25.0
sun.data.angle = math.radians(1.0)
sun.rotation_euler = towards_sun.to_track_quat("Z", "Y").to_euler()  # a sun lamp shines down its -Z
scene.collection.objects.link(sun)

camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
# the sun behind, to the left: vkclouds capture --camera -140,60,-90 --look-at 30,-25,40 --fov 50 is the same view
eye, target = blender_axes(-140.0, 60.0, -90.0), blender_axes(30.0, -25.0, 40.0)
camera.location = eye
camera.rotation_euler = (target - eye).to_track_quat("-Z", "Y").to_euler()
camera.data.sensor_fit = "VERTICAL"
camera.data.angle_y = math.radians(50.0)
scene.collection.objects.link(camera)
scene.camera = camera
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
