"""Shadow rays of split-off lights on a coarse mesh: no shadow-terminator steps.

A coarse sphere has nothing to shadow it, yet from a point of a flat triangle the neighbouring
triangles rise above the point's own plane: a ray towards a light low over the *shading*
horizon hits them, and the light's term goes dark in triangle-shaped steps before the smooth
terminator (most visible in a glossy highlight, which has no cosine to hide it). The rays start
from the hit lifted onto the smooth surface of the vertex normals (render.lights.terminator_safe,
Hanika 2021), so a convex mesh is never shadowed by itself where the shading normal sees the
light.
"""

from __future__ import annotations

import math

import numpy as np

from prt_cli import scenes
from prt_cli.lights import Lights, solid_angle
from prt_cli.raycast import RayCaster
from prt_cli.render import lights as render_lights
from prt_cli.render.lights import DirectLights, cap_irradiance, terminator_safe
from prt_cli.render.shading import Hits
from prt_cli.render.surface import resolve_surface

#: float32 rays and weights against the float64 closed form of the cap's irradiance.
CLOSED_FORM_RTOL = 1e-5
#: Points whose shading normal sees the whole cap by at least this cosine: fully lit on a
#: convex mesh. An icosphere of subdivision 1 has faces ~40° across, so without the lift such
#: points are shadowed by their neighbours up to cos ≈ 0.3.
LIT_COS = 0.1


def coarse_sphere_hits(n=20000, seed=0):
    v, f, normals = scenes.icosphere(1)
    mesh = scenes.to_mesh(v, f, normals, albedo=1.0)
    surface = resolve_surface(mesh, "vertex")
    rng = np.random.default_rng(seed)
    prim = rng.integers(0, len(f), n).astype(np.int32)
    u, w = rng.random(n), rng.random(n)
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    hits = Hits(surface, prim, u.astype(np.float32), w.astype(np.float32), np.zeros(3),
                lambda: np.ones((n, 3), np.float32))
    return mesh, surface, hits


def light_on_sphere(surface, hits):
    d = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    alpha = math.radians(2.0)
    lights = Lights([d], [[10.0, 10.0, 10.0]], [float(solid_angle(alpha))])
    frame = DirectLights(surface, 16).frame(lights)
    rays = frame.shadow_rays(hits)
    with RayCaster(surface.vertices, surface.faces) as caster:
        occluded = caster.occluded(*rays)
    got = frame.shade(hits, occluded)[0]
    cos = hits.normals.astype(np.float64) @ d
    want = 10.0 / math.pi * cap_irradiance(cos, alpha)
    return got, want, cos > LIT_COS


def test_lifted_origins_are_on_the_smooth_side_and_flat_parts_stay():
    _, surface, hits = coarse_sphere_hits()
    p = hits.positions
    lifted = terminator_safe(hits)
    r0, r1 = np.linalg.norm(p, axis=1), np.linalg.norm(lifted, axis=1)
    assert np.all(r1 >= r0 - 1e-12) and np.mean(r1 - r0) > 0.01    # outwards, by a real amount
    # a convex combination of the projections onto the corners' tangent planes: never further
    # than the furthest of those planes
    corners = surface.faces[hits.prim]
    depth = np.stack([np.einsum("hc,hc->h", surface.vertices[corners[:, k]] - p,
                                surface.normals[corners[:, k]]) for k in range(3)], 1)
    assert np.all(np.linalg.norm(lifted - p, axis=1) <= depth.max(axis=1) + 1e-9)
    v, f, n = scenes.plane_part(5, 2.0, 0.0)
    plane = resolve_surface(scenes.to_mesh(v, f, n), "vertex")
    h = Hits(plane, np.arange(len(f), dtype=np.int32), np.full(len(f), 0.3, np.float32),
             np.full(len(f), 0.2, np.float32), np.zeros(3), lambda: None)
    np.testing.assert_array_equal(terminator_safe(h), h.positions)


def test_a_convex_coarse_mesh_is_never_shadowed_where_its_shading_normal_sees_the_light(
        monkeypatch):
    _, surface, hits = coarse_sphere_hits()
    got, want, lit = light_on_sphere(surface, hits)
    assert lit.sum() > 5000
    np.testing.assert_allclose(got[lit], want[lit], rtol=CLOSED_FORM_RTOL)
    # It can fail: from the flat triangles' own points the neighbours shadow the terminator.
    monkeypatch.setattr(render_lights, "terminator_safe", lambda hits: hits.positions)
    _, surface, hits = coarse_sphere_hits()
    got, want, lit = light_on_sphere(surface, hits)
    dark = got[lit] < (1 - 1e-3) * want[lit]
    assert dark.mean() > 0.01
