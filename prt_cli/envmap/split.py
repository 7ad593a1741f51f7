"""Bright, compact sources split off an environment map as lights (conventions §7).

A sun or a studio softbox cannot live in a few SH bands: its shadow becomes a coloured blob
with rings. Production renderers therefore take the brightest sources out of the environment,
shadow them exactly with rays and keep the smooth rest in SH [1, 2]. This module finds them
and takes them out, on every layout (it sees a map only through :meth:`EnvMap.regions`:
pixel views with their directions and solid angles), and returns the lights and the residual.

**What a light is** (the rule ``--lights auto`` applies, :data:`CONTRAST`, :data:`MIN_SHARE`,
:data:`MAX_SOLID_ANGLE`, :data:`AUTO_MAX_LIGHTS`):

1. *bright*: pixels whose luminance exceeds CONTRAST = 20 × the map's mean luminance
   (Y = 0.2126 R + 0.7152 G + 0.0722 B; the mean is ∫ Y dω / 4π);
2. *grouped on the sphere*: bright pixels within 1.5 pixel steps of each other are one
   source (the connected components of that graph on their unit directions: the seam of a
   lat-long and the edges of cube faces join like any other neighbours);
3. *its energy*: each group's pixels and those within :data:`SUPPORT_STEPS` pixel steps of it
   (the falloff of the source below the threshold) give up what they carry above the
   *background*, the per-channel median of the pixels :data:`SUPPORT_STEPS` to
   :data:`RING_STEPS` steps away that are not bright; the residual keeps min(L, background)
   there, so it has no hole and no negative pixel. A source is a light if that energy is at
   least MIN_SHARE = 1 % of the map's (∫ Y dω) and its cap (below) is *compact*, at most
   MAX_SOLID_ANGLE = 0.2 sr (a cap 14.5° in radius, 1.6 % of the sphere).

``auto`` takes every light (at most 8, the most energetic first); ``N`` takes the N most
energetic (fewer if the map has fewer: :attr:`Split.found` says how many it has); ``0`` none.

**Each light** (:class:`~prt_cli.lights.Lights`): the energy per channel is exactly what its
pixels gave up, E = Σ_p Ω_p (L_p − L'_p) (float64 sums of the float32 changes, so the map
loses exactly what the lights carry); the direction d is the energy-weighted mean direction
(weights Ω_p Y(L_p − L'_p)); the solid angle comes from the energy's angular spread: a uniform
cap of solid angle Ω has E[1 − d·ω] = Ω/4π exactly, so Ω = 4π (m − f) with m the measured
weighted mean of 1 − d·ω_p. f corrects for the pixel footprint: a pixel spreads what it holds
over its own area, which adds its second moment to the measured one; for a pixel whose
centre steps to its neighbours are a and b (radians) that is (a² + b²)/24 (a box of sides a,
b: E[|Δ|²]/2 = (a² + b²)/24). A source no larger than its pixels (a sub-pixel sun) is
unresolved; its cap is kept at no less than :data:`UNRESOLVED_FRACTION` of the footprint's
spread (half a pixel's rms radius) rather than shrinking to a point. The radiance is
L = E/Ω.

**How it stays fast** (a split costs a fraction of reading the map, ``bench/bench_project.py``).
The whole map is touched twice: once for its energy (float64) and once for a float32
luminance, which finds the candidate pixels with a margin far above its rounding; only those
are checked in float64 and given directions. Each light's neighbourhood is found on a coarse
grid of directions (every :data:`_COARSE`-th row and column, computed once per map: the
reduced map) and refined only in the tiles it points at.
Near pairs of points — the links of the groups, each pixel's distance to a light's bright
pixels — come from a uniform grid of cells on the unit vectors (:func:`.neighbours.near_pairs`: a sort
and binary searches), the groups from a union–find (:func:`.neighbours.components`); distances are
summed as (dx² + dy²) + dz², the order of a k-d tree's, so the same pixels fall on each side
of each bound as with one (``tests/test_split.py`` compares the two on every map it splits).
No scipy is imported: its spatial and sparse packages took ~0.2 s to load, as long as the
rest of the split.

References
[1] P. Debevec, "A Median Cut Algorithm for Light Probe Sampling", SIGGRAPH 2005 posters.
[2] S. Hill, S. McAuley et al., "Physically Based Shading in Theory and Practice", SIGGRAPH
    course 2015 (the sun split off the sky probe and shadowed with a shadow map, the rest in
    SH / prefiltered probes).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field

import numpy as np

from ..conventions import FLOAT32_MAX, MAX_RADIANCE
from ..errors import ParameterError
from ..lights import Lights
from .load import EnvMap
from .neighbours import components as _components
from .neighbours import link_pairs as _link_pairs
from .neighbours import nearest_distance as _nearest_distance

#: Rec. 709 luminance weights of linear RGB.
LUMA = np.array([0.2126, 0.7152, 0.0722])
#: A light's pixels are brighter than CONTRAST × the map's mean luminance. 20 keeps the
#: windows of an indoor map (apartment.hdr: at most 15× its mean over 0.1 % of the sphere)
#: and the bright clouds of a sky in the SH, and catches suns (10⁴×) and studio lights
#: (60–1500×) with their falloff (measured on ../shared/assets/envmaps).
CONTRAST = 20.0
#: A light carries at least this share of the map's energy ∫ Y dω (above its background).
MIN_SHARE = 0.01
#: A light's cap is at most this solid angle (sr): 0.2 sr is a cap 14.5° in radius.
MAX_SOLID_ANGLE = 0.2
#: ``auto`` takes at most this many lights (each costs shadow rays at every pixel).
AUTO_MAX_LIGHTS = 8
#: The most lights ``--lights N`` may ask for.
MAX_LIGHTS = 64
#: Bright pixels closer than this many pixel steps are one source (diagonal neighbours are
#: √2 steps apart).
LINK_STEPS = 1.5
#: A light takes the energy of the pixels within this many steps of its bright pixels.
SUPPORT_STEPS = 2.0
#: Its background is the median of the pixels from SUPPORT_STEPS to this many steps away.
RING_STEPS = 5.0
#: An unresolved source keeps at least this fraction of its pixels' footprint spread (1/4:
#: a cap whose rms radius is half the pixel's).
UNRESOLVED_FRACTION = 0.25
#: Rows of a region whose directions are computed at once (bounds the temporaries).
_ROW_BLOCK = 256
#: The coarse pass of :meth:`_Pixels.scan` looks at every this-many-th row.
_COARSE = 8
#: The float32 luminance finds candidates above (1 − this) × the threshold: its rounding
#: (three products and two sums, ~2e-7 relative) stays far inside the margin, so no pixel the
#: exact luminance calls bright is missed.
_CANDIDATE_MARGIN = 1e-4
_LUMA32 = LUMA.astype(np.float32)
#: Pixels per block of :meth:`_Pixels.energy` (their float64 copy stays in cache).
_ENERGY_BLOCK = 1 << 16


@dataclass
class Source:
    """One light as found: its ``share`` of the map's energy (luminance), the pixels it took
    energy from, the ``background`` (3,) its pixels were lowered to, the bright pixels of its
    group, and whether its size was ``resolved`` (else it is kept at the footprint floor)."""

    share: float
    pixels: int
    bright_pixels: int
    background: np.ndarray
    resolved: bool


@dataclass
class Split:
    """What :func:`split_lights` found.

    lights : the :class:`~prt_cli.lights.Lights` taken out (energy order, largest first).
    source : the map split (left as it was). env : the residual map — a copy with the lights
    taken out, made when first asked for (:meth:`applied` projects it without one), or the
    input map itself when no light was taken out.
    sources : one :class:`Source` per light. found : how many lights the map has under the rule
    (``lights`` may hold fewer when fewer were asked for). requested : ``"auto"`` or the N asked.
    energy : (3,) ∫ L dω of the input map, Σ_p Ω_p L_p. removed : (3,) what left the map
    (equal to Σ_k L_k Ω_k). changes : the pixels each light lowered, in the order they were
    lowered: (region index, rows, cols, old values, new values).
    """

    lights: Lights
    source: EnvMap
    sources: list = field(default_factory=list)
    found: int = 0
    requested: object = "auto"
    energy: np.ndarray = field(default_factory=lambda: np.zeros(3))
    removed: np.ndarray = field(default_factory=lambda: np.zeros(3))
    changes: list = field(default_factory=list)
    _residual: EnvMap | None = field(default=None, repr=False)

    @property
    def env(self) -> EnvMap:
        """The residual map (see the class docstring)."""
        if not self.changes:
            return self.source
        if self._residual is None:
            residual = self.source.copy()
            _replay(residual.regions(), self.changes)
            self._residual = residual
        return self._residual

    @contextlib.contextmanager
    def applied(self):
        """Lower the input map's pixels to the residual's in place for the ``with`` block
        (the map is yielded) and put them back after it, whatever happens: the projection
        of the residual without a copy of the map (25 MB at 2048×1024, as long to make as
        the split itself). Not for a map other threads read meanwhile."""
        regions = self.source.regions()
        try:
            _replay(regions, self.changes)
            yield self.source
        finally:
            _undo(regions, self.changes)


def _replay(regions, changes) -> None:
    for k, rows, cols, _, new in changes:
        regions[k].pixels[rows, cols] = new


def _undo(regions, changes) -> None:
    for k, rows, cols, old, _ in reversed(changes):
        regions[k].pixels[rows, cols] = old


def parse_light_count(value) -> int | str:
    """``"auto"`` or a whole number 0 … :data:`MAX_LIGHTS` (the ``lights`` parameter).

    Accepts the strings the command line passes (``"auto"``, ``"3"``) and ints; raises
    ParameterError naming ``lights`` otherwise.
    """
    if isinstance(value, str):
        text = value.strip().lower()
        if text == "auto":
            return "auto"
        try:
            value = int(text, 10)
        except ValueError:
            raise ParameterError("{lights} must be auto or a whole number from 0 to {hi}, "
                                 "got {got!r}", hi=MAX_LIGHTS, got=value) from None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
            or not 0 <= value <= MAX_LIGHTS:
        raise ParameterError("{lights} must be auto or a whole number from 0 to {hi}, got "
                             "{got!r}", hi=MAX_LIGHTS, got=value)
    return int(value)


# --------------------------------------------------------------------------- pixel access

class _Pixels:
    """The map's used pixels, region by region: solid angles as (H, W) arrays (or views), a
    float32 luminance (the candidates' finder, block by block), exact float64 luminance,
    directions and footprint steps computed on demand for the pixels asked for."""

    def __init__(self, env: EnvMap):
        self.regions = env.regions()
        self.omega = []
        self._coarse = {}
        same = {}     # the six faces of a cube are congruent: one solid-angle table for all
        for r in self.regions:
            key = (r.layout.name, r.shape)
            if key not in same:
                om = np.asarray(r.solid_angles(), dtype=np.float64)
                same[key] = om if r.used is None else np.where(r.used, om, 0.0)
            self.omega.append(same[key])

    def luma(self, k: int, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Exact luminance (float64: no overflow) of pixels (rows, cols) of region k as they
        are now."""
        return self.regions[k].pixels[rows, cols] @ LUMA

    def bright(self, k: int, threshold: float):
        """(rows, cols, luminance) of the used pixels of region k brighter than ``threshold``,
        in row-major order: the float32 luminance picks the candidates (its relative error is
        ~1e-7, the margin 1e-4), the exact luminance decides."""
        region = self.regions[k]
        h, w = region.shape
        bound = np.float32(min(threshold * (1.0 - _CANDIDATE_MARGIN), FLOAT32_MAX))
        found = []
        step = max(1, _ENERGY_BLOCK // w)
        for a in range(0, h, step):             # blocks of rows: no (H, W) luminance array
            with np.errstate(over="ignore"):     # a pixel near float32's top: inf is bright
                cand = region.pixels[a:a + step] @ _LUMA32 > bound
            if region.used is not None:
                cand &= region.used[a:a + step]
            r, c = np.nonzero(cand)
            found.append((r + a, c))
        rows = np.concatenate([f[0] for f in found])
        cols = np.concatenate([f[1] for f in found])
        luma = self.luma(k, rows, cols)
        keep = luma > threshold
        return rows[keep], cols[keep], luma[keep]

    def energy(self) -> np.ndarray:
        """(3,) Σ_p Ω_p L_p of the current pixels, float64: a float64 matrix-vector product
        per block of rows (a ten times faster sum than numpy's einsum here, with the same
        float64 rounding, ~1e-14)."""
        total = np.zeros(3)
        for r, om in zip(self.regions, self.omega):
            h, w = r.shape
            step = max(1, _ENERGY_BLOCK // w)
            for a in range(0, h, step):
                block = r.pixels[a:a + step].reshape(-1, 3).astype(np.float64)
                total += om[a:a + step].reshape(-1) @ block
        return total

    def geometry(self, k: int, rows: np.ndarray, cols: np.ndarray):
        """Directions (n, 3) and footprint steps (n, 2) (radians between the pixel's centre
        and its column and row neighbours) of pixels (rows, cols) of region k."""
        region = self.regions[k]
        dirs = np.empty((rows.size, 3))
        steps = np.empty((rows.size, 2))
        order = np.argsort(rows, kind="stable")
        r_sorted = rows[order]
        # runs of consecutive rows (at most _ROW_BLOCK long), and in each the columns from the
        # first to the last pixel asked for: only those are computed
        unique = r_sorted[np.r_[True, r_sorted[1:] != r_sorted[:-1]]]    # sorted already
        cuts = np.flatnonzero(np.diff(unique) > 1) + 1
        for run in np.split(unique, cuts):
            for r0 in range(int(run[0]), int(run[-1]) + 1, _ROW_BLOCK):
                r1 = min(int(run[-1]) + 1, r0 + _ROW_BLOCK)
                a, b = np.searchsorted(r_sorted, [r0, r1])
                sel = order[a:b]
                c0, c1 = int(cols[sel].min()), int(cols[sel].max()) + 1
                d, st = self._block(region, r0, r1, c0, c1)
                dirs[sel] = d[rows[sel] - r0, cols[sel] - c0]
                steps[sel] = st[rows[sel] - r0, cols[sel] - c0]
        return dirs, steps

    def scan(self, centre: np.ndarray, angle: float):
        """Every used pixel within ``angle`` (radians) of ``centre``: a list of (region index,
        rows, cols, directions, steps) per block of pixels that has some.

        Coarse to fine: the directions of every :data:`_COARSE`-th row and column first (the
        reduced map); a pixel lies within the largest angle between consecutive coarse rows
        plus that between consecutive coarse columns of the coarse pixel at its tile's corner
        (1.5× that for safety: the largest angles are measured on the coarse pixels only), so
        only the tiles whose corner comes within ``angle`` + that bound are looked at pixel
        by pixel — a light costs a fraction of the map, not all of it."""
        out = []
        for k, region in enumerate(self.regions):
            h, w = region.shape
            coarse, bound = self._coarse_grid(k)
            limit = math.cos(min(math.pi, angle + bound))
            tiles = coarse @ centre >= limit                              # (⌈H/8⌉, ⌈W/8⌉)
            for i in np.flatnonzero(tiles.any(axis=1)):
                r0, r1 = int(i) * _COARSE, min(h, (int(i) + 1) * _COARSE)
                sel = np.flatnonzero(tiles[i])
                runs = np.split(sel, np.flatnonzero(np.diff(sel) > 1) + 1)
                for run in runs:
                    c0, c1 = int(run[0]) * _COARSE, min(w, (int(run[-1]) + 1) * _COARSE)
                    dd, ss = self._block(region, r0, r1, c0, c1)
                    near = (dd @ centre) >= math.cos(angle)
                    if region.used is not None:
                        near &= region.used[r0:r1, c0:c1]
                    if not near.any():
                        continue
                    rr, cc = np.nonzero(near)
                    out.append((k, rr + r0, cc + c0, dd[rr, cc], ss[rr, cc]))
        return out

    def _coarse_grid(self, k: int):
        """Directions of every :data:`_COARSE`-th row and column of region k, and the bound of
        :meth:`scan` (computed once per region: every light's scan reads them)."""
        if k not in self._coarse:
            region = self.regions[k]
            h, w = region.shape
            coarse = region.directions(slice(0, h, _COARSE), slice(0, w, _COARSE))
            bound = 0.0
            for axis in (0, 1):
                if coarse.shape[axis] > 1:
                    chord = np.linalg.norm(np.diff(coarse, axis=axis), axis=-1).max()
                    bound += 2.0 * math.asin(min(1.0, chord / 2.0))
                elif region.shape[axis] > 1:
                    bound = math.pi
            self._coarse[k] = (coarse, min(math.pi, 1.5 * bound))
        return self._coarse[k]

    @staticmethod
    def _block(region, r0: int, r1: int, c0: int, c1: int):
        """Directions (r1−r0, c1−c0, 3) and steps (r1−r0, c1−c0, 2) of rows r0 … r1−1 and
        columns c0 … c1−1, the steps from centred differences (one-sided at the region's
        edges) of the unit directions."""
        h, w = region.shape
        lo, hi = max(0, r0 - 1), min(h, r1 + 1)
        left, right = max(0, c0 - 1), min(w, c1 + 1)
        d = region.directions(slice(lo, hi), slice(left, right))
        if d.shape[1] > 1:
            along_cols = np.linalg.norm(np.gradient(d, axis=1), axis=-1)
        else:
            along_cols = np.zeros(d.shape[:2])
        if d.shape[0] > 1:
            along_rows = np.linalg.norm(np.gradient(d, axis=0), axis=-1)
        else:
            along_rows = along_cols
        steps = np.stack([along_cols, along_rows], axis=-1)
        keep = (slice(r0 - lo, r1 - lo), slice(c0 - left, c1 - left))
        return d[keep], steps[keep]


# --------------------------------------------------------------------------- the split

def split_lights(env: EnvMap, lights="auto") -> Split:
    """Find the bright compact sources of ``env`` and take them out as lights.

    env : any :class:`~prt_cli.envmap.EnvMap` (as it was afterwards; its pixels are lowered
    while the split runs, so no other thread may read it meanwhile). lights : ``"auto"``, a whole
    number N (the N most energetic, at most :data:`MAX_LIGHTS`) or 0 (:func:`parse_light_count`).
    Returns a :class:`Split`: the lights, the residual map and the accounting (see the module
    docstring for the rule). Vectorised over pixels; the grid of cells holds the bright pixels
    only.
    """
    want = parse_light_count(lights)
    limit = AUTO_MAX_LIGHTS if want == "auto" else want
    px = _Pixels(env)
    energy = px.energy()
    split = Split(Lights.none(), env, [], 0, want, energy, np.zeros(3))
    total_y = float(energy @ LUMA)
    if limit == 0 or not total_y > 0:
        return split
    threshold = CONTRAST * total_y / (4.0 * math.pi)
    groups = _bright_groups(px, threshold, total_y)
    accepted = []
    # Each light is measured on the map with the lights before it taken out: the pixels are
    # lowered in the map itself and put back at the end (no copy of the map is made).
    try:
        for group in groups:
            found = _measure(px, group, threshold, total_y)
            if found is None:
                continue
            split.found += 1
            if len(accepted) < limit:
                accepted.append(found)
                split.changes += _apply(px, found)
    finally:
        _undo(px.regions, split.changes)
    # what each light took, measured after its pixels were rounded to float32
    directions, radiances, omegas = [], [], []
    for f in accepted:
        directions.append(f["direction"])
        omegas.append(f["solid_angle"])
        radiances.append(f["energy"] / f["solid_angle"])
        split.sources.append(Source(float(f["energy"] @ LUMA) / total_y, f["pixels"],
                                    f["bright"], f["background"], f["resolved"]))
    if accepted:
        order = np.argsort([-s.share for s in split.sources], kind="stable")
        split.sources = [split.sources[i] for i in order]
        split.lights = Lights(np.array(directions)[order], np.array(radiances)[order],
                              np.array(omegas)[order])
        # exactly what the pixels gave up (float64 sums of their float32 changes, _apply)
        split.removed = np.sum([f["energy"] for f in accepted], axis=0)
    return split


def _bright_groups(px: _Pixels, threshold: float, total_y: float) -> list[dict]:
    """The connected groups of pixels brighter than ``threshold``, as dicts of their pixels
    (region, rows, cols, directions, steps, luminance, solid angle), the most energetic
    first; only groups that could reach MIN_SHARE are kept (their own energy above the
    threshold is the part no background can take away)."""
    parts = []
    for k in range(len(px.regions)):
        rows, cols, luma = px.bright(k, threshold)
        if rows.size:
            d, s = px.geometry(k, rows, cols)
            parts.append((np.full(rows.size, k), rows, cols, d, s, luma,
                          px.omega[k][rows, cols]))
    if not parts:
        return []
    reg, rows, cols, dirs, steps, luma, omega = (np.concatenate([p[i] for p in parts])
                                                 for i in range(7))
    reach = LINK_STEPS * steps.max(axis=1)
    n = dirs.shape[0]
    if n > 1:
        first, second = _link_pairs(dirs, reach)
        count, label = _components(n, first, second)
    else:
        count, label = 1, np.zeros(1, dtype=np.int64)
    excess = np.bincount(label, weights=omega * (luma - threshold), minlength=count)
    groups = []
    for g in np.argsort(-excess, kind="stable"):
        # Energy above the threshold is a lower bound of what the group gives up; a group whose
        # whole energy (with a margin for its falloff) cannot reach the share is skipped.
        sel = label == g
        if np.sum(omega[sel] * luma[sel]) * 2.0 < MIN_SHARE * total_y:
            continue
        groups.append({"region": reg[sel], "rows": rows[sel], "cols": cols[sel],
                       "dirs": dirs[sel], "steps": steps[sel]})
    return groups


def _measure(px: _Pixels, group: dict, threshold: float, total_y: float) -> dict | None:
    """The light a bright group makes on the current pixels, or None if it is not one (too
    little energy, not compact). Nothing is changed here (:func:`_apply` does it)."""
    gd = group["dirs"]
    centre = gd.sum(axis=0)
    centre /= np.linalg.norm(centre)
    radius = float(np.max(np.arccos(np.clip(gd @ centre, -1.0, 1.0))))
    margin = RING_STEPS * float(group["steps"].max()) * 1.5
    if radius + margin >= math.pi:
        return None
    near = px.scan(centre, radius + margin)
    distances = _group_distances(px, group, near)
    support, ring = [], []
    for (k, rr, cc, dd, ss), dist in zip(near, distances):
        step = ss.max(axis=1)
        inner = dist <= SUPPORT_STEPS * step
        outer = (~inner) & (dist <= RING_STEPS * step)
        if inner.any():
            support.append((k, rr[inner], cc[inner], dd[inner], ss[inner]))
        if outer.any():
            ring.append((k, rr[outer], cc[outer]))
    ring_values = [px.regions[k].pixels[rr, cc] for k, rr, cc in ring]
    ring_luma = [px.luma(k, rr, cc) for k, rr, cc in ring]
    if ring_values:
        values = np.concatenate(ring_values).astype(np.float64)
        dim = np.concatenate(ring_luma) <= threshold
        background = _median(values[dim] if dim.any() else values)
    else:
        background = np.zeros(3)
    background32 = background.astype(np.float32)
    # what every support pixel gives up: L − min(L, background), exactly as it will be stored
    taken, weights, dirs, foot = [], [], [], []
    for k, rr, cc, dd, ss in support:
        old = px.regions[k].pixels[rr, cc]
        new = np.minimum(old, background32)
        om = px.omega[k][rr, cc]
        delta = old.astype(np.float64) - new.astype(np.float64)
        taken.append(delta * om[:, None])
        weights.append(om * (delta @ LUMA))
        dirs.append(dd)
        foot.append((ss ** 2).sum(axis=1) / 24.0)
    if not taken:
        return None
    taken = np.concatenate(taken)
    w = np.concatenate(weights)
    dirs = np.concatenate(dirs)
    foot = np.concatenate(foot)
    e = taken.sum(axis=0)
    ey = float(e @ LUMA)
    if not ey >= MIN_SHARE * total_y or not w.sum() > 0:
        return None
    mean = (w[:, None] * dirs).sum(axis=0) / w.sum()
    d = mean / np.linalg.norm(mean)
    # 1 − d·ω = |ω − d|²/2, without the cancellation of 1 − cos near the centre
    spread = float(np.sum(w * np.sum((dirs - d) ** 2, axis=1)) / 2.0 / w.sum())
    footprint = float(np.sum(w * foot) / w.sum())
    resolved = spread - footprint >= UNRESOLVED_FRACTION * footprint
    omega = 4.0 * math.pi * max(spread - footprint, UNRESOLVED_FRACTION * footprint)
    if not 0.0 < omega <= MAX_SOLID_ANGLE:
        return None
    if not float(e.max()) / omega <= MAX_RADIANCE:
        return None            # a light file could not hold it: it stays in the SH (§10)
    return {"direction": d, "solid_angle": omega, "energy": e, "support": support,
            "background": background32, "pixels": int(taken.shape[0]),
            "bright": int(gd.shape[0]), "resolved": bool(resolved)}


def _group_distances(px: _Pixels, group: dict, near: list) -> list:
    """For each block of :meth:`_Pixels.scan`, the distance of its pixels to the group's
    nearest bright pixel where that can decide anything (up to RING_STEPS of their steps;
    inf beyond): the group's own pixels are at 0 (the same directions), the others are
    measured all at once."""
    if not near:
        return []
    sizes = [entry[1].size for entry in near]
    dd = np.concatenate([entry[3] for entry in near])
    step = np.concatenate([entry[4].max(axis=1) for entry in near])
    member = np.zeros(dd.shape[0], dtype=bool)
    at = 0
    for (k, rr, cc, _, _), n in zip(near, sizes):
        width = px.regions[k].shape[1]
        mine = group["region"] == k
        member[at:at + n] = _contains(group["rows"][mine] * width + group["cols"][mine],
                                      rr * width + cc)
        at += n
    dist = np.zeros(dd.shape[0])
    if not member.all():
        dist[~member] = _nearest_distance(group["dirs"], dd[~member],
                                          RING_STEPS * float(step[~member].max()))
    return np.split(dist, np.cumsum(sizes)[:-1])


def _median(values: np.ndarray) -> np.ndarray:
    """Per-column median of (n, 3) float64 values, n ≥ 1: the mean of the two middle ones, as
    numpy's median computes it (its NaN check imports numpy.ma; the values are finite)."""
    n = values.shape[0]
    lo, hi = (n - 1) // 2, n // 2
    part = np.partition(values, [lo, hi], axis=0)
    return (part[lo] + part[hi]) / 2.0


def _contains(keys: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(len(values),) bool: each value is one of ``keys`` (a sort and a binary search; numpy's
    isin and unique import numpy.ma, 13 ms of a prt project process)."""
    if keys.size == 0:
        return np.zeros(values.shape, dtype=bool)
    keys = np.sort(keys)
    at = np.minimum(np.searchsorted(keys, values), keys.size - 1)
    return keys[at] == values


def _apply(px: _Pixels, found: dict) -> list:
    """Lower the support pixels of a light to min(L, background), in the map itself, and
    record the energy they gave up exactly (float64 sums of the float32 changes). Returns the
    changes, (region, rows, cols, old values, new values) per block, to undo or replay."""
    bg = found["background"]
    energy = np.zeros(3)
    changes = []
    for k, rr, cc, _, _ in found["support"]:
        region = px.regions[k]
        old = region.pixels[rr, cc]
        new = np.minimum(old, bg)
        region.pixels[rr, cc] = new
        changes.append((k, rr, cc, old, new))
        energy += ((old.astype(np.float64) - new.astype(np.float64))
                   * px.omega[k][rr, cc][:, None]).sum(axis=0)
    found["energy"] = energy
    return changes
