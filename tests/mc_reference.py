"""An independent reference for images under a whole environment map: brute-force Monte Carlo
with Embree and numpy, none of prt's projection, transport or shading.

    L_o(x) = ρ(x)/π ∫ L(ω) V(x, ω) max(0, n·ω) dω          (direct light, D(x))

at the primary hit x of every pixel centre, with L the map as a piecewise-constant function
on its lat-long pixels (each pixel's radiance over its exact patch of the sphere). Directions
are drawn by importance: a pixel with probability q_p ∝ Y_p Ω_p (its luminance × solid angle;
the m samples of a point stratified over that distribution), then uniformly over the pixel's
patch (cos θ uniform over its row's band, φ over its column), so the estimator
L_p Ω_p V cos / q_p is bounded (every sample's weight ≤ the map's energy × its colour ratio)
and a sun of a few pixels gets its share of the samples. Shadow rays start ε = 1e-5 of the
scene's diagonal off the surface along the geometric normal.

With ``bounces`` = b > 0 it is a path tracer: from x a cosine-weighted direction finds the
next surface y₁ (whose exit radiance it then needs), and so on, b times:
L_o(x) = D(x) + ρ(x) [D(y₁) + ρ(y₁) [D(y₂) + …]] — the cosine density cancels the ρ/π · cos
of the diffuse reflection. A ray that leaves the scene adds nothing (the map's light is all in
the D terms, by importance sampling) and one that reaches the back of a triangle adds nothing
either (prt's bake gathers only from front faces).

Used by tests/test_lights_accuracy.py and docs/make_lights_figure.py.
"""

from __future__ import annotations

import math

import numpy as np

LUMA = np.array([0.2126, 0.7152, 0.0722])


def primary_hits(caster, mesh, camera, width: int, height: int):
    """Pixel-centre hits: (pixel indices, positions, shading normals, geometric normals,
    albedo), all float64, from Embree's closest hits and the barycentrics."""
    px = np.tile(np.arange(width) + 0.5, height)
    py = np.repeat(np.arange(height) + 0.5, width)
    dirs = camera.ray_dirs(width, height, px, py)
    hits = caster.intersect(np.broadcast_to(camera.origin, dirs.shape), dirs)
    hit = np.flatnonzero(hits.prim >= 0)
    return (hit, *_surface(mesh, hits.prim[hit], hits.u[hit], hits.v[hit]))


class _MapSampler:
    """Importance sampling of a lat-long map by luminance × solid angle (see the module)."""

    def __init__(self, latlong: np.ndarray):
        img = np.asarray(latlong, float)
        self.h, self.w = img.shape[:2]
        rows = np.arange(self.h)
        self.omega = np.repeat((2 * math.pi / self.w) * (np.cos(math.pi * rows / self.h)
                                                         - np.cos(math.pi * (rows + 1) / self.h)),
                               self.w)
        self.radiance = img.reshape(-1, 3)
        q = (self.radiance @ LUMA) * self.omega
        self.q = q / q.sum()
        self.cdf = np.cumsum(self.q)

    def sample(self, u: np.ndarray, rng):
        """Directions (N, 3) and weights L_p Ω_p / q_p (N, 3) for stratified u ∈ [0, 1)."""
        h, w = self.h, self.w
        pix = np.minimum(np.searchsorted(self.cdf, u * self.cdf[-1]), w * h - 1)
        j, i = pix // w, pix % w
        c0, c1 = np.cos(math.pi * j / h), np.cos(math.pi * (j + 1) / h)
        ct = c0 + (c1 - c0) * rng.random(u.size)
        phi = 2 * math.pi * (i + rng.random(u.size)) / w
        st = np.sqrt(np.maximum(0.0, 1 - ct * ct))
        d = np.stack([np.sin(phi) * st, ct, -np.cos(phi) * st], axis=1)
        return d, self.radiance[pix] * (self.omega[pix] / self.q[pix])[:, None]


def _surface(mesh, prim, u, v):
    """Positions, shading normals, geometric normals (turned to the shading side), albedo."""
    f = np.asarray(mesh.faces)[prim]
    w = np.stack([1 - u - v, u, v], 1).astype(float)
    verts = np.asarray(mesh.vertices, float)
    p = np.einsum("hk,hkc->hc", w, verts[f])
    n = np.einsum("hk,hkc->hc", w, np.asarray(mesh.normals, float)[f])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    albedo = np.einsum("hk,hkc->hc", w, np.asarray(mesh.vertex_albedo, float)[f])
    g = np.cross(verts[f[:, 1]] - verts[f[:, 0]], verts[f[:, 2]] - verts[f[:, 0]])
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    g_oriented = g * np.sign(np.sum(g * n, axis=1))[:, None]
    return p, n, g_oriented, albedo


def _direct(caster, sampler, p, n, g, albedo, samples, eps, rng):
    """D = ρ/π ∫ L V max(0, n·ω) dω at points (N, 3), ``samples`` stratified map samples each."""
    total = np.zeros((p.shape[0], 3))
    origins = p + eps * g
    for s in range(samples):
        d, weight = sampler.sample((s + rng.random(p.shape[0])) / samples, rng)
        cos = np.sum(d * n, axis=1)
        up = cos > 0
        seen = np.zeros(p.shape[0], bool)
        if up.any():
            seen[up] = ~caster.occluded(origins[up], d[up])
        total += (seen * cos)[:, None] * weight
    return total / samples * albedo / math.pi


def _cosine_directions(n, rng):
    """One cosine-weighted direction about each unit normal (N, 3) (Malley's method)."""
    u0, u1 = rng.random(n.shape[0]), rng.random(n.shape[0])
    r, phi = np.sqrt(u0), 2 * math.pi * u1
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t = np.cross(n, helper)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(n, t)
    return ((r * np.cos(phi))[:, None] * t + (r * np.sin(phi))[:, None] * b
            + np.sqrt(np.maximum(0.0, 1 - u0))[:, None] * n)


def reference_image(mesh, latlong: np.ndarray, camera, width: int, height: int,
                    samples: int = 256, seed: int = 0, bounces: int = 0, paths: int = 64,
                    bounce_samples: int = 4):
    """(image (H, W, 3) float64 linear, coverage (H, W) bool) of ``mesh`` (vertex albedo)
    under the lat-long map ``latlong`` (h, w, 3) seen by ``camera``: ``samples`` stratified
    importance samples of the direct light per pixel centre, plus ``bounces`` bounces of
    ``paths`` paths per pixel with ``bounce_samples`` map samples at each bounce."""
    from prt_cli.raycast import RayCaster

    caster = RayCaster(mesh.vertices, mesh.faces)
    try:
        hit, p, n, g, albedo = primary_hits(caster, mesh, camera, width, height)
        sampler = _MapSampler(latlong)
        rng = np.random.default_rng(seed)
        v = np.asarray(mesh.vertices, float)
        eps = 1e-5 * np.linalg.norm(v.max(0) - v.min(0))
        total = _direct(caster, sampler, p, n, g, albedo, samples, eps, rng)
        for _ in range(paths if bounces else 0):
            throughput = np.broadcast_to(albedo, p.shape).copy()
            where = np.arange(p.shape[0])
            pp, nn, gg = p, n, g
            for _ in range(bounces):
                d = _cosine_directions(nn, rng)
                found = caster.intersect(pp + eps * gg, d)
                ok = found.prim >= 0
                if not ok.any():
                    break
                q, qn, qg, qa = _surface(mesh, found.prim[ok], found.u[ok], found.v[ok])
                front = np.sum(qg * d[ok], axis=1) < 0        # the ray meets the lit side
                keep = np.flatnonzero(ok)[front]
                q, qn, qg, qa = q[front], qn[front], qg[front], qa[front]
                where, throughput = where[keep], throughput[keep]
                total[where] += throughput * _direct(caster, sampler, q, qn, qg, qa,
                                                     bounce_samples, eps, rng) / paths
                throughput = throughput * qa
                pp, nn, gg = q, qn, qg
    finally:
        caster.close()
    out = np.zeros((height * width, 3))
    out[hit] = total
    cover = np.zeros(height * width, bool)
    cover[hit] = True
    return out.reshape(height, width, 3), cover.reshape(height, width)


def block_means(img: np.ndarray, k: int = 4) -> np.ndarray:
    h, w = img.shape[:2]
    return img[:h // k * k, :w // k * k].reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3))


def block_relative_rmse(img, ref, cover, k: int = 4) -> float:
    """RMS of the differences of the k×k-block means over the RMS of the reference's block
    means, over the blocks wholly covered by the mesh (all three channels)."""
    full = block_means(np.asarray(cover, float)[..., None], k)[..., 0] == 1
    a, b = block_means(np.asarray(img, float), k)[full], block_means(np.asarray(ref, float), k)[full]
    return math.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2))


def blob_on_plane(subdivisions: int = 4, plane_n: int = 64):
    """The accuracy scene: a bumpy blob (prt_cli.scenes.blob, scaled 0.8) hovering 0.5 above a
    6×6 ground plane, albedo 0.8; and the camera that sees both."""
    from prt_cli import render, scenes

    v, f, n = scenes.blob(subdivisions)
    blob = (v * 0.8 + [0.0, 1.3, 0.0], f, n)
    mesh = scenes.to_mesh(*scenes.merge(blob, scenes.plane_part(plane_n, 6.0, 0.0)), albedo=0.8)
    camera = render.look_at((0.0, 2.6, 6.0), (0.0, 0.9, 0.0), fov=45.0)
    return mesh, camera


def stratified_direct_image(mesh, latlong: np.ndarray, camera, width: int, height: int,
                            n_side: int = 32, seed: int = 0):
    """(image (H, W, 3) float64, coverage (H, W) bool): the direct light D(x) at the pixel-centre
    hits under the lat-long map ``latlong`` (h, w, 3), for *smooth* maps in enclosed scenes.

    Where most of the hemisphere is blocked (inside a room or a box) importance sampling by
    the map's luminance wastes most samples on walls, and the reference's noise hides what a
    test must see. Here each point draws n_side² cosine-weighted directions from a jittered
    n_side × n_side grid of the unit square (Malley's method, the grid turned by a random angle
    per point), so the estimator is ρ · mean_s L(ω_s) V(ω_s): the cosine density cancels the
    cos/π, and stratifying the visibility's edge makes the error fall faster than 1/√N. L is
    the map's pixel containing ω (piecewise constant, as :func:`reference_image` reads it).
    Shadow rays start ε = 1e-5 of the scene's diagonal off the surface along the geometric
    normal, as in :func:`reference_image`.
    """
    from prt_cli.raycast import RayCaster

    img = np.asarray(latlong, float)
    mh, mw = img.shape[:2]
    caster = RayCaster(mesh.vertices, mesh.faces)
    try:
        hit, p, n, g, albedo = primary_hits(caster, mesh, camera, width, height)
        rng = np.random.default_rng(seed)
        v = np.asarray(mesh.vertices, float)
        eps = 1e-5 * np.linalg.norm(v.max(0) - v.min(0))
        helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        t = np.cross(n, helper)
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        b = np.cross(n, t)
        turn = 2 * math.pi * rng.random(p.shape[0])
        total = np.zeros((p.shape[0], 3))
        origins = p + eps * g
        k = n_side
        for cell in range(k * k):
            u0 = ((cell % k) + rng.random(p.shape[0])) / k
            u1 = ((cell // k) + rng.random(p.shape[0])) / k
            r, phi = np.sqrt(u0), 2 * math.pi * u1 + turn
            d = ((r * np.cos(phi))[:, None] * t + (r * np.sin(phi))[:, None] * b
                 + np.sqrt(np.maximum(0.0, 1 - u0))[:, None] * n)
            up = np.sum(d * g, axis=1) > 0          # below the flat triangle: blocked
            seen = np.zeros(p.shape[0], bool)
            if up.any():
                seen[up] = ~caster.occluded(origins[up], d[up])
            theta = np.arccos(np.clip(d[:, 1], -1.0, 1.0))
            phi_map = np.mod(np.arctan2(d[:, 0], -d[:, 2]), 2 * math.pi)
            i = np.minimum((phi_map / (2 * math.pi) * mw).astype(int), mw - 1)
            j = np.minimum((theta / math.pi * mh).astype(int), mh - 1)
            total += seen[:, None] * img[j, i]
        total *= albedo / (k * k)
    finally:
        caster.close()
    out = np.zeros((height * width, 3))
    out[hit] = total
    cover = np.zeros(height * width, bool)
    cover[hit] = True
    return out.reshape(height, width, 3), cover.reshape(height, width)
