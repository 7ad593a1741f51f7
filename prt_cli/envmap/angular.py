"""The angular map (Debevec's light probe, conventions §3): directions, the used disc, exact
solid angles, lookup and its quadrature.

With a = 2(i+½)/W − 1 to the right, b = 1 − 2(j+½)/H upwards, r = √(a² + b²) ≤ 1 and θ = πr,
a pixel looks along ω = (−(a/r) sin θ, (b/r) sin θ, cos θ): the centre along +z, the rim
along −z. The image is square.

Patches are pixel squares clipped to the disc r ≤ 1 (exact sub-quadrature along the circle).
Pixels whose centre lies outside the disc are unused (conventions §3); the small in-disc
slivers of their squares are folded into the nearest used pixel inward (conventions §9), so
the used pixels tile the whole sphere and the solid angles still sum to 4π.

References
[2] P. Debevec, "Light probe image gallery" (angular map format), and HDRShop's cross layout.
"""

from __future__ import annotations

import functools

import numpy as np

from .. import sh
from .base import Layout, Region
from .grid import (_GROUP, _GridQuadrature, _combine, _flat, _fundamental_cells, _group,
                   _group_apply, _project_grid, _subquad_nodes, _tensor_points, deconvolve)

#: Gauss–Legendre nodes per axis for angular-map pixels cut by the disc boundary.
_BOUNDARY_NODES = 8


def angular_dir(a, b) -> np.ndarray:
    """Angular-map disc coordinates (a right, b up; r = √(a²+b²) ≤ 1) → unit directions
    (..., 3): θ = πr, ω = (−(a/r) sin θ, (b/r) sin θ, cos θ) (conventions §3)."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    return _angular_dir(a, b)


def angular_directions(n: int, rows: slice = slice(None), cols: slice = slice(None)
                       ) -> np.ndarray:
    """Pixel-centre directions of an n×n angular map, (n, n, 3) float64 (also for r > 1);
    only ``rows`` × ``cols`` when given."""
    a = (2.0 * (np.arange(n) + 0.5) / n - 1.0)[cols]
    b = (1.0 - 2.0 * (np.arange(n) + 0.5) / n)[rows]
    aa, bb = np.meshgrid(a, b)
    return _angular_dir(aa, bb)


def _angular_dir(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    r = np.hypot(a, b)
    theta = np.pi * r
    # sin(πr)/r → π at the centre
    k = np.where(r > 1e-12, np.sin(theta) / np.where(r > 1e-12, r, 1.0), np.pi)
    return np.stack([-a * k, b * k, np.cos(theta)], axis=-1)


def _angular_jacobian(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """dω / (da db) of the angular map: π sin(πr)/r (π² at the centre)."""
    r = np.hypot(a, b)
    return np.where(r > 1e-12, np.pi * np.sin(np.pi * r) / np.where(r > 1e-12, r, 1.0), np.pi ** 2)


@functools.lru_cache(maxsize=4)
def _angular_used_mask(n: int) -> np.ndarray:
    """(n, n) bool, read-only: the pixels whose centre lies in the disc r ≤ 1."""
    c = 2.0 * (np.arange(n) + 0.5) / n - 1.0
    aa, bb = np.meshgrid(c, c)
    mask = (aa * aa + bb * bb) <= 1.0
    mask.flags.writeable = False
    return mask


@functools.lru_cache(maxsize=4)
def angular_pixel_solid_angles(n: int) -> np.ndarray:
    """Exact solid angle of every pixel of an n×n angular map, (n, n) float64 steradians,
    read-only: the pixel square clipped to the disc plus the slivers folded into it (0 for
    the unused pixels outside the disc). They sum to 4π."""
    quad = _angular_quadrature(n, _subquad_nodes(2.0 * np.pi / n, 4))
    om = quad.pixel_solid_angles().reshape(n, n)
    om.flags.writeable = False
    return om


@functools.lru_cache(maxsize=2)
def _angular_quadrature(n: int, q: int) -> _GridQuadrature:
    """Angular map: a = u/N (right), b = −v/N (up); patches = pixel squares ∩ disc, with the
    slivers of unused (centre outside) pixels folded into the nearest used pixel inward."""
    u, v, factor = _fundamental_cells(n)
    # corner radii of each cell (in units of the disc radius)
    ua, va = np.abs(u), np.abs(v)
    r_min = np.hypot(np.maximum(ua - 1, 0), np.maximum(va - 1, 0)) / n
    r_max = np.hypot(ua + 1, va + 1) / n
    r_c = np.hypot(u, v) / n
    inside = r_max <= 1.0
    boundary = (~inside) & (r_min < 1.0)
    groups = []

    def finish(sel, pu, pv, w, owner):
        a, b = pu / n, -pv / n
        dirs = _angular_dir(a, b)
        weights = w / (n * n) * _angular_jacobian(a, b)
        gu, gv = np.divmod(owner, n)[1], np.divmod(owner, n)[0]  # column, row of owner
        ou = 2 * gu + 1 - n
        ov = 2 * gv + 1 - n
        gather = np.stack([_flat(*_group_apply(ou, ov, g), n) for g in _GROUP])
        groups.append(_group(owner, factor[sel], dirs, weights, gather))

    # interior cells: plain tensor Gauss–Legendre
    sel = inside
    pu, pv, w = _tensor_points(u[sel], v[sel], q, n)
    finish(sel, pu, pv, w, _flat(u[sel], v[sel], n))

    # boundary cells: Gauss–Legendre in u, and in v over the part of the cell inside the disc
    sel = boundary
    ub, vb = u[sel].astype(np.float64), v[sel].astype(np.float64)
    nodes = _BOUNDARY_NODES if n >= 64 else 2 * _BOUNDARY_NODES  # small maps: big cells
    xg, wg = sh.gauss_legendre(nodes)
    pu = ub[:, None] + xg[None, :]                        # (P, k) nodes in u
    wu = np.broadcast_to(wg[None, :], pu.shape)
    beta = np.sqrt(np.maximum(0.0, n * n - pu * pu))     # disc half-height at u (in v units)
    lo = np.maximum(vb[:, None] - 1.0, -beta)
    hi = np.minimum(vb[:, None] + 1.0, beta)
    span = np.maximum(hi - lo, 0.0)
    mid = 0.5 * (lo + hi)
    pv = mid[:, :, None] + 0.5 * span[:, :, None] * xg[None, None, :]  # (P, k, k)
    wv = 0.5 * span[:, :, None] * wg[None, None, :]
    pu3 = np.broadcast_to(pu[:, :, None], pv.shape)
    w3 = wu[:, :, None] * wv
    k2 = nodes ** 2
    pu_f, pv_f, w_f = pu3.reshape(-1, k2), pv.reshape(-1, k2), w3.reshape(-1, k2)
    # owner: the cell itself if its centre is in the disc, else the used pixel met first when
    # walking from the centre towards the middle of the disc.
    own_u, own_v = u[sel].copy(), v[sel].copy()
    outside = r_c[sel] > 1.0
    if outside.any():
        cu = u[sel][outside].astype(np.float64)
        cv = v[sel][outside].astype(np.float64)
        rr = np.hypot(cu, cv)
        fu = np.empty_like(cu)
        fv = np.empty_like(cv)
        todo = np.ones(cu.shape, bool)
        step = 0.5
        while todo.any():
            scale = (n - step) / rr[todo]
            tu = cu[todo] * scale
            tv = cv[todo] * scale
            iu = np.clip(np.floor((tu + n) / 2.0), 0, n - 1)
            iv = np.clip(np.floor((tv + n) / 2.0), 0, n - 1)
            su = 2 * iu + 1 - n
            sv = 2 * iv + 1 - n
            ok = su * su + sv * sv <= n * n
            idx = np.flatnonzero(todo)
            fu[idx[ok]] = su[ok]
            fv[idx[ok]] = sv[ok]
            todo[idx[ok]] = False
            step += 0.5
        own_u[outside] = fu.astype(own_u.dtype)
        own_v[outside] = fv.astype(own_v.dtype)
    finish(sel, pu_f, pv_f, w_f, _flat(own_u, own_v, n))

    def dir_fn(uu, vv):
        return _angular_dir(uu / n, -vv / n)

    return _GridQuadrature(n, groups, dir_fn)


class Angular(Layout):
    """The angular map: one square image whose disc holds the whole sphere."""

    name = "angular"
    title = "angular map"
    size_rule = "angular map must be square, got {w}x{h}"

    def fits(self, width: int, height: int) -> bool:
        return width == height

    def used_mask(self, env) -> np.ndarray:
        return _angular_used_mask(env.width)

    def directions(self, region: Region, rows: slice, cols: slice = slice(None)) -> np.ndarray:
        return angular_directions(region.shape[1], rows, cols)

    def solid_angles(self, region: Region, rows: slice) -> np.ndarray:
        return angular_pixel_solid_angles(region.shape[1])[rows]

    def lookup(self, env, dirs: np.ndarray, sampler) -> np.ndarray:
        x, y, z = dirs[:, 0], dirs[:, 1], dirs[:, 2]
        n = env.width
        theta = np.arccos(np.clip(z, -1.0, 1.0))
        r = theta / np.pi
        st = np.hypot(x, y)
        safe = st > 1e-12
        a = np.where(safe, -r * x / np.where(safe, st, 1.0), 0.0)
        b = np.where(safe, r * y / np.where(safe, st, 1.0), np.where(z < 0, -1.0, 0.0))
        px = (a + 1.0) * n / 2.0 - 0.5
        py = (1.0 - b) * n / 2.0 - 0.5
        return sampler(env.image, px, py)

    def project(self, env, n_bands: int, rotation: np.ndarray | None) -> np.ndarray:
        rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        n = env.width
        quad = _angular_quadrature(n, _subquad_nodes(2.0 * np.pi / n, n_bands))
        avg = deconvolve(env.image, _angular_used_mask(n))
        x = _project_grid(quad, avg.reshape(-1, 3), n_bands)
        return _combine(quad, x, [rot], n_bands)


#: The angular-map layout object.
ANGULAR = Angular()
