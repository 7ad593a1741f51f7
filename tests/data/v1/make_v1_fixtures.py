"""Write the version-1 sidecar fixtures with prt 0.1.0 (the code before sidecar version 2)."""
import numpy as np
from pathlib import Path
from prt_cli import formats, transport
from prt_cli.meshio import load_mesh
out = Path("tests/data/v1")
# a tetrahedron-ish open mesh: a quad floor and a wall, 6 vertices
obj = """# tiny fixture mesh for the version-1 sidecar tests
v 0 0 0
v 1 0 0
v 1 0 1
v 0 0 1
v 0 1 0
v 1 1 0
vn 0 1 0
vn 0 1 0
vn 0 1 0
vn 0 1 0
vn 0 0 1
vn 0 0 1
f 1//1 4//4 3//3
f 1//1 3//3 2//2
f 1//5 2//6 6//6
f 1//5 6//6 5//5
"""
(out / "tiny.obj").write_text(obj)
m = load_mesh(out / "tiny.obj", albedo=(0.8, 0.5, 0.2))
r = transport.bake(m, "unshadowed", 2)
meta = dict(r.meta); meta = {k: v for k, v in meta.items() if not k.endswith("_seconds") and k != "threads"}
meta["source"] = "tiny.obj"
formats.save_transport(out / "tiny.unshadowed.prt.npz", r.transport, meta)
r = transport.bake(m, "interreflected", 2, samples=16, bounces=1, seed=3)
meta = {k: v for k, v in r.meta.items() if not k.endswith("_seconds") and k != "threads"}
meta["source"] = "tiny.obj"
assert r.transport.ndim == 3, r.transport.shape
formats.save_transport(out / "tiny.interreflected.prt.npz", r.transport, meta)
c = np.zeros((4, 3)); c[0] = np.sqrt(4*np.pi) * np.array([1.0, 0.9, 0.8]); c[2] = [0.5, 0.4, 0.3]
formats.save_lighting(out / "light.npz", c, {"source": "synthetic", "layout": "latlong"})
