"""Frames made of frames (the shading seam, :mod:`.shading`): one batch of shadow rays for
several parts (:func:`concat_rays`), the sum of an SH frame and the split-off lights' direct
light (:class:`SumFrame`), and fronts and backs each shaded by their own frame, or black
(:class:`SidedFrame`, conventions §12)."""

from __future__ import annotations

import numpy as np

from .hits import Hits


def concat_rays(batches: list):
    """One batch of shadow rays from several (:meth:`FrameShader.shadow_rays` answers, None
    for none): origins shared by runs of rays (the lights' layout) are spelled out to one per
    ray when there is more than one batch. Returns the batch or None."""
    given = [b for b in batches if b is not None]
    if not given:
        return None
    if len(given) == 1:
        return given[0]
    origins = [np.tile(b[0], (len(b[1]) // len(b[0]), 1)) for b in given]
    tfar = [np.broadcast_to(np.asarray(b[2], np.float32), (len(b[1]),)) for b in given]
    return (np.concatenate(origins), np.concatenate([b[1] for b in given]),
            np.concatenate(tfar))


class SidedFrame:
    """Fronts and backs (conventions §12): hits on the front of their triangle go to
    ``front``, those on its back (:meth:`Hits.facing_away`) to ``back`` — a frame of the
    back side's own transport, its hits' normals turned over (:meth:`Hits.subset`) — or are
    black when ``back`` is None (one-sided, as pbrt and Mitsuba shade a diffuse surface).
    front_normals : (F, 3) float32, the triangles' flat normals on their vertex normals' side.
    """

    def __init__(self, front, back, front_normals: np.ndarray):
        self.front, self.back = front, back
        self.front_normals = front_normals
        self.shadow_rays_per_hit = max(front.shadow_rays_per_hit,
                                       0 if back is None else back.shadow_rays_per_hit)
        self.warnings = list(getattr(front, "warnings", []))

    def radiance_bound(self) -> float:
        return max(self.front.radiance_bound(),
                   0.0 if self.back is None else self.back.radiance_bound())

    def shadow_rays(self, hits: Hits):
        # The front frame shades every hit (the backs' values are then replaced): no copy of
        # the chunk for its fronts, at the price of the few backs' wasted work.
        away = hits.facing_away(self.front_normals) if len(hits) else np.zeros(0, bool)
        front_rays = self.front.shadow_rays(hits)
        backs = None
        if self.back is not None and away.any():
            backs = hits.subset(away, back_side=True)
        batches = [front_rays, None if backs is None else self.back.shadow_rays(backs)]
        hits.scratch["sided"] = (away, backs, [0 if b is None else len(b[1]) for b in batches])
        return concat_rays(batches)

    def shade(self, hits: Hits, occluded: np.ndarray | None) -> np.ndarray:
        away, backs, (n_front, n_back) = hits.scratch.pop("sided")
        out = self.front.shade(hits, occluded[:n_front]
                               if occluded is not None and n_front else None)
        if not away.any():
            return out
        if backs is None:
            out[:, away] = 0.0                         # one-sided: a back radiates nothing
        else:
            out[:, away] = self.back.shade(backs, occluded[n_front:n_front + n_back]
                                           if occluded is not None and n_back else None)
        return out


class SumFrame:
    """The sum of frame shaders, e.g. an SH frame and the direct light of split-off lights
    (:class:`~prt_cli.render.lights.LightsFrame`): their shadow rays are traced in one batch
    and each part shades with the answers to its own rays."""

    def __init__(self, *parts, warnings=()):
        self.parts = [p for p in parts if p is not None]
        self.shadow_rays_per_hit = sum(p.shadow_rays_per_hit for p in self.parts)
        #: one-line messages for the render's result (e.g. light a transport cannot carry)
        self.warnings = list(warnings)

    def radiance_bound(self) -> float:
        return float(sum(p.radiance_bound() for p in self.parts))

    def shadow_rays(self, hits: Hits):
        batches = [p.shadow_rays(hits) for p in self.parts]
        hits.scratch["sum"] = [0 if b is None else len(b[1]) for b in batches]
        return concat_rays(batches)

    def shade(self, hits: Hits, occluded: np.ndarray | None) -> np.ndarray:
        counts = hits.scratch.pop("sum", [0] * len(self.parts))
        out = None
        start = 0
        for part, n in zip(self.parts, counts):
            answer = occluded[start:start + n] if occluded is not None and n else None
            start += n
            vals = part.shade(hits, answer)
            out = vals if out is None else out + vals
        return out

