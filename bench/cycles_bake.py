"""Blender Cycles baking a mesh's direct diffuse light into a given UV atlas (run with the
test-only Blender environment's python: .venv-blender/bin/python; bench/bench_texels_cycles.py
drives it).

usage: python cycles_bake.py SCENE.npz OUT.npz

SCENE.npz holds ``vertices`` (V, 3) and ``normals`` (V, 3) in prt's frame (+y up), ``faces``
(F, 3), ``atlas_uv`` (F, 3, 2) (v up, as Blender's UVs), ``size`` N, ``hdr`` (the lat-long
map's path), ``samples`` (the sample counts to bake with), ``threads`` and ``settings`` (a
JSON list of Cycles configurations, {name: {property: value}}: ``scene.cycles`` properties,
and ``world.*`` for the world's ``cycles`` ones). OUT.npz gets, per configuration and sample
count, the baked image ``{name}/image_{S}`` (N, N, 3) float32 with row 0 at the top (v = 1)
and the CPU seconds of the bake ``{name}/cpu_{S}`` (``time.process_time`` of this process:
every render thread; the bake operator's own scene sync and BVH build included).

Conventions (prt's, docs/conventions.md §1, §3, against Blender's): Blender is +z up, so prt's
(x, y, z) is Blender's (x, −z, y); Blender's equirectangular lookup puts the image centre
along +x where prt's looks along +z (Blender −y), so the world's vector is turned by +90°
about z before the lookup (a Mapping node), which makes every pixel of the map arrive from the
direction prt gives it. A DIFFUSE bake of the DIRECT pass without COLOR returns the direct
irradiance over π, E/π: the exit radiance of a white surface, which is what prt's lightmap
holds for a shadowed transport.
"""

import json
import math
import sys
import time

import bpy
import numpy as np


def main(scene_path, out_path):
    data = np.load(scene_path, allow_pickle=False)
    v, n, f = data["vertices"], data["normals"], data["faces"]
    cuv, size = data["atlas_uv"], int(data["size"])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    to_blender = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)     # (x, y, z) → (x, −z, y)
    me = bpy.data.meshes.new("prt")
    me.from_pydata((v @ to_blender.T).tolist(), [], f.tolist())
    me.update()
    layer = me.uv_layers.new(name="atlas")
    layer.data.foreach_set("uv", cuv.reshape(-1).astype(np.float32))
    me.polygons.foreach_set("use_smooth", [True] * len(f))
    me.normals_split_custom_set_from_vertices((n @ to_blender.T).tolist())
    obj = bpy.data.objects.new("prt", me)
    scene.collection.objects.link(obj)

    image = bpy.data.images.new("bake", size, size, float_buffer=True, alpha=False)
    mat = bpy.data.materials.new("white")
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    bsdf = nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    mat.node_tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    target = nodes.new("ShaderNodeTexImage")
    target.image = image
    nodes.active = target
    obj.data.materials.append(mat)

    world = bpy.data.worlds.new("map")
    scene.world = world
    world.use_nodes = True
    wn = world.node_tree.nodes
    wn.clear()
    coord = wn.new("ShaderNodeTexCoord")
    mapping = wn.new("ShaderNodeMapping")
    mapping.vector_type = "VECTOR"
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(90.0))
    env = wn.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(str(data["hdr"]))
    env.interpolation = "Closest"                  # the map's pixels as they are (prt's reading)
    bg = wn.new("ShaderNodeBackground")
    wout = wn.new("ShaderNodeOutputWorld")
    links = world.node_tree.links
    links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
    links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    links.new(env.outputs["Color"], bg.inputs["Color"])
    links.new(bg.outputs["Background"], wout.inputs["Surface"])

    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.render.threads_mode = "FIXED"
    scene.render.threads = int(data["threads"])
    bake = scene.render.bake
    bake.use_pass_direct, bake.use_pass_indirect, bake.use_pass_color = True, False, False
    bake.margin = 2
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)

    results = {}
    defaults = {k: getattr(scene.cycles, k) for k in dir(scene.cycles) if not k.startswith("_")}
    for name, config in json.loads(str(data["settings"])).items():
        for key, value in defaults.items():
            try:
                setattr(scene.cycles, key, value)
            except (AttributeError, TypeError):
                pass                                    # read-only properties
        for key, value in config.items():
            if key.startswith("world."):
                setattr(world.cycles, key[len("world."):], value)
            else:
                setattr(scene.cycles, key, value)
        for s in data["samples"].tolist():
            scene.cycles.samples = int(s)
            t = time.process_time()
            bpy.ops.object.bake(type="DIFFUSE")
            cpu = time.process_time() - t
            px = np.array(image.pixels[:], dtype=np.float32).reshape(size, size, 4)
            results[f"{name}/image_{s}"] = px[::-1, :, :3]       # Blender's row 0: the bottom
            results[f"{name}/cpu_{s}"] = np.float64(cpu)
    np.savez(out_path, **results)


if __name__ == "__main__":
    main(*sys.argv[-2:])
