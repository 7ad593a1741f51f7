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
either — a back is black, one-sided — unless ``two_sided``, when a back is a surface of its
own (its normals turned over), seen or reached by a bounce alike (:func:`reference_image`).

Inside a room lit through a window nearly every map sample would hit a wall: a
:class:`Portal` (the window) adds as many samples towards uniform points of it, combined with
the map's by multiple importance sampling. A :class:`CapLight` (a sun alone, sampled over its
cap) can stand in for the map. :func:`sunlit_room` builds such a room.

Used by tests/test_lights_accuracy.py, tests/test_lights_interreflection.py,
tests/test_sunlit_room.py, docs/make_lights_figure.py and docs/make_room_table.py.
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

    def lookup(self, d: np.ndarray):
        """Radiance (N, 3) and this sampler's density in solid angle (N,) of directions d."""
        j = np.minimum((np.arccos(np.clip(d[:, 1], -1, 1)) / math.pi * self.h).astype(int),
                       self.h - 1)
        phi = np.mod(np.arctan2(d[:, 0], -d[:, 2]), 2 * math.pi)
        i = np.minimum((phi / (2 * math.pi) * self.w).astype(int), self.w - 1)
        pix = j * self.w + i
        return self.radiance[pix], self.q[pix] / self.omega[pix]


class CapLight:
    """A distant light, a uniform cap of solid angle Ω about the unit ``direction`` with
    radiance L (RGB): the reference's other source besides a map (:func:`reference_image`),
    sampled uniformly over the cap (1 − cos θ uniform in [0, Ω/2π], φ uniform), density 1/Ω."""

    def __init__(self, direction, radiance, solid_angle: float):
        d = np.asarray(direction, float)
        self.d = d / np.linalg.norm(d)
        self.radiance = np.asarray(radiance, float)
        self.omega = float(solid_angle)
        self.cos_max = 1.0 - self.omega / (2 * math.pi)
        helper = [1.0, 0, 0] if abs(self.d[0]) < 0.9 else [0, 1.0, 0]
        self.t = np.cross(self.d, helper)
        self.t /= np.linalg.norm(self.t)
        self.b = np.cross(self.d, self.t)

    def sample(self, u: np.ndarray, rng):
        """Directions (N, 3) and weights L Ω (N, 3) for u ∈ [0, 1) (stratified by the caller)."""
        one_minus = u * (1.0 - self.cos_max)
        sin_t = np.sqrt(np.maximum(one_minus * (2.0 - one_minus), 0.0))
        phi = 2 * math.pi * rng.random(u.size)
        d = ((sin_t * np.cos(phi))[:, None] * self.t + (sin_t * np.sin(phi))[:, None] * self.b
             + (1.0 - one_minus)[:, None] * self.d)
        return d, np.broadcast_to(self.radiance * self.omega, d.shape)

    def lookup(self, d: np.ndarray):
        """Radiance (N, 3) and the density (N,) of directions d: L and 1/Ω inside the cap."""
        inside = d @ self.d >= self.cos_max
        return inside[:, None] * self.radiance, inside / self.omega


class Portal:
    """A rectangle corner + s·e1 + t·e2 (e1 ⊥ e2) through which all of the map's light reaches
    the scene (a skylight): directions towards uniform points of it, for a reference whose
    map sampler alone would send nearly every sample into the walls."""

    def __init__(self, corner, e1, e2):
        self.corner, self.e1, self.e2 = (np.asarray(a, float) for a in (corner, e1, e2))
        assert abs(self.e1 @ self.e2) < 1e-12
        n = np.cross(self.e1, self.e2)
        self.area = float(np.linalg.norm(n))
        self.normal = n / self.area

    def sample(self, p: np.ndarray, rng):
        """Directions (N, 3) from points p (N, 3) towards uniform points of the rectangle, and
        their density in solid angle (N,): r² / (A |cos θ_portal|)."""
        y = (self.corner + rng.random((len(p), 1)) * self.e1
             + rng.random((len(p), 1)) * self.e2)
        d = y - p
        r = np.linalg.norm(d, axis=1)
        d /= np.maximum(r, 1e-300)[:, None]
        cos = np.abs(d @ self.normal)
        return d, np.where(cos > 0, r * r / (self.area * np.maximum(cos, 1e-300)), 0.0)

    def pdf(self, p: np.ndarray, d: np.ndarray) -> np.ndarray:
        """The density :meth:`sample` gives direction d (N, 3) from p (N, 3): 0 off the portal."""
        along = d @ self.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((self.corner - p) @ self.normal) / along
            y = p + t[:, None] * d - self.corner
            s = y @ self.e1 / (self.e1 @ self.e1)
            u = y @ self.e2 / (self.e2 @ self.e2)
            inside = (t > 0) & (s >= 0) & (s <= 1) & (u >= 0) & (u <= 1)
            return np.where(inside, t * t / (self.area * np.abs(along)), 0.0)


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


def _direct(caster, sampler, p, n, g, albedo, samples, eps, rng, portal=None):
    """D = ρ/π ∫ L V max(0, n·ω) dω at points (N, 3), ``samples`` stratified map samples each;
    with a :class:`Portal`, as many samples towards it too, the two combined by multiple
    importance sampling (the balance heuristic: every sample of either kind weighs
    f / (p_map + p_portal), which stays unbiased wherever the map sampler alone reaches)."""
    total = np.zeros((p.shape[0], 3))
    origins = p + eps * g

    def seen(d):
        cos = np.sum(d * n, axis=1)
        up = cos > 0
        vis = np.zeros(p.shape[0], bool)
        if up.any():
            vis[up] = ~caster.occluded(origins[up], d[up])
        return vis * cos

    for s in range(samples):
        d, weight = sampler.sample((s + rng.random(p.shape[0])) / samples, rng)
        if portal is None:
            total += seen(d)[:, None] * weight
            continue
        radiance, p_map = sampler.lookup(d)
        total += (seen(d) / (p_map + portal.pdf(p, d)))[:, None] * radiance
        d, p_portal = portal.sample(p, rng)
        radiance, p_map = sampler.lookup(d)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(p_portal > 0, seen(d) / (p_map + p_portal), 0.0)
        total += w[:, None] * radiance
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
                    bounce_samples: int = 4, portal: Portal | None = None,
                    two_sided: bool = False):
    """(image (H, W, 3) float64 linear, coverage (H, W) bool) of ``mesh`` (vertex albedo)
    under the lat-long map ``latlong`` (h, w, 3) — or a :class:`CapLight` — seen by
    ``camera``: ``samples`` stratified
    importance samples of the direct light per pixel centre, plus ``bounces`` bounces of
    ``paths`` paths per pixel with ``bounce_samples`` map samples at each bounce; with a
    ``portal`` (:class:`Portal`) as many samples again towards it (:func:`_direct`).

    Fronts and backs: a hit's front is the side its flat normal points to once turned to the
    side of its interpolated normal. Seen (or reached by a bounce) from behind, a surface is
    black and reflects nothing — one-sided, as pbrt and Mitsuba shade a diffuse surface —
    unless ``two_sided``: then its back is a surface of its own, both normals turned over."""
    from prt_cli.raycast import RayCaster

    caster = RayCaster(mesh.vertices, mesh.faces)
    try:
        hit, p, n, g, albedo = primary_hits(caster, mesh, camera, width, height)
        behind = np.sum(g * (p - camera.origin), axis=1) > 0     # the camera sees the back
        if two_sided:
            n[behind] *= -1
            g[behind] *= -1
        else:
            albedo = albedo.copy()
            albedo[behind] = 0.0                                  # black, and no bounce
        sampler = latlong if isinstance(latlong, CapLight) else _MapSampler(latlong)
        rng = np.random.default_rng(seed)
        v = np.asarray(mesh.vertices, float)
        eps = 1e-5 * np.linalg.norm(v.max(0) - v.min(0))
        total = _direct(caster, sampler, p, n, g, albedo, samples, eps, rng, portal)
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
                front = np.sum(qg * d[ok], axis=1) < 0        # the ray meets the front
                if two_sided:
                    qn[~front] *= -1
                    qg[~front] *= -1
                    front[:] = True
                keep = np.flatnonzero(ok)[front]
                q, qn, qg, qa = q[front], qn[front], qg[front], qa[front]
                where, throughput = where[keep], throughput[keep]
                total[where] += throughput * _direct(caster, sampler, q, qn, qg, qa,
                                                     bounce_samples, eps, rng, portal) / paths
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


def quad_grid(corner, e1, e2, s_lines, t_lines, keep=None):
    """A parallelogram corner + s·e1 + t·e2 cut along the grid lines s_lines × t_lines (each
    increasing from 0 to 1) into cells of two triangles, counter-clockwise about e1 × e2 (its
    normal): (vertices, faces, normals). keep : optional function of the cells' centres
    (C, 3) → (C,) bool, the cells to keep (a window is the cells left out)."""
    corner, e1, e2 = (np.asarray(a, float) for a in (corner, e1, e2))
    s_lines, t_lines = np.asarray(s_lines, float), np.asarray(t_lines, float)
    n1, n2 = len(s_lines) - 1, len(t_lines) - 1
    s, t = np.meshgrid(s_lines, t_lines, indexing="ij")
    v = corner + s.reshape(-1, 1) * e1 + t.reshape(-1, 1) * e2
    i, j = np.meshgrid(np.arange(n1), np.arange(n2), indexing="ij")
    a = (i * (n2 + 1) + j).reshape(-1)
    b, c, d = a + (n2 + 1), a + (n2 + 2), a + 1
    cells = np.ones(n1 * n2, bool)
    if keep is not None:
        sc, tc = np.meshgrid(0.5 * (s_lines[1:] + s_lines[:-1]),
                             0.5 * (t_lines[1:] + t_lines[:-1]), indexing="ij")
        cells = keep(corner + sc.reshape(-1, 1) * e1 + tc.reshape(-1, 1) * e2)
    f = np.concatenate([np.stack([a, b, c], 1)[cells], np.stack([a, c, d], 1)[cells]])
    n = np.cross(e1, e2)
    return v, f, np.tile(n / np.linalg.norm(n), (len(v), 1))


def inset_lines(n: int, inset: float) -> np.ndarray:
    """Grid lines 0, k/n, 1 with one more line ``inset`` inside each end."""
    return np.concatenate([[0.0, inset], np.arange(1, n) / n, [1.0 - inset, 1.0]])


def sunlit_room(n: int = 24, albedo: float = 0.7):
    """A closed 4 × 2.5 × 4 room lit through a 3 × 1.5 window in its +z wall, a block on its
    floor, walls facing inwards; a camera inside, and the window as a :class:`Portal`.
    sky.hdr's sun (elevation 48°, azimuth −34°) falls through the window onto the floor and
    the block's lower front, so much of what the camera sees is lit by the sun's bounce
    light. n : cells along a 4 m side (the window's edges and the block's outline are on the
    floor's and the wall's grid lines for n = 24k).

    The walls meet along hard creases, each with its own vertices and its exact normal. A
    vertex on a crease lies on the other wall's plane, so its rays, starting there, slip
    through that wall and see the sky outside; each wall therefore has one more grid line
    0.05 mm inside its edges, which confines that leak to a strip no pixel of a test sees.
    """
    from prt_cli import render, scenes

    size, height = 4.0, 2.5
    lo = -size / 2
    rows = int(round(n * height / size))
    x, y, z = np.eye(3)
    across, up = inset_lines(n, 5e-5 / size), inset_lines(rows, 5e-5 / height)

    def no_window(c):   # x ∈ [−1.5, 0.5], y ∈ [0.5, 2] of the +z wall
        return ~((np.abs(c[:, 0] + 0.5) < 1.0) & (np.abs(c[:, 1] - 1.25) < 0.75))

    parts = [
        quad_grid([lo, 0, lo], size * z, size * x, across, across),             # floor, +y
        quad_grid([lo, height, lo], size * x, size * z, across, across),        # ceiling, −y
        quad_grid([lo, 0, lo], size * x, height * y, across, up),               # z = −2, +z
        quad_grid([lo, 0, -lo], height * y, size * x, up, across, no_window),   # z = +2, −z
        quad_grid([lo, 0, lo], height * y, size * z, up, across),               # x = −2, +x
        quad_grid([-lo, 0, lo], size * z, height * y, across, up),              # x = +2, −x
    ]
    # A convex block, its faces' own vertices: it stands 1 cm above the floor (its lowest
    # vertices' rays would start on the floor's plane and slip under it), its outline on
    # the floor's grid lines (the floor's vertices under it, in its shadow, would darken the
    # floor's triangles that reach out beyond it).
    b0, b1, bh = np.array([-11 / 6, 0.01, -0.5]), np.array([-7 / 6, 0.01, 1 / 3]), 0.9
    w, k = b1 - b0, np.linspace(0, 1, max(2, n // 2 + 1))
    parts += [
        quad_grid(b0 + bh * y, w[2] * z, w[0] * x, k, k),                       # top, +y
        quad_grid(b0, bh * y, w[0] * x, k, k),                                  # −z side
        quad_grid([b0[0], b0[1], b1[2]], w[0] * x, bh * y, k, k),               # +z side
        quad_grid(b0, w[2] * z, bh * y, k, k),                                  # −x side
        quad_grid([b1[0], b0[1], b0[2]], bh * y, w[2] * z, k, k),               # +x side
    ]
    mesh = scenes.to_mesh(*scenes.merge(*parts), albedo=albedo)
    camera = render.look_at((1.8, 2.1, 1.4), (-0.8, 0.2, -0.8), fov=80.0)
    return mesh, camera, Portal([-1.5, 0.5, -lo], 2.0 * x, 1.5 * y)


def thin_wall(n: int = 24):
    """A thin wall — one sheet, its front facing −z — standing across a 6 × 6 ground, and a
    camera on its +z side, where sky.hdr's sun (azimuth −34°, from +z) lights the wall's back
    and the ground before it: what that ground gets from the wall is the back's light. n :
    cells along the ground's 6 m.

    No vertex sits on a plane its rays would slip through: the ground is two parts that end
    1 mm either side of the wall, the wall reaches 2 cm below them (closing the gap) and has a
    grid line 1 mm above the ground (its triangles below it are hidden under the ground)."""
    from prt_cli import render, scenes

    x, y, z = np.eye(3)
    across, half = np.linspace(0, 1, n + 1), np.linspace(0, 1, n // 2 + 1)
    parts = [quad_grid([-3.0, 0, 0.001], 2.999 * z, 6.0 * x, half, across),     # z > 0, +y
             quad_grid([-3.0, 0, -3.0], 2.999 * z, 6.0 * x, half, across)]      # z < 0, +y
    rows = n // 4
    up = np.concatenate([[0.0], (0.021 + 1.499 * np.linspace(0, 1, rows + 1)) / 1.52])
    parts.append(quad_grid([-1.5, -0.02, 0.0], 1.52 * y, 3.0 * x, up,
                           np.linspace(0, 1, n // 2 + 1)))                      # wall, −z
    mesh = scenes.to_mesh(*scenes.merge(*parts), albedo=0.7)
    camera = render.look_at((1.5, 1.6, 3.4), (-0.2, 0.5, 0.0), fov=50.0)
    return mesh, camera
