"""An independent reference for images under a whole environment map: brute-force Monte Carlo
of the direct light with Embree and numpy, none of prt's projection, transport or shading.

    L_o(x) = ρ(x)/π ∫ L(ω) V(x, ω) max(0, n·ω) dω

at the primary hit x of every pixel centre, with L the map as a piecewise-constant function
on its lat-long pixels (each pixel's radiance over its exact patch of the sphere). Directions
are drawn by importance: a pixel with probability q_p ∝ Y_p Ω_p (its luminance × solid angle;
the m samples of a point stratified over that distribution), then uniformly over the pixel's
patch (cos θ uniform over its row's band, φ over its column), so the estimator
L_p Ω_p V cos / q_p is bounded (every sample's weight ≤ the map's energy × its colour ratio)
and a sun of a few pixels gets its share of the samples. Shadow rays start ε = 1e-5 of the
scene's diagonal off the surface along the geometric normal.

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
    f = np.asarray(mesh.faces)[hits.prim[hit]]
    w = np.stack([1 - hits.u[hit] - hits.v[hit], hits.u[hit], hits.v[hit]], 1).astype(float)
    v = np.asarray(mesh.vertices, float)
    p = np.einsum("hk,hkc->hc", w, v[f])
    n = np.einsum("hk,hkc->hc", w, np.asarray(mesh.normals, float)[f])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    albedo = np.einsum("hk,hkc->hc", w, np.asarray(mesh.vertex_albedo, float)[f])
    g = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    g *= np.sign(np.sum(g * n, axis=1))[:, None]
    return hit, p, n, g, albedo


def reference_image(mesh, latlong: np.ndarray, camera, width: int, height: int,
                    samples: int = 256, seed: int = 0):
    """(image (H, W, 3) float64 linear, coverage (H, W) bool) of ``mesh`` (vertex albedo)
    under the lat-long map ``latlong`` (h, w, 3) seen by ``camera``, ``samples`` stratified
    importance samples per pixel centre."""
    from prt_cli.raycast import RayCaster

    caster = RayCaster(mesh.vertices, mesh.faces)
    try:
        hit, p, n, g, albedo = primary_hits(caster, mesh, camera, width, height)
        img = np.asarray(latlong, float)
        h, w = img.shape[:2]
        rows = np.arange(h)
        omega = np.repeat((2 * math.pi / w) * (np.cos(math.pi * rows / h)
                                               - np.cos(math.pi * (rows + 1) / h)), w)
        radiance = img.reshape(-1, 3)
        q = (radiance @ LUMA) * omega
        q /= q.sum()
        cdf = np.cumsum(q)
        rng = np.random.default_rng(seed)
        v = np.asarray(mesh.vertices, float)
        eps = 1e-5 * np.linalg.norm(v.max(0) - v.min(0))
        origins = p + eps * g
        total = np.zeros((hit.size, 3))
        for s in range(samples):
            pix = np.searchsorted(cdf, (s + rng.random(hit.size)) / samples * cdf[-1])
            pix = np.minimum(pix, w * h - 1)
            j, i = pix // w, pix % w
            c0, c1 = np.cos(math.pi * j / h), np.cos(math.pi * (j + 1) / h)
            ct = c0 + (c1 - c0) * rng.random(hit.size)
            phi = 2 * math.pi * (i + rng.random(hit.size)) / w
            st = np.sqrt(np.maximum(0.0, 1 - ct * ct))
            d = np.stack([np.sin(phi) * st, ct, -np.cos(phi) * st], axis=1)
            cos = np.sum(d * n, axis=1)
            up = cos > 0
            seen = np.zeros(hit.size, bool)
            seen[up] = ~caster.occluded(origins[up], d[up])
            total += (seen * cos * omega[pix] / q[pix])[:, None] * radiance[pix]
    finally:
        caster.close()
    out = np.zeros((height * width, 3))
    out[hit] = total / samples * albedo / math.pi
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
