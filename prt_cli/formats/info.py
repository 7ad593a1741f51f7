"""What ``prt info`` shows: a description of any file prt writes, validated as it is read.

A prt ``.npz`` is read through its own loader (:mod:`.lighting`, :mod:`.transport`), so
``prt -q info FILE`` succeeds only for a file prt would accept; the description then lists every
member, the transport's kind (also for a version-1 file, where it follows from the shape) and the
lights of a lighting file, each with its direction as azimuth/elevation in prt's frame, its
radiance, solid angle and angular radius (conventions §7). A foreign ``.npz`` is listed as it is.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import sh
from .games202 import read_games202
from .lighting import LIGHTING_FORMAT, lighting_from_arrays, refuse_map
from .lighting_json import read_lighting_json
from ..paths import check_input
from .npz import read_npz, typed
from .transport import TRANSPORT_FORMAT, transport_from_arrays

Rows = list[tuple[str, str]]


def describe(path) -> tuple[str, Rows]:
    """Describe any file prt writes, for ``prt info``: (kind, [(key, value text), …]).

    kind is the ``format`` entry of a prt ``.npz`` (``"prt-lighting"``, ``"prt-transport"``),
    ``"npz"`` for a foreign ``.npz`` (no or an unknown ``format``; its arrays are still listed,
    and ``prt info`` then fails: it is not a prt file), ``"prt-lighting-json"``,
    ``"games202-light"``, ``"games202-transport"``, or an export to another tool:
    ``"threejs-probe"``, ``"filament-sh"``, ``"unity-sh"``, ``"babylon-sh"``, ``"gltf"``,
    ``"ply"`` (each lighting export also shows the coefficients converted back to prt's
    convention). A prt file that its loader refuses, and anything else, raises FormatError
    (InputError for a missing file).
    """
    p = check_input(path)
    ext = p.suffix.lower()
    if ext == ".exr" and p.is_file():
        described = _describe_texel_exr(p)
        if described is not None:
            return described
    if ext == ".obj":
        return _describe_obj(p)
    refuse_map(p)
    if ext == ".json":
        return _describe_json(p)
    if ext == ".txt":
        from .filament import is_filament_sh    # only here: it imports the exporter interface

        return _describe_filament(p) if is_filament_sh(p) else _describe_games202(p)
    if ext == ".glb":
        return _describe_glb(p)
    if ext == ".ply":
        return _describe_ply(p)
    data = read_npz(path)
    # A 'format' member that is not text (bytes, an array) is a damaged prt file: say so.
    fmt = typed(data, "format", "text", path)
    kind = fmt if fmt in (LIGHTING_FORMAT, TRANSPORT_FORMAT) else "npz"
    if kind == LIGHTING_FORMAT:
        lighting = lighting_from_arrays(data, path)
        shown = {k: v for k, v in data.items() if not k.startswith("lights_")}
        return kind, _describe_members(shown) + _describe_lights(lighting.lights,
                                                                 lighting.coeffs)
    if kind == TRANSPORT_FORMAT:
        transport = transport_from_arrays(data, path)
        shown = dict(data)
        if "kind" not in shown:
            shown["kind"] = np.array(f"{transport.kind} (version 1: from the array's shape)")
        rows = _describe_members(shown)
        if transport.per_texel:
            rows += _describe_atlas(transport)
        return kind, rows
    return kind, _describe_members(data)


def _describe_members(data: dict) -> Rows:
    """Arrays first, then the 0-d metadata, each alphabetically."""
    return [(k, _describe_array(data[k])) for k in sorted(data, key=lambda k: (data[k].ndim == 0, k))]


def _describe_atlas(transport) -> Rows:
    """The atlas of a per-texel transport (conventions §11): size, where its UVs came from,
    charts, coverage, gutters, texel density."""
    a = transport.arrays
    n = int(a["texel_rows"].shape[0])
    covered = int(np.count_nonzero(a["coverage"]))
    gutter = int(np.count_nonzero(a["texel_rows"] >= 0)) - covered
    meta = transport.meta
    source = {"mesh": "the mesh's own UVs", "xatlas": "xatlas"}.get(
        str(meta.get("atlas_source", "")), str(meta.get("atlas_source", "?")))
    charts = int(meta.get("atlas_charts", 0) or 0)
    rows = [("atlas", f"{n}x{n} texels from {source}" + (f", {charts} charts" if charts else "")),
            ("atlas coverage", f"{covered:,} texels covered ({100 * covered / n ** 2:.1f} %), "
                               f"{gutter:,} gutter texels beside them")]
    density = meta.get("texels_per_unit")
    if density is not None:
        rows.append(("atlas density", f"{float(density):.4g} texels per unit length (median "
                                      "over the surface)"))
    return rows


#: Rec. 709 luminance weights: a light's share of the map's energy is that of ∫ Y dω.
_LUMA = np.array([0.2126, 0.7152, 0.0722])


def _describe_lights(lights, coeffs: np.ndarray) -> Rows:
    """One block of rows per light. Its share of the map's energy (luminance) follows from the
    file alone: the rest of the map holds ∫ L dω = √(4π) coeffs[0] (conventions §5; no window
    changes band 0) and light k holds L_k Ω_k (conventions §7)."""
    rows = [("lights", str(len(lights)))]
    azel = lights.azimuth_elevation()
    radius = np.degrees(lights.half_angle)
    carried = lights.energy @ _LUMA
    total = float(np.sqrt(4.0 * np.pi) * coeffs[0] @ _LUMA + carried.sum())
    for k in range(len(lights)):
        d, rad = lights.direction[k], lights.radiance[k]
        name = f"light {k + 1}"
        rows += [
            (f"{name} direction", f"({d[0]:.6g}, {d[1]:.6g}, {d[2]:.6g}): azimuth "
                                  f"{azel[k, 0]:.4g}°, elevation {azel[k, 1]:.4g}°"),
            (f"{name} radiance", f"({rad[0]:.6g}, {rad[1]:.6g}, {rad[2]:.6g})"),
            (f"{name} solid angle", f"{lights.solid_angle[k]:.6g} sr, angular radius "
                                    f"{radius[k]:.4g}° ({2 * radius[k]:.4g}° across)"),
            (f"{name} energy", f"{carried[k]:.6g} (luminance x sr): "
                               + (f"{carried[k] / total:.1%} of the map's" if total > 0
                                  else "the map's only")),
        ]
    return rows


def _describe_array(a: np.ndarray) -> str:
    if a.ndim == 0:
        v = a.item()
        return f"{v:.6g}" if isinstance(v, float) else str(v)
    if a.size <= 9:
        return np.array2string(a, precision=6, separator=", ").replace("\n", "")
    text = f"{a.dtype} {tuple(a.shape)}"
    if a.dtype.kind in "fiu" and a.size:
        finite = np.isfinite(a) if a.dtype.kind == "f" else np.ones(a.shape, bool)
        if finite.any():
            text += f", range [{a[finite].min():.6g}, {a[finite].max():.6g}]"
        if not finite.all():
            text += f", {int((~finite).sum())} NaN/Inf values"
    return text


def _describe_value(v) -> str:
    """A JSON value: as an array when it is numbers or text, else as compact JSON."""
    try:
        a = np.asarray(v)
    except (ValueError, OverflowError):
        a = None
    if a is None or a.dtype == object:
        text = json.dumps(v, separators=(",", ":"))
        return text if len(text) <= 80 else text[:77] + "..."
    return _describe_array(a)


def _describe_json(p: Path) -> tuple[str, Rows]:
    from ._text import load_json
    from .babylon import BABYLON_FORMAT, read_babylon_sh
    from .threejs import read_threejs_probe
    from .unity import UNITY_FORMAT, read_unity_sh

    doc = load_json(p)
    fmt = doc.get("format") if isinstance(doc, dict) else None
    if isinstance(doc, dict) and "object" in doc and "metadata" in doc:
        coeffs, doc = read_threejs_probe(p)
        prt = (doc["object"].get("userData") or {}).get("prt", {})
        rows = [("format", "three.js LightProbe (Object JSON "
                 f"{doc['metadata'].get('version')}, for THREE.ObjectLoader)"),
                ("sh", _describe_array(np.array(doc["object"]["sh"]).reshape(9, 3))),
                ("intensity", str(doc["object"].get("intensity", 1))),
                ("equirect", str(bool(prt.get("equirect"))))]
        return "threejs-probe", rows + [("coeffs (prt)", _describe_array(coeffs))]
    if fmt == UNITY_FORMAT:
        coeffs, doc = read_unity_sh(p)
        rows = [("format", "Unity SphericalHarmonicsL2 (prt export)"),
                ("coefficients", _describe_array(np.array(doc["coefficients"]).reshape(3, 9)))]
        rows += [(k, _describe_array(np.array(doc[k]))) for k in doc if k.startswith("unity_SH")]
        return "unity-sh", rows + [("coeffs (prt)", _describe_array(coeffs))]
    if fmt == BABYLON_FORMAT:
        coeffs, doc = read_babylon_sh(p)
        rows = [("format", "Babylon SphericalHarmonics / SphericalPolynomial (prt export)"),
                ("harmonics", _describe_array(np.array(doc["harmonics"])))]
        return "babylon-sh", rows + [("coeffs (prt)", _describe_array(coeffs))]
    coeffs, doc = read_lighting_json(p)
    rows = [("coeffs", _describe_array(coeffs))]
    rows += [(k, _describe_value(v)) for k, v in sorted(doc.items()) if k != "coeffs"]
    return "prt-lighting-json", rows


def _describe_games202(p: Path) -> tuple[str, Rows]:
    kind, values, n_vertices = read_games202(p)
    if kind == "light":
        bands = sh.bands_from_coeffs(values.shape[0])
        return "games202-light", [("format", "GAMES202 light.txt (OpenGL cube-map frame)"),
                                  ("coeffs", _describe_array(values)), ("bands", str(bands))]
    bands = sh.bands_from_coeffs(values.shape[1])
    return "games202-transport", [
        ("format", "GAMES202 transport.txt (x pi, per face corner)"),
        ("n_vertices", str(n_vertices)), ("n_faces", str(values.shape[0] // 3)),
        ("bands", str(bands)), ("transport", _describe_array(values))]


def _describe_filament(p: Path) -> tuple[str, Rows]:
    from .filament import read_filament_sh

    coeffs, stored = read_filament_sh(p)
    return "filament-sh", [("format", "Filament sh.txt (cmgen: pre-scaled irradiance, E/pi)"),
                           ("sh", _describe_array(stored)),
                           ("coeffs (prt)", _describe_array(coeffs))]


def _describe_glb(p: Path) -> tuple[str, Rows]:
    from .gltf import read_glb

    doc, binary = read_glb(p)
    rows = [("format", f"glTF {doc.get('asset', {}).get('version', '?')} binary"),
            ("generator", str(doc.get("asset", {}).get("generator", "")))]
    if doc.get("extensionsUsed"):
        rows.append(("extensions", ", ".join(doc["extensionsUsed"])))
    for k, m in enumerate(doc.get("meshes", [])):
        for prim in m.get("primitives", []):
            attrs = prim.get("attributes", {})
            acc = doc.get("accessors", [])
            n_v = acc[attrs["POSITION"]]["count"] if "POSITION" in attrs else 0
            n_f = acc[prim["indices"]]["count"] // 3 if "indices" in prim else n_v // 3
            rows.append((f"mesh {k}", f"{n_v} vertices, {n_f} triangles"))
            rows.append((f"mesh {k} attributes", ", ".join(attrs)))
        t = (m.get("extras") or {}).get("prt", {}).get("transport")
        if t:
            rows.append((f"mesh {k} transport", f"{t.get('kind')}, {t.get('bands')} bands, "
                         f"fingerprint {t.get('fingerprint')}"))
    ext = doc.get("extensions", {})
    lights = ext.get("KHR_lights_punctual", {}).get("lights", [])
    if lights:
        rows.append(("KHR_lights_punctual", f"{len(lights)} light(s): " + ", ".join(
            f"{lt.get('type')} intensity {lt.get('intensity', 1):.6g}" for lt in lights)))
    for lt in ext.get("EXT_lights_image_based", {}).get("lights", []):
        rows.append(("EXT_lights_image_based",
                     f"{len(lt.get('specularImages', []))} specular mips from "
                     f"{lt.get('specularImageSize')}², irradiance SH (9 x 3)"))
    for scene in doc.get("scenes", []):
        lit = (scene.get("extras") or {}).get("prt", {}).get("lighting")
        if lit:
            rows.append(("lighting (prt)", _describe_array(np.array(lit["coeffs"]))))
    return "gltf", rows


def _describe_texel_exr(p: Path) -> tuple[str, Rows] | None:
    """A per-texel export's float image (its header says so, :data:`.lightmap.CONTENT_ATTRIBUTE`),
    or None for any other EXR (an environment map, which ``prt info`` refuses as such)."""
    from ..errors import FormatError
    from ..imageio import image_header
    from .lightmap import CONTENT_ATTRIBUTE, LIGHTMAP_CONTENT, TRANSPORT_CONTENT

    header = image_header(p)
    content = header["attributes"].get(CONTENT_ATTRIBUTE)
    if content not in (LIGHTMAP_CONTENT, TRANSPORT_CONTENT):
        return None
    names = header["channel_names"]
    rows = [("format", f"OpenEXR, {header['width']}x{header['height']} texels, "
                       f"{len(names)} float channels")]
    if content == LIGHTMAP_CONTENT:
        rows.append(("holds", "the exit radiance of a white surface per atlas texel (linear "
                              "RGB; gutters filled): multiply by the albedo (conventions §11)"))
        return "prt-lightmap", rows
    per_channel = bool(names) and names[0] == "R0"
    n = len(names) // (3 if per_channel else 1)
    try:
        bands = sh.bands_from_coeffs(n)
    except ValueError:
        raise FormatError("a per-texel transport image with {n} coefficients, not a square "
                          "number", p, n=n) from None
    rows.append(("holds", f"per-texel transport, {bands} bands ({n} coefficients"
                          f"{' per colour channel' if per_channel else ''}): exit radiance = "
                          "albedo · Σ_i coeffs[i] · T_i (conventions §5, §11)"))
    rows.append(("channels", f"{names[0]} … {names[-1]}"))
    return "prt-texel-transport", rows


def _describe_obj(p: Path) -> tuple[str, Rows]:
    """An OBJ (a per-texel export writes one with the atlas UVs): read as prt bakes it."""
    from ..meshio import load_mesh

    m = load_mesh(p)
    rows = [("vertices", str(m.n_vertices)), ("faces", str(m.n_faces)),
            ("normals", m.normals_source),
            ("UVs", "per face corner" if m.corner_uv is not None else "none"),
            ("texture", "yes" if m.texture is not None else "none"),
            ("albedo", m.albedo_source)]
    rows += [("warning", w) for w in m.warnings]
    return "obj", rows


def _describe_ply(p: Path) -> tuple[str, Rows]:
    from .ply import read_ply_header

    lines, counts = read_ply_header(p)
    props = [ln.split()[-1] for ln in lines if ln.startswith("property") and "list" not in ln]
    rows = [("format", next((ln[7:] for ln in lines if ln.startswith("format ")), "PLY")),
            ("vertices", str(counts.get("vertex", 0))), ("faces", str(counts.get("face", 0))),
            ("vertex properties", ", ".join(props[:12]) + (f", … ({len(props)} in all)"
                                                            if len(props) > 12 else ""))]
    rows += [("comment", ln[8:]) for ln in lines if ln.startswith("comment ")]
    return "ply", rows
