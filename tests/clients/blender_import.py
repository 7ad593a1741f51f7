"""Import a glTF binary with Blender's own importer (bpy, headless) and write what Blender made
of it as JSON: per mesh the vertex positions (in glTF's frame), the COLOR_0 colour
attribute (Blender names it "Color", 8-bit, per face corner: listed per vertex, sRGB-encoded
as Blender stores it), the ``_PRT*`` attributes Blender kept, its UV maps and materials; the
images it loaded, and the lights.

usage: python blender_import.py FILE.glb OUT.json   (the test-only Blender environment's python;
the importer prints its log on stdout, so the result goes to a file)

Blender's frame is +z up: its importer turns glTF (x, y, z) into Blender (x, −z, y); this
script turns positions and light directions back, so the test compares them in glTF's frame.
"""

import json
import sys

import bpy


def main(path, result):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    out = {"meshes": [], "lights": [], "version": bpy.app.version_string}
    for obj in bpy.context.scene.objects:
        if obj.type == "MESH":
            me = obj.data
            world = obj.matrix_world
            pos = []
            for v in me.vertices:
                p = world @ v.co
                pos.append([p.x, p.z, -p.y])                # Blender → glTF frame
            attrs = {}
            for a in me.attributes:
                attrs[a.name] = {"domain": a.domain, "data_type": a.data_type}
            colors = None
            names = [c.name for c in me.color_attributes]
            if "Color" in names:                             # what the importer names COLOR_0
                ca = me.color_attributes["Color"]
                if ca.domain == "POINT":
                    colors = [list(d.color_srgb)[:3] for d in ca.data]
                else:                                        # per corner: gather to vertices
                    colors = [[] for _ in me.vertices]
                    for loop in me.loops:
                        colors[loop.vertex_index].append(list(ca.data[loop.index].color_srgb)[:3])
            custom = {}
            for a in me.attributes:
                if a.name.upper().startswith("_PRT") and a.domain == "POINT":
                    if a.data_type in ("FLOAT_COLOR", "BYTE_COLOR"):
                        vals = [list(d.color) for d in a.data]
                    elif a.data_type in ("FLOAT_VECTOR", "FLOAT2"):
                        vals = [list(d.vector) for d in a.data]
                    else:
                        vals = [[d.value] for d in a.data]
                    custom[a.name] = vals
            out["meshes"].append({"name": obj.name, "positions": pos, "colors": colors,
                                  "color_attributes": names, "attributes": attrs,
                                  "custom": custom, "n_loops": len(me.loops),
                                  "uv_layers": [uv.name for uv in me.uv_layers],
                                  "materials": [m.name for m in me.materials if m]})
        elif obj.type == "LIGHT":
            d = obj.matrix_world.to_quaternion() @ __import__("mathutils").Vector((0, 0, -1))
            out["lights"].append({"type": obj.data.type, "direction": [d.x, d.z, -d.y],
                                  "color": list(obj.data.color), "energy": obj.data.energy})
    out["images"] = [{"name": img.name, "size": list(img.size)} for img in bpy.data.images]
    with open(result, "w", encoding="utf-8") as fh:
        json.dump(out, fh)


if __name__ == "__main__":
    main(sys.argv[-2], sys.argv[-1])
