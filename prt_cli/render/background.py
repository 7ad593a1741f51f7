"""What a sample that misses the mesh sees: the background kinds, their parsing and radiance.

Backgrounds (:func:`parse_background`):

- ``env``: an environment map, rotated with the light — the ``--env`` map, or else the map
  the lighting was projected from, which the lighting file records (:func:`recorded_map`);
- ``sh``: what the lighting itself holds: the SH reconstruction Σ l_i Y_i(d) of its
  coefficients (all their bands; the map *without* the lights split off it, so a sun's
  ringing never shows) plus each split-off light drawn as its disc (a uniform cap of its
  radiance, conventions §7). The reconstruction may still ring below zero where the rest of
  the map has sharp edges (displayed as black);
- ``color:R,G,B`` (linear radiance) and ``transparent`` (alpha 0 off the mesh);
- ``auto`` (the default of ``prt render`` and ``prt view``): ``env`` with ``--env``, else
  the recorded map when it can still be read (one line says why when it cannot), else ``sh``
  (:func:`resolve_background`).

A rotation R of the lighting (conventions §4, L'(ω) = L(R⁻¹ω)) rotates the ``sh`` background
and the lights with the coefficients, and the ``env`` background is looked up at R⁻¹d, so
surface and background stay consistent. A recorded map is shown as the lighting saw it: with
the exposure, scale and rotation ``prt project`` applied to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import sh
from ..errors import ParameterError
from ..values import parse_triple
from ..conventions import MAX_RADIANCE

#: The SH background evaluates n² basis functions per miss, at most this many misses at once
#: (and :func:`prt_cli.sh.reconstruct` cuts them into blocks of at most 32 MB of basis values,
#: so 1,024 coefficients at 32 bands take no more memory than 9).
SH_BLOCK = 1 << 16

BACKGROUND_KINDS = ("auto", "env", "sh", "color", "transparent")
#: How far the mean radiance of a recorded map may differ from its lighting's before the map
#: counts as replaced (the lighting's DC is the map's own to float32 rounding; 1 % leaves room
#: for a window that is not 1 at band 0 and for sanitised pixels).
RECORDED_MEAN_TOLERANCE = 0.01


@dataclass(frozen=True)
class Background:
    """What a sample that misses the mesh sees: ``kind`` in :data:`BACKGROUND_KINDS`.

    color : (3,) linear radiance for ``kind == "color"``.
    """

    kind: str
    color: tuple = (0.0, 0.0, 0.0)

    @property
    def transparent(self) -> bool:
        return self.kind == "transparent"

    @property
    def needs_directions(self) -> bool:
        """Whether the background depends on the direction of a missing sample (env, sh)."""
        return self.kind in ("env", "sh")


def parse_background(text: str) -> Background:
    """``auto``, ``env``, ``sh``, ``transparent`` or ``color:R,G,B`` (linear, ≥ 0; one value =
    grey)."""
    s = str(text).strip().lower()
    if s in ("auto", "env", "sh", "transparent"):
        return Background(s)
    if s.startswith("color:") or s.startswith("colour:"):
        vals = parse_triple(s.split(":", 1)[1], lo=0.0, hi=MAX_RADIANCE, grey=True)
        if vals is None:
            raise ParameterError("{background} {got!r}: expected color:R,G,B with three "
                                 "values from 0 to {hi:.0e} (linear radiance)", got=text,
                                 hi=MAX_RADIANCE)
        return Background("color", vals)
    raise ParameterError("{background} must be auto, env, sh, color:R,G,B or transparent, got "
                         "{got!r}", got=text)


def sh_background_bound(rotated: np.ndarray) -> float:
    """An upper bound of |Σ l_i Y_i(d)| over all directions, per channel's maximum.

    rotated : (n², 3) lighting. |Y_l^m| ≤ √((2l+1)/4π), so Σ_i |l_i| · √((2l_i+1)/4π) bounds
    the SH background. Returns a float (Inf or NaN when the sum overflows).
    """
    n = sh.bands_from_coeffs(rotated.shape[0])
    ymax = np.sqrt((2 * sh.degrees(n) + 1) / (4 * math.pi))
    return float(np.max(np.abs(rotated).T @ ymax))


def constant_rows(bg: Background, n: int) -> np.ndarray | None:
    """(n, 4) float32 rows of a direction-independent background (RGB and alpha: 0 when
    transparent, else 1), copied into a chunk with one memcpy; None for ``env`` and ``sh``."""
    if bg.needs_directions:
        return None
    rows = np.empty((n, 4), dtype=np.float32)
    rows[:] = (*bg.color, 0.0 if bg.transparent else 1.0)
    return rows


def background_radiance(bg: Background, dirs: np.ndarray, rotated: np.ndarray, env,
                        R, lights=None) -> np.ndarray:
    """Radiance (M, 3) float32 seen along missing unit directions ``dirs`` (M, 3).

    rotated : (n², 3) lighting, already rotated (the ``sh`` background). env : the
    :class:`~prt_cli.envmap.EnvMap` (``env``). R : (3, 3) rotation of the lighting or None.
    lights : the split-off :class:`~prt_cli.lights.Lights`, already rotated, drawn as discs
    over the ``sh`` background (None: none).
    """
    if bg.kind in ("color", "transparent"):
        return np.broadcast_to(np.asarray(bg.color, np.float32), dirs.shape)
    if bg.kind == "env":
        # L'(d) = L(R⁻¹d); for row vectors R⁻¹d = Rᵀd is d @ R.
        look = dirs if R is None else (dirs.astype(np.float64) @ R)
        return np.asarray(env.lookup(look), dtype=np.float32)[:, :3]
    out = np.empty(dirs.shape, dtype=np.float32)
    for a in range(0, dirs.shape[0], SH_BLOCK):
        out[a:a + SH_BLOCK] = sh.reconstruct(rotated, dirs[a:a + SH_BLOCK])
    if lights is not None and len(lights):
        draw_discs(out, dirs, lights)
    return out


def draw_discs(out: np.ndarray, dirs: np.ndarray, lights) -> None:
    """Add each light's radiance (conventions §7: a uniform cap) to ``out`` (M, 3) where the
    unit direction ``dirs`` (M, 3) lies inside its cap, d · direction ≥ cos(half angle)."""
    cos_a = np.cos(lights.half_angle)
    d = np.asarray(dirs, dtype=np.float32)
    for k in range(len(lights)):        # K ≤ a few lights: one vectorised pass each
        inside = d @ lights.direction[k].astype(np.float32) >= np.float32(cos_a[k])
        if np.any(inside):
            out[inside] += np.asarray(lights.radiance[k], dtype=np.float32)


def discs_latlong(lights, width: int, height: int) -> np.ndarray:
    """The lights drawn as their discs (:func:`draw_discs`) on a W×H lat-long (conventions
    §3), black elsewhere: (H, W, 3) float32 — what ``prt project``'s previews add to the SH of
    the map without its lights, as the ``sh`` background does."""
    from ..envmap import latlong_directions

    out = np.zeros((height * width, 3), dtype=np.float32)
    if lights is not None and len(lights):
        draw_discs(out, latlong_directions(width, height).reshape(-1, 3), lights)
    return out.reshape(height, width, 3)


def fill_background(samples: np.ndarray, trace, bg: Background, rows: np.ndarray | None,
                    rotated: np.ndarray, env, R, lights=None) -> None:
    """Write the background into a chunk's sample buffer ``samples`` (n, 4) float32.

    Constant backgrounds copy ``rows`` (:func:`constant_rows`) over every sample (the hits are
    overwritten by the shader afterwards); ``env`` and ``sh`` set alpha 1 and look up the
    misses of ``trace`` (:class:`~prt_cli.render.pixels.Trace`) only.
    """
    if rows is not None:
        np.copyto(samples, rows[:samples.shape[0]])      # memcpy, not a length-4 broadcast
        return
    samples[:, 3] = 1.0
    if trace.miss.size:
        samples[trace.miss, :3] = background_radiance(bg, trace.miss_dirs, rotated, env, R,
                                                      lights)


# --------------------------------------------------------------------------- resolving it

@dataclass(frozen=True)
class ResolvedBackground:
    """The background a render shows: ``background`` (never ``auto``), the ``env`` map it
    needs (``env``: the ``--env`` map or the recorded one; else None), ``source`` (where that
    map came from: ``"--env"``, the recorded path, or None) and ``notes`` (one line each: why
    a recorded map could not be shown)."""

    background: Background
    env: object = None
    source: str | None = None
    notes: tuple = ()


def recorded_map(lighting):
    """The map ``lighting`` was projected from, as it lit the lighting: (EnvMap, path) or
    (None, why) — ``why`` a one-line reason naming the path, or None when the lighting records
    no map at all (built in memory, an old ``prt sky`` lighting).

    The record (:func:`~prt_cli.formats.lighting.source_record`) is read leniently and every
    problem is a reason, never an error: the recorded path is tried relative to the lighting
    file's folder first, then as recorded; it must be a map ``prt project`` reads (a FIFO, a
    device or a missing file is refused by the loader, in one line), of the recorded size,
    and its mean radiance × the recorded scale must be the lighting's own (within
    :data:`RECORDED_MEAN_TOLERANCE`: a map replaced since is not shown as this lighting's).
    The map returned has the recorded scale and rotation applied.
    """
    from ..envmap import EnvMap, load_envmap, project_envmap
    from ..errors import PrtError
    from ..formats.lighting import source_record

    if getattr(lighting, "meta", None) is None:          # bare coefficients: no record
        return None, None
    rec = source_record(lighting)
    name = getattr(lighting, "path", None) or "the lighting"
    if rec.problem is not None:
        return None, f"{name}: the map it was projected from cannot be shown ({rec.problem})"
    if not rec.candidates:
        return None, None
    import os

    path = next((p for p in rec.candidates if os.path.lexists(p)), rec.candidates[-1])
    try:
        env = load_envmap(path, layout=rec.layout, gamma=rec.gamma, sanitize=True)
    except PrtError as exc:
        return None, (f"{name} was projected from {path}, which cannot be read "
                      f"({exc.message}); showing the SH background")
    size = f"{env.width}x{env.height}"
    if rec.size and rec.size != size:
        return None, (f"{name} was projected from {path}, which is now {size}, not "
                      f"{rec.size}; showing the SH background")
    mean = project_envmap(env, 1)[0] * rec.factor
    want = _whole_dc(lighting)
    if not np.allclose(mean, want, rtol=RECORDED_MEAN_TOLERANCE,
                       atol=RECORDED_MEAN_TOLERANCE * float(np.max(np.abs(want)))):
        return None, (f"{name} was projected from {path}, whose light has changed since (its "
                      "mean radiance differs); showing the SH background")
    # prt project records the identity when it was not told to rotate: only a real rotation
    # resamples the map (into a lat-long); a face folder otherwise stays faces.
    rotation = rec.rotation
    if rotation is not None and np.allclose(rotation, np.eye(3), atol=1e-12):
        rotation = None
    image = _shown_image(env, rec.factor, rotation)
    return EnvMap("latlong" if rotation is not None else env.layout, path, image=image,
                  faces=[] if rotation is not None or env.image is not None else
                  _scaled_faces(env, rec.factor)), path


def _whole_dc(lighting) -> np.ndarray:
    """(3,) the whole map's coefficient 0: the lighting's plus its lights' (conventions §7)."""
    c = np.asarray(lighting.coeffs, dtype=np.float64)[0]
    lights = getattr(lighting, "lights", None)
    if lights is not None and len(lights):
        c = c + np.asarray(lights.sh(1), dtype=np.float64)[0]
    return c


def _shown_image(env, factor: float, rotation):
    """The map's pixels × ``factor``; rotated by ``rotation`` (resampled to a lat-long of
    about the same pixel count) when there is one (not None); None for a face folder kept as
    faces."""
    from ..conventions import FLOAT32_MAX

    if rotation is not None:
        from ..envmap import latlong_directions

        h = max(2, int(round(math.sqrt(env.n_pixels / 2.0))))
        dirs = latlong_directions(2 * h, h).reshape(-1, 3) @ rotation   # rows: (R⁻¹ω)ᵀ
        img = env.lookup(dirs).reshape(h, 2 * h, 3) * factor
        return np.clip(img, 0.0, FLOAT32_MAX).astype(np.float32)
    if env.image is None:
        return None
    return np.clip(env.image[:, :, :3] * np.float32(factor), 0.0, FLOAT32_MAX).astype(np.float32)


def _scaled_faces(env, factor: float):
    import dataclasses

    return [dataclasses.replace(f, pixels=f.pixels * np.float32(factor)) for f in env.faces]


def resolve_background(background, lighting=None, env=None) -> ResolvedBackground:
    """The background to show for ``background`` (a :class:`Background` or its text).

    env : the map the user gave (``--env``), or None. lighting : the lighting shown (its
    record is read for ``auto`` and ``env`` without ``env``). ``auto`` becomes ``env`` with
    ``env``, else the recorded map when :func:`recorded_map` can show it, else ``sh``, with
    the reason as a note when a recorded map could not be shown. ``env`` without a map of
    either kind raises ParameterError naming ``{background}`` and ``{env}``.
    """
    bg = parse_background(background) if isinstance(background, str) else background
    if bg.kind not in ("auto", "env"):
        return ResolvedBackground(bg)
    if env is not None:
        return ResolvedBackground(Background("env"), env, "--env")
    shown, why = (None, None) if lighting is None else recorded_map(lighting)
    if shown is not None:
        return ResolvedBackground(Background("env"), shown, why)
    if bg.kind == "env":
        raise ParameterError("{background} env needs {env} FILE (the environment map to "
                             "show){why}", why="" if why is None else "; " + why.replace(
                                 "; showing the SH background", ""))
    return ResolvedBackground(Background("sh"), None, None, () if why is None else (why,))
