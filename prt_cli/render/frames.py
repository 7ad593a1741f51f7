"""Turntables and their outputs: the spin of the light, frame names, contact sheets, GIF
timing, and all-or-nothing writing of every frame."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Iterable

import numpy as np

from ..atomic import StagedFiles, sigint_deferred
from ..errors import ParameterError, PrtError
from ..rotation import rotation_from_axis_angle
from .settings import check_exposure, parse_spin_axis

if TYPE_CHECKING:
    from .renderer import RenderResult

#: Extensions that cannot store an alpha channel (a transparent background loses it).
NO_ALPHA_EXTENSIONS = (".jpg", ".jpeg", ".hdr", ".pfm")


def turntable_rotations(frames: int, spin_axis="y", rotation=None) -> list[np.ndarray]:
    """The lighting rotation of each frame of a light turning through 360° about ``spin_axis``.

    Frame k uses Spin(360°·k/frames) · ``rotation`` (the user's rotation first, then the spin
    about the world axis), so frame ``frames`` would equal frame 0 and the loop is seamless.
    spin_axis : ``"x"``, ``"y"``, ``"z"`` (optionally signed) or a (3,) vector. rotation :
    (3, 3) or None. Returns ``frames`` (3, 3) float64 rotations (conventions §4).
    """
    if int(frames) != frames or frames < 1:
        raise ParameterError("{frames} must be a whole number ≥ 1, got {got}", got=frames)
    axis = parse_spin_axis(spin_axis)
    R0 = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
    return [rotation_from_axis_angle(axis, 360.0 * k / frames) @ R0 for k in range(int(frames))]


def orbit_cameras(camera, frames: int, spin_axis="y", pivot=None) -> list:
    """The cameras of an orbit turntable: ``camera`` turned through 360° about ``spin_axis``
    through ``pivot`` (default: the point it looks at, ``camera.target``), frame k by
    360°·k/frames, so frame ``frames`` would equal frame 0; the lighting stays. Returns
    ``frames`` :class:`~.camera.Camera` s."""
    from .camera import Camera

    if pivot is None:
        pivot = camera.target if camera.target is not None else camera.origin + camera.forward
    p = np.asarray(pivot, dtype=np.float64)
    return [Camera(p + R @ (camera.origin - p), R @ camera.forward, R @ camera.right,
                   R @ camera.up, camera.fov, p)
            for R in turntable_rotations(frames, spin_axis)]     # the light's spins


def frame_paths(output, frames: int) -> list:
    """Output names of a turntable: ``out.png`` → ``out_0000.png`` … (one frame: ``out.png``)."""
    p = Path(output)
    if frames == 1:
        return [p]
    return [p.with_name(f"{p.stem}_{k:04d}{p.suffix}") for k in range(frames)]


def contact_sheet(frames: list, columns: int | None = None) -> np.ndarray:
    """Tile equally sized (H, W, C) frames into a grid, row-major: (rows·H, cols·W, C).

    Missing cells of the last row stay 0 (black, or transparent with alpha).
    """
    n = len(frames)
    cols = columns or int(math.ceil(math.sqrt(n)))
    rows = int(math.ceil(n / cols))
    h, w, c = frames[0].shape
    sheet = np.zeros((rows * h, cols * w, c), dtype=frames[0].dtype)
    for k, f in enumerate(frames):
        r, q = divmod(k, cols)
        sheet[r * h:(r + 1) * h, q * w:(q + 1) * w] = f
    return sheet


def gif_frame_ms(frames: int) -> int:
    """Milliseconds per GIF frame: a 360° turn in about 3 s, 20–100 ms a frame."""
    return int(min(100, max(20, round(3000 / max(frames, 1)))))


@dataclass(frozen=True)
class WrittenFrames:
    """What :func:`write_frames` did: ``seconds`` spent encoding and writing, the stops the
    display outputs were shown at (``ev``) and, when they were chosen automatically, the
    :class:`~prt_cli.render.exposure.Exposure` that chose them (else None)."""

    seconds: float
    ev: float
    auto: object = None


def write_frames(results: Iterable[RenderResult], paths, *, alpha: bool = False,
                 exposure=0.0, tonemap: str = "aces", gif_path=None,
                 sheet_path=None, on_result=None) -> WrittenFrames:
    """Write rendered frames (and optionally a GIF and a contact sheet), all or nothing.

    results : frames in order (e.g. :meth:`Renderer.turntable`), one per entry of ``paths``.
    alpha : keep the alpha channel (``--background transparent``; formats without alpha drop
    it). exposure : stops, or ``"auto"`` (:mod:`~prt_cli.render.exposure`: chosen from the
    first frame's mesh pixels and kept for every frame, so a turntable does not flicker);
    8-bit outputs (PNG, JPG, the GIF and the sheet) show 2^EV × the radiance through
    ``tonemap`` (:func:`prt_cli.imageio.write_image`); float outputs hold the radiance,
    scaled by an explicit exposure only. on_result(k, result) is called before frame k is
    written (warnings, timings, progress).

    Everything goes to hidden temporaries first (:class:`StagedFiles`) and is renamed into
    place only after the last frame succeeded: an exception or Ctrl-C anywhere leaves the
    folder as it was. Returns :class:`WrittenFrames`.
    """
    from .. import imageio
    from .exposure import image_exposure, is_auto

    paths = [Path(p) for p in paths]
    auto = is_auto(exposure)
    ev = 0.0 if auto else check_exposure(exposure)
    chosen = None
    t_write = 0.0
    display = []
    keep_display = gif_path is not None or sheet_path is not None
    count = 0
    with StagedFiles() as staged:
        for k, res in enumerate(results):
            if k >= len(paths):
                raise ValueError(f"more frames than the {len(paths)} output paths")
            if on_result is not None:
                on_result(k, res)
            if auto and chosen is None:
                chosen = image_exposure(res.image, res.hit_fraction, tonemap=tonemap)
                ev = chosen.ev
            tw = time.perf_counter()
            img = res.image if alpha else res.image[:, :, :3]
            shown = paths[k].suffix.lower() in imageio.DISPLAY_EXTENSIONS
            if not shown and not auto and ev != 0.0:
                img = _scaled(img, ev)
            with sigint_deferred():
                try:
                    imageio.write_image(staged.temp(paths[k]), img, exposure=ev if shown else 0.0,
                                        tonemap=tonemap)
                except PrtError as exc:       # name the frame, not its hidden temporary
                    exc.path = str(paths[k])
                    raise
            if keep_display:
                display.append(imageio.encode_display(res.image if alpha else res.image[:, :, :3],
                                                      exposure=ev, tonemap_kind=tonemap))
            t_write += time.perf_counter() - tw
            count += 1
        if count != len(paths):
            raise ValueError(f"{count} frames for {len(paths)} output paths")
        tw = time.perf_counter()
        if gif_path is not None:
            from PIL import Image

            ims = [Image.fromarray(np.ascontiguousarray(d[:, :, :3])) for d in display]
            ims[0].save(staged.temp(gif_path), format="GIF", save_all=True,
                        append_images=ims[1:], duration=gif_frame_ms(len(ims)), loop=0)
        if sheet_path is not None:
            from PIL import Image

            Image.fromarray(contact_sheet(display)).save(staged.temp(sheet_path), format="PNG")
        t_write += time.perf_counter() - tw
    return WrittenFrames(t_write, ev, chosen)


def _scaled(img: np.ndarray, ev: float) -> np.ndarray:
    """Colour × 2^ev (alpha kept), in float32, saturating at float32's range rather than Inf."""
    from ..conventions import FLOAT32_MAX

    out = np.array(img, dtype=np.float32)
    with np.errstate(over="ignore"):
        out[:, :, :3] = np.minimum(out[:, :, :3] * np.float32(2.0 ** ev), np.float32(FLOAT32_MAX))
    return out
