"""What every environment-map layout provides (:class:`Layout`), and a :class:`Region` of pixels.

Each layout of conventions §3 is one object that fills the same slots, so that everything a
layout does — which image sizes it accepts, where its pixels look, how much of the sphere
each covers, how a direction finds its pixel and how the map is projected — lives in one
module (:mod:`.latlong`, :mod:`.angular`, :mod:`.cube`), and the code that uses maps
(:class:`~.load.EnvMap`, loading, validation, projection) never asks which layout it has.

A map's pixels come in regions: the one image of a lat-long or angular map, the six faces of a
cube (views into the image for a cross). A :class:`Region` is a writable view of its pixels
with their geometry, so that code can find pixels (bright lights, invalid values) by direction
and solid angle and change them in place; the map is then simply projected again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..errors import InputError

if TYPE_CHECKING:  # (annotations only: the concrete types build on this module)
    from .cube import Face
    from .load import EnvMap

#: A texture sampler of :mod:`prt_cli.texture` (``bilinear`` or ``nearest``).
Sampler = Callable[..., np.ndarray]


@dataclass
class Region:
    """One array of a map's pixels and the geometry of each pixel.

    ``pixels`` (H, W, 3) float32 linear radiance, a *view* into the map (writing it changes
    the map); ``source`` the file it came from (for messages); ``used`` (H, W) bool, the
    pixels that carry radiance (None: all of them; the angular map leaves the corners
    outside its disc unused); ``face`` the cube :class:`~.cube.Face` it is, if any.
    """

    pixels: np.ndarray
    source: str
    layout: Layout
    face: Face | None = None
    used: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) in pixels."""
        return self.pixels.shape[:2]

    def directions(self, rows: slice = slice(None), cols: slice = slice(None)) -> np.ndarray:
        """Pixel-centre world directions of ``rows`` × ``cols``, (k, j, 3) float64, unit (each
        pixel's direction is the same whatever block it is computed in)."""
        return self.layout.directions(self, rows, cols)

    def solid_angles(self, rows: slice = slice(None)) -> np.ndarray:
        """Exact solid angle of each pixel of ``rows``, (k, W) float64 steradians (0 where
        unused), possibly a read-only view. Over all regions of a map they sum to 4π."""
        return self.layout.solid_angles(self, rows)


class Layout:
    """One layout of conventions §3: the slots every layout fills.

    ``name`` is its canonical name (one of :data:`~.layouts.LAYOUTS`), ``title`` the words
    messages and metadata use. Subclasses implement :meth:`directions`,
    :meth:`solid_angles`, :meth:`lookup` and :meth:`project`; the defaults below describe a
    layout stored as one image.
    """

    name: str = ""
    title: str = ""
    #: InputError text when an image's size does not fit (``{w}``, ``{h}``: its size).
    size_rule: str = ""

    def __repr__(self) -> str:
        return f"<layout {self.name}>"

    # ------------------------------------------------------------------ files and pixels

    def fits(self, width: int, height: int) -> bool:
        """Whether one image of width × height pixels can hold this layout."""
        return False

    def check_size(self, width: int, height: int, path) -> None:
        """Raise :class:`~prt_cli.errors.InputError` naming ``path`` unless :meth:`fits`."""
        if not self.fits(width, height):
            raise InputError(self.size_rule, path, w=width, h=height)

    def faces_in(self, image: np.ndarray, source: str) -> list:
        """The cube faces stored in one image (views into it), or [] for a non-cube layout."""
        return []

    def regions(self, env: EnvMap) -> list[Region]:
        """The map's pixel arrays, each a writable view with its geometry."""
        return [Region(env.image, env.path, self, used=self.used_mask(env))]

    def used_mask(self, env: EnvMap) -> np.ndarray | None:
        """(H, W) bool of the pixels that carry radiance, or None when all do."""
        return None

    def describe(self, env: EnvMap) -> str:
        return f"{self.title} {env.width}x{env.height}"

    # ------------------------------------------------------------------ geometry

    def directions(self, region: Region, rows: slice, cols: slice = slice(None)) -> np.ndarray:
        """See :meth:`Region.directions`."""
        raise NotImplementedError

    def solid_angles(self, region: Region, rows: slice) -> np.ndarray:
        """See :meth:`Region.solid_angles`."""
        raise NotImplementedError

    def lookup(self, env: EnvMap, dirs: np.ndarray, sampler: Sampler) -> np.ndarray:
        """Radiance along unit world directions ``dirs`` (N, 3) float64 → (N, 3) float32,
        sampled from the map's pixels with ``sampler``."""
        raise NotImplementedError

    # ------------------------------------------------------------------ projection

    def project(self, env: EnvMap, n_bands: int, rotation: np.ndarray | None) -> np.ndarray:
        """l_i = ∫ L(R⁻¹ω) Y_i(ω) dω, (n², 3) float64, exactly per pixel patch
        (:mod:`.projection`). ``n_bands`` is already checked; ``rotation`` is a (3, 3)
        rotation R or None."""
        raise NotImplementedError
