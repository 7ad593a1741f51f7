"""What the viewer shows, gathered from prt's own objects into one :class:`~.data.ViewData`.

:func:`build_view_data` takes the same inputs as ``prt render`` — the resolved
:class:`~prt_cli.render.Surface` (albedo chosen exactly as the renderer chooses it), transports,
lightings, the camera and the display settings — and lays them out for WebGL2: vertex arrays,
one texture array per transport (:class:`~.data.TextureLayout`), the albedo texture, the
lat-long background, and a JSON header holding the lightings and the first view.

What the page computes from them is what :class:`~prt_cli.render.DiffuseShader` computes
(conventions §5): per vertex Σ_i l_i T_v,i (l the rotated lighting, the first
min(n_light, n_transport)² terms, per channel for a ``diffuse-rgb`` transport), times the vertex
albedo or — with a texture — times the albedo looked up per pixel; Gouraud interpolation.

With lights split off the map (conventions §7) the page adds their direct light per pixel
(shadow-mapped, unshadowed for an ``unshadowed`` bake), and — for a transport that keeps its
direct part T⁰ — their bounce light through the indirect part, exactly as the shader does:

    Σ_i (l_i + l_L,i) T_v,i − Σ_i l_L,i T⁰_v,i,

l_L the lights' own SH (:meth:`~prt_cli.lights.Lights.sh`, computed here once in the lighting's
frame, float64) rotated in the page with the same exact SH rotation as l. Which of these applies
to a transport is asked of prt render's own shader (:func:`~prt_cli.render.make_shader`), so the
two cannot disagree.

A glossy transport adds what :class:`~prt_cli.render.glossy.GlossyShader` adds — the glossy
term ks Σ ρ_l Y(r)·(M_p l) per pixel and the lights' highlights — from the data of
:mod:`.glossy`, with the lobe (specular colour, exponent, defaults and notes) of prt render's
own shader built with the same options.
"""

from __future__ import annotations

import os

import numpy as np

from ..conventions import MAX_BANDS
from ..errors import ParameterError
from ..imageio import linear_to_srgb
from ..texture import split_uv_seams  # noqa: F401  (re-exported: the viewer draws per-corner UVs)
from .data import (DATA_VERSION, MAX_ENV_WIDTH, MAX_VIEW_LIGHTS, TextureLayout, TransportArray,
                   ViewData, json_floats, transport_stride)
from .glossy import glossy_entry
from .texel import texel_entry

#: A texture is stored as 8-bit sRGB (4 B/texel, decoded by the GPU) when that reproduces it
#: to within this much (an 8-bit sRGB source decoded by prt round-trips to ~1e-7); otherwise
#: as float16 (11-bit mantissa: ≤ 2.5e-4 relative, below a tenth of an 8-bit display step).
SRGB8_ROUND_TRIP = 1e-6


def texture_array(texture: np.ndarray) -> tuple[np.ndarray, str]:
    """The albedo texture as the page uploads it: (H, W, 4) uint8 sRGB (``"srgb8"``) when
    8 bits reproduce it (:data:`SRGB8_ROUND_TRIP`), else (H, W, 4) float16 linear."""
    from ..imageio import srgb_to_linear

    t = np.clip(np.asarray(texture, dtype=np.float32)[:, :, :3], 0.0, 1.0)
    codes = np.rint(linear_to_srgb(t) * 255.0).astype(np.uint8)
    back = srgb_to_linear(codes.astype(np.float32) / np.float32(255.0))
    alpha = np.full(t.shape[:2] + (1,), 255, dtype=np.uint8)
    if float(np.max(np.abs(back - t), initial=0.0)) <= SRGB8_ROUND_TRIP:
        return np.concatenate([codes, alpha], axis=2), "srgb8"
    return np.concatenate([t, np.ones(t.shape[:2] + (1,), np.float32)], axis=2).astype(
        np.float16), "float16"


def latlong_background(env) -> np.ndarray:
    """The ``--background env`` map as a lat-long (H, W, 3) float32 (conventions §3).

    A lat-long up to :data:`~.data.MAX_ENV_WIDTH` wide is kept pixel for pixel, so the page's
    bilinear lookup is ``prt render``'s own; wider ones are reduced by an integer factor (a box
    filter when it divides the size, else bilinear), other layouts resampled (bilinear) to a
    lat-long of about their resolution.
    """
    from ..envmap import envmap_to_latlong

    if env.layout == "latlong":
        h, w = env.image.shape[:2]
        if w <= MAX_ENV_WIDTH:
            return np.ascontiguousarray(env.image[:, :, :3], dtype=np.float32)
        k = -(-w // MAX_ENV_WIDTH)
        return envmap_to_latlong(env, w // k, max(1, h // k))
    side = max(env.width, env.height)
    width = int(min(MAX_ENV_WIDTH, max(256, 2 * side))) // 2 * 2
    return envmap_to_latlong(env, width, width // 2)


def _name(path) -> str:
    return os.path.basename(str(path)) if path is not None else "(memory)"


def side_entry(shader, values, name: str) -> tuple[dict, list]:
    """Header entry and texel arrays of one side of a diffuse transport (its front, or the
    back of a two-sided bake): the transport ``values`` (rows, n²[, 3]) and what the split-off
    lights' bounce light goes through there, as prt render's shader of that side takes it
    (:meth:`~prt_cli.render.DiffuseShader.vertex_light`): the indirect part at more bands,
    ``lights_indirect`` (rows, L[, 3]), when the side has it, else T − T⁰ when it keeps its
    direct part T⁰ (``direct``, mono), else nothing. name : the arrays' name stem.

    shader : that side's :class:`~prt_cli.render.DiffuseShader` (None: a bare array, or a
    glossy kind's diffuse part, whose lights add no bounce light)."""
    t = np.asarray(values)
    per_channel = t.ndim == 3
    n_coeffs = int(t.shape[1])
    layout = TextureLayout.for_vertices(int(t.shape[0]), transport_stride(n_coeffs, per_channel))
    entry = {"array": name, "layout": layout.to_json(), "direct": None,
             "lights_indirect": None}
    arrays = [(name, TransportArray(t, layout))]
    indirect = getattr(shader, "lights_indirect", None)
    direct = getattr(shader, "direct", None)
    if indirect is not None:
        ind = np.asarray(indirect)
        width = int(ind.shape[1])
        lay = TextureLayout.for_vertices(int(ind.shape[0]),
                                         transport_stride(width, ind.ndim == 3))
        entry["lights_indirect"] = {"array": f"{name}_lights_indirect", "layout": lay.to_json(),
                                    "coeffs": width, "bands": int(round(width ** 0.5))}
        arrays.append((f"{name}_lights_indirect", TransportArray(ind, lay)))
    elif direct is not None:
        t0 = np.asarray(direct)
        lay = TextureLayout.for_vertices(int(t0.shape[0]), transport_stride(n_coeffs, False))
        entry["direct"] = {"array": f"{name}_direct", "layout": lay.to_json()}
        arrays.append((f"{name}_direct", TransportArray(t0, lay)))
    return entry, arrays


def transport_entry(transport, path, index: int, shader=None) -> tuple[dict, list]:
    """Header entry and texel arrays [(name, array)] of one transport: its diffuse part
    (``transport``) with what the lights' bounce light goes through (:func:`side_entry`),
    and — for a two-sided bake — the same of its back (``back``, conventions §12). A glossy
    kind's glossy part is :func:`.glossy.glossy_entry`'s (``build_view_data`` adds it).

    shader : prt render's shader of the transport (:func:`~prt_cli.render.make_shader`), which
    says how split-off lights combine with it and whether its backs have a transport of their
    own; None for a bare array (no lights terms, black backs).
    """
    t = np.asarray(getattr(transport, "transport", transport))
    per_channel = t.ndim == 3
    n_coeffs = int(t.shape[1])
    bands = int(round(n_coeffs ** 0.5))
    meta = getattr(transport, "meta", {}) or {}
    kind = str(getattr(transport, "kind", "diffuse-rgb" if per_channel else "diffuse"))
    extra = shown_parts(transport)
    bounce = bool(getattr(shader, "lights_bounce", False))
    warnings = list(shader.lights_warnings()) if hasattr(shader, "lights_warnings") else []
    diffuse = shader if hasattr(shader, "vertex_light") else None
    front, arrays = side_entry(diffuse, t, f"transport{index}")
    back = getattr(diffuse, "back", None)
    back_entry = None
    if back is not None:
        back_entry, more = side_entry(back, back.transport, f"back{index}")
        arrays += more
    indirect = front["lights_indirect"]
    entry = {
        "name": _name(path), "kind": kind, "mode": str(meta.get("mode", "") or ""),
        "bands": bands, "coeffs": n_coeffs, "per_channel": per_channel,
        "array": front["array"], "layout": front["layout"],
        # Members the page does not draw (none of prt's kinds today: a glossy kind's glossy
        # part is drawn, its entry ``glossy``).
        "shown": "diffuse part" if extra else "all",
        "glossy": None,
        # Split-off lights (conventions §7), as prt render's shader combines them:
        # shadowed or not, and whether their bounce light goes through T − T⁰ or through
        # the indirect part at more bands (``bands``: the lights' SH it takes).
        "lights": {"shadowed": bool(getattr(shader, "lights_shadowed", True)),
                   "bounce": bounce,
                   "bands": int(getattr(shader, "lights_sh_bands", bands)) if bounce else 0,
                   "note": ("the lights' bounce light is left out: this interreflected "
                            "transport keeps no direct part (bake it again)") if warnings else "",
                   "warnings": warnings},
        "direct": front["direct"],
        "lights_indirect": indirect,
        # The backs (conventions §12): a two-sided bake's own transport, else black.
        "back": back_entry,
        "back_warnings": list(getattr(diffuse, "one_sided_warnings", []) or []),
        # A per-texel kind's atlas (conventions §11, :mod:`.texel`), None per vertex.
        "texel": None,
    }
    return entry, arrays


#: The members of a transport file the page draws: the diffuse part, its direct part T⁰ and
#: its indirect part at more bands, a two-sided bake's backs with theirs, a glossy kind's
#: visibility or its CPCA (conventions §8), and a per-texel kind's atlas (§11).
DRAWN_MEMBERS = frozenset({"transport", "direct", "lights_indirect", "back", "back_direct",
                           "back_lights_indirect", "visibility", "cpca_mean", "cpca_basis",
                           "cpca_weights", "cpca_cluster", "texel_rows", "coverage",
                           "atlas_uv"})


def shown_parts(transport) -> list:
    """Members of a transport beyond what the page draws (:data:`DRAWN_MEMBERS`): none for
    the kinds prt bakes today."""
    return sorted(set(getattr(transport, "arrays", None) or {}) - DRAWN_MEMBERS)


def lighting_entry(lighting, path, sh_bands: int = 0) -> dict:
    """Header entry of one lighting: coefficients (n², 3) and its split-off lights, with the
    lights' own SH (``lights_sh``, max(n, ``sh_bands``)² × 3 float64, in the lighting's frame:
    the page rotates it with the coefficients) for the SH background and the bounce light."""
    c = np.asarray(getattr(lighting, "coeffs", lighting), dtype=np.float64)
    if c.ndim == 1:
        c = np.repeat(c[:, None], 3, axis=1)
    lights = getattr(lighting, "lights", None)
    n_lights = 0 if lights is None else len(lights)
    if n_lights > MAX_VIEW_LIGHTS:
        raise ParameterError("has {n} lights; the viewer shadows at most {hi} in real time",
                             path, n=n_lights, hi=MAX_VIEW_LIGHTS)
    bands = int(round(c.shape[0] ** 0.5))
    entry = {"name": _name(path), "bands": bands,
             "coeffs": json_floats(c.astype(np.float32)), "lights": [], "lights_sh": None,
             "env": None}
    for k in range(n_lights):
        entry["lights"].append({
            "direction": json_floats(lights.direction[k]),
            "radiance": json_floats(np.asarray(lights.radiance[k], np.float32)),
            "solid_angle": float(np.float32(lights.solid_angle[k]))})
    if n_lights:
        entry["lights_sh"] = json_floats(lights.sh(min(MAX_BANDS, max(bands, int(sh_bands)))))
    return entry


def face_agreement(surface) -> np.ndarray:
    """(F,) bool: whether each triangle's winding agrees with its front — its flat normal
    (cross product of its edges) already on the side its vertex normals point to
    (:func:`prt_cli.meshio.topology.front_normals`, conventions §12). A GPU tells a fragment
    only which way its triangle is wound on screen (``gl_FrontFacing``, counter-clockwise);
    the fragment is on the triangle's front exactly when that equals this flag."""
    v = np.asarray(surface.vertices, dtype=np.float64)
    f = np.asarray(surface.faces, dtype=np.int64)
    geo = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    # the side front_normals turns the flat normal to: the vertex normals' (a degenerate
    # triangle, whose flat normal is zero, agrees)
    corners = np.asarray(surface.normals, dtype=np.float64)[f].sum(axis=1)
    side = np.einsum("fk,fk->f", geo, corners)
    return side >= 0.0


def split_provoking(vid, uv, index, agree, n_vertices: int):
    """Drawn vertices with a per-triangle flag: the triangles' ``agree`` (F,) bool carried by
    their last corner — the provoking vertex, whose value a GLSL ``flat`` output takes in
    WebGL2 — so that a triangle whose flag differs from its last vertex's gets a copy of that
    vertex (the same position, normal, UV and transport row) carrying its own.

    vid : (V',) drawn vertex → transport row, or None (V' = n_vertices, the identity);
    uv : (V', 2) or None; index : (F, 3) drawn vertices. Returns (vid, uv, index, agree per
    drawn vertex (V'', ) float32)."""
    index = np.array(index, dtype=np.uint32)
    drawn = int(index.max()) + 1 if index.size else 0
    drawn = max(drawn, n_vertices if vid is None else len(vid))
    rows = np.arange(drawn, dtype=np.uint32) if vid is None else np.asarray(vid, np.uint32)
    need = ~np.asarray(agree, dtype=bool)
    copies, which = np.unique(index[need, 2], return_inverse=True)
    index[need, 2] = drawn + which.astype(np.uint32)
    out = np.concatenate([np.ones(drawn, np.float32), np.zeros(len(copies), np.float32)])
    vid = np.concatenate([rows, rows[copies]])
    if uv is not None:
        uv = np.concatenate([uv, np.asarray(uv)[copies]])
    return vid, uv, index, out


def build_view_data(surface, transports, lightings, *, camera, width: int, height: int,
                    exposure: float = 0.0, tonemap: str = "clamp", rotation=None,
                    background=None, env=None, target=None, up=None, mesh_path=None,
                    rotation_text: str = "", envs=None, shading: dict | None = None
                    ) -> ViewData:
    """The data file of a viewer site.

    surface : :class:`~prt_cli.render.Surface` (from a :class:`~prt_cli.render.Renderer`, so
    the albedo is resolved exactly as for ``prt render``). transports : [(Transport, path)],
    each already checked against the mesh. lightings : [(Lighting, path)]. camera :
    :class:`~prt_cli.render.Camera` of the first view; width, height : canvas pixels.
    exposure (stops), tonemap (:data:`~prt_cli.imageio.TONEMAPS`), rotation (3, 3) or None,
    background : :class:`~prt_cli.render.Background`; env : the
    :class:`~prt_cli.envmap.EnvMap` shown by the ``env`` background for every lighting; envs :
    a map per lighting (aligned with ``lightings``, None where it has none of its own: the map
    it was projected from), shown by the ``env`` background while that lighting is. target : the point the
    orbit turns about (default: the point of the view ray nearest the bounding sphere's
    centre); up : the world up the orbit keeps (default: the camera's image up).
    rotation_text : the ``--rotate`` text, shown by the page. shading : prt render's
    render-time options of the glossy kinds (``specular``, ``exponent``: the first view's lobe,
    defaults resolved per transport as prt render resolves them).
    """
    from ..render import bounding_sphere

    if not transports:
        raise ParameterError("{transport} is required: at least one transport file")
    if not lightings:
        raise ParameterError("{light} is required: at least one lighting file")
    from ..raycast import local_frame

    data = ViewData({})
    faces = np.asarray(surface.faces, dtype=np.int64)
    vertices = np.asarray(surface.vertices, dtype=np.float64)
    # Positions relative to the frame prt traces in (prt_cli/raycast.py): float32 then resolves
    # a scene far from the world's origin (a survey at 1e4–1e6) as finely as a centred one,
    # where world coordinates would round its vertices, the camera's and the lights' matrices
    # by ~6e-8·|x| (speckled depth and shadow tests). The page moves its camera by the same
    # origin in float64 (JavaScript numbers) before it builds a matrix.
    frame_origin = local_frame(vertices)[0] if len(vertices) else np.zeros(3)
    normals = np.asarray(surface.normals, dtype=np.float32)
    vid = None
    uv = None
    if surface.textured and surface.corner_uv is not None:
        vid, uv, index = split_uv_seams(faces, surface.corner_uv)
    else:
        index = faces.astype(np.uint32)
        if surface.textured:
            uv = np.asarray(surface.uv, dtype=np.float32)
    agree = face_agreement(surface)
    winding = "agrees" if agree.all() else ("disagrees" if not agree.any() else "mixed")
    agree_drawn = None
    if winding == "mixed":
        vid, uv, index, agree_drawn = split_provoking(vid, uv, index, agree, len(vertices))
    rows = np.arange(len(vertices)) if vid is None else vid
    pos, nrm = vertices[rows] - frame_origin, normals[rows]
    data.add("position", pos, "<f4")
    data.add("normal", nrm, "<f4")
    data.add("index", index, "<u4")
    if vid is not None:
        data.add("vid", vid, "<u4")
    if agree_drawn is not None:
        data.add("agree", agree_drawn, "<f4")
    texture = None
    if surface.textured:
        data.add("uv", uv, "<f4")
        tex, fmt = texture_array(surface.texture)
        data.add("texture", tex)
        texture = {"array": "texture", "format": fmt, "width": int(tex.shape[1]),
                   "height": int(tex.shape[0])}
    else:
        data.add("albedo", np.asarray(surface.vertex_albedo, dtype=np.float32)[rows], "<f4")

    from ..render import make_shader

    t_entries = []
    added = set()
    atlases: dict = {}
    for k, (t, path) in enumerate(transports):
        glossy = str(getattr(t, "kind", "")).startswith("glossy")
        shader = make_shader(surface, t, shading if glossy else None, path=path)
        entry, arrays = transport_entry(t, path, k, shader)
        if getattr(t, "per_texel", False):
            entry["texel"], more = texel_entry(t, k, atlases, _name(path))
            arrays += more
        t_entries.append(entry)
        for name, a in arrays:
            data.add(name, a)
        if glossy:
            entry["glossy"], arrays = glossy_entry(t, shader, k, _name(path))
            for name, a in arrays:
                if name not in added:
                    data.add(name, a)
                    added.add(name)
    # the lights' SH at the most bands a transport sends it through (its lights_indirect's)
    most = max(max(e["bands"], e["lights"]["bands"]) for e in t_entries)
    l_entries = [lighting_entry(lt, path, most) for lt, path in lightings]

    own = list(envs or []) + [None] * (len(lightings) - len(envs or []))
    env_entry = None
    if background is not None and background.kind == "env":
        if env is None and own[0] is None:
            raise ParameterError("{background} env needs an environment map: pass {env}")
    if env is not None:
        img = latlong_background(env)
        data.add("env", img, "<f4")
        env_entry = {"array": "env", "width": int(img.shape[1]), "height": int(img.shape[0]),
                     "name": _name(getattr(env, "path", None))}
    added: dict = {}
    for k, m in enumerate(own):
        if m is None:
            continue
        if id(m) not in added:                 # one array per map, shared by its lightings
            img = latlong_background(m)
            data.add(f"env{k}", img, "<f4")
            added[id(m)] = {"array": f"env{k}", "width": int(img.shape[1]),
                            "height": int(img.shape[0]), "name": _name(getattr(m, "path", None))}
        l_entries[k]["env"] = added[id(m)]

    centre, radius = bounding_sphere(vertices)
    rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
    bg = background
    pivot = (camera.origin + camera.forward * _target_distance(camera, centre)
             if target is None else np.asarray(target, dtype=np.float64))
    data.header = {
        "format": "prt-view", "version": DATA_VERSION,
        "mesh": {"name": _name(mesh_path), "vertices": int(vertices.shape[0]),
                 "drawn_vertices": int(pos.shape[0]), "faces": int(faces.shape[0]),
                 "albedo": surface.albedo_mode, "split": vid is not None,
                 # how the winding of the triangles relates to their fronts (conventions §12):
                 # "agrees" (counter-clockwise seen from the front), "disagrees" (clockwise),
                 # "mixed" (the drawn vertices' ``agree``, each triangle's at its last corner)
                 "winding": winding,
                 "centre": json_floats(centre), "radius": float(max(radius, 1e-6)),
                 # world position of the arrays' origin (``position`` is relative to it)
                 "frame_origin": json_floats(frame_origin)},
        "texture": texture,
        "transports": t_entries,
        "lightings": l_entries,
        "env": env_entry,
        "view": {
            "width": int(width), "height": int(height),
            "camera": {"origin": json_floats(camera.origin),
                       "target": json_floats(pivot),
                       "up": json_floats(camera.up if up is None else up),
                       "fov": float(camera.fov)},
            "exposure": float(exposure), "tonemap": str(tonemap),
            "rotation": json_floats(rot), "rotation_text": rotation_text,
            "background": {"kind": bg.kind if bg is not None else "color",
                           "color": json_floats(bg.color if bg is not None else (0, 0, 0))},
            "transport": 0, "lighting": 0,
            # the glossy lobe as given (None: each glossy transport's own default, its
            # entry's), and whether a glossy transport shows its glossy part
            "specular": None if not (shading or {}).get("specular") else
            [float(x) for x in shading["specular"]],
            "exponent": None if (shading or {}).get("exponent") is None else
            float(shading["exponent"]),
            "glossy": True,
        },
    }
    return data


def _target_distance(camera, centre) -> float:
    """Distance along the view direction to the point the orbit turns about: the depth of
    the bounding sphere's centre (≥ a small positive value)."""
    d = float(np.dot(np.asarray(centre) - camera.origin, camera.forward))
    return max(d, 1e-3 * max(1.0, float(np.linalg.norm(camera.origin - centre))))


