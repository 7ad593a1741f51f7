"""``prt view``: mesh + transports + lightings → a static WebGL2 viewer folder (and a local server)."""

from __future__ import annotations

import copy
import time

import click

from ..errors import InputError, ParameterError
from . import render as render_command
from .options import progress_enabled, progress_opt, quiet_opt, say, warn

#: The options ``prt view`` shares with ``prt render``, taken from render's own command so that
#: names, types and defaults cannot drift; the help of a few says what they mean here.
RENDER_OPTIONS = {
    "width": "Canvas width, pixels (the first frame is prt render's image of this size).",
    "height": "Canvas height, pixels.",
    "camera_dir": None, "camera_origin": None, "camera_target": None, "camera_up": None,
    "fov": None,
    "background": "env (an environment map, rotated with the light: --env, else the map "
                  "each lighting was projected from) | sh (the lighting's SH, its split-off "
                  "lights drawn as discs) | color:R,G,B (linear) | transparent: the first "
                  "view's background (a menu switches; each lighting keeps its own map). "
                  "auto = env when there is a map to show, else sh.",
    "env_path": "Environment map to show for every lighting instead of the maps they record.",
    "layout": None, "gamma": None,
    "exposure": "Stops (×2^EV, -64 … 64) of the first view; the page has a slider. auto: "
                "chosen from prt render's image of the first view as prt render chooses it "
                "(printed).",
    "tonemap": "Display mapping of the first view (the page has a menu): aces = Narkowicz's "
               "ACES filmic fit; reinhard = x/(1+x); clamp = clip to [0,1].",
    "albedo": None, "texture_path": None, "rotate": None,
    "specular": "Glossy transport: the lobe's colour ks of the first view (linear, each in "
                "[0, 1]; default 0.2 grey, stated when used); the page has a field.",
    "exponent": None,
}


def _with_render_options(cmd: click.Command) -> click.Command:
    """Append render's options of :data:`RENDER_OPTIONS` to ``cmd`` (before -q/--help)."""
    shared = []
    for p in render_command.command.params:
        if p.name in RENDER_OPTIONS:
            q = copy.copy(p)
            if RENDER_OPTIONS[p.name]:
                q.help = RENDER_OPTIONS[p.name]
            shared.append(q)
    tail = [p for p in cmd.params if p.name == "quiet"]
    cmd.params = [p for p in cmd.params if p.name != "quiet"] + shared + tail
    return cmd


@click.command("view")
@click.argument("mesh", type=click.Path(dir_okay=False))
@click.option("--transport", "-t", "transport_paths", required=True, multiple=True,
              type=click.Path(dir_okay=False),
              help="Transport file from `prt bake` for this mesh; repeat for several (the page "
                   "switches between them: unshadowed / shadowed / interreflected) whose bakes "
                   "made the same normals (--weld, --flip-normals, --fix-winding).")
@click.option("--light", "-l", "light_paths", required=True, multiple=True,
              type=click.Path(dir_okay=False),
              help="Lighting file from `prt project`; repeat for several (a menu switches).")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Folder to write the viewer into (created; an existing folder may hold only "
                   "an earlier viewer's files unless --force). Written all-or-nothing.")
@click.option("--force", is_flag=True,
              help="Write into an existing folder that holds other files (they are kept).")
@click.option("--serve", is_flag=True,
              help="Then serve the folder on http://127.0.0.1 (this machine only, read-only) "
                   "until Ctrl-C.")
@click.option("--port", type=int, default=None,
              help="Port of --serve (default: a free one).")
@progress_opt
@quiet_opt
@click.pass_context
def command(ctx, mesh, transport_paths, light_paths, output, force, serve, port, progress,
            width, height,
            camera_dir, camera_origin, camera_target, camera_up, fov, background, env_path,
            layout, gamma, exposure, tonemap, albedo, texture_path, rotate, specular,
            exponent) -> None:
    """Write a real-time WebGL2 viewer of a mesh's PRT: orbit, rotate the light, switch transports.

    The page's vertex shader computes exit radiance = albedo · Σ lighting · transport exactly
    as `prt render` does (per-channel transport, textures per pixel, the same camera, exposure
    and tone mapping), so the same options give the same first frame. Drag to orbit,
    shift-drag (or right-drag) to rotate the lighting with the exact SH rotation, ctrl-drag to
    pan, wheel to zoom; menus switch transports, lightings, backgrounds and tone maps. Lights
    split off the map (a lighting file's lights, conventions §7) are handled as prt render
    handles them: their direct light shadowed with a shadow map softened by their angular
    size (unshadowed with an unshadowed bake), their bounce light through an interreflected
    transport's direct part, and the SH background showing the whole map. A glossy
    transport (prt bake --mode glossy, raw or --compress K:N) is shown as prt render shows
    it: M_p·l per vertex when the light turns, the Phong lobe (--specular, --exponent; the
    page has fields and a switch) at the mirror direction per pixel, so the highlight moves
    as you orbit. The folder is static (HTML, JS, GLSL and one data file, nothing fetched
    from elsewhere): open it through any web server, e.g. with --serve.

    \b
    Examples:
      prt view knot.obj -t knot.shadowed.prt.npz -t knot.interreflected.prt.npz \\
          -l sky.light.npz -o knot-view/ --serve
      prt view bunny.obj -t bunny.prt.npz -l light.npz -o site/ --width 800 --height 600 \\
          --camera 40,15 --fov 35 --background env --env sky.hdr --exposure -2
      prt view knot.obj -t knot.glossy.prt.npz -l sky.light.npz -o glossy/ \\
          --specular 0.3 --exponent 11 --serve

    Limits: the data must fit the textures every WebGL2 browser has (transport textures of
    2048 texels per row and at most 256 layers, albedo and background maps up to 8192 on a
    side) and stay below 2 GiB, and a glossy transport's textures 1 GiB of GPU memory (about
    1 M vertices raw at 6 bands, 2 M compressed); what does not fit is refused before
    anything is written.
    """
    from .. import render as R
    from ..atomic import check_distinct
    from ..formats import load_lighting, load_transport
    from ..texture import read_texture
    from ..meshio import load_mesh
    from ..rotation import parse_rotation
    from .. import viewer as V
    from ..viewer.data import MAX_TEXTURE_SIDE

    # ---- cheap checks first: nothing is loaded, bound or written when an option is wrong
    R.check_image_size(width, height)
    if max(width, height) > MAX_TEXTURE_SIDE:
        raise ParameterError(f"--width/--height: a {width}x{height} canvas is larger than the "
                             f"{MAX_TEXTURE_SIDE}x{MAX_TEXTURE_SIDE} browsers draw")
    ev = R.parse_exposure(exposure)
    render_command._check_env_gamma(gamma)
    glossy_opts = render_command._glossy_options(specular, exponent)
    rot = parse_rotation(rotate)
    bg = render_command._background(ctx, background, env_path)
    alb = R.parse_albedo(albedo)
    direction = R.parse_camera(camera_dir)
    origin = render_command._vec3(camera_origin, "--camera-origin")
    target = render_command._vec3(camera_target, "--camera-target")
    up = render_command._vec3(camera_up, "--camera-up")
    if not (0.0 < fov < 180.0):
        raise ParameterError(f"--fov must be between 0 and 180 degrees (horizontal), got {fov:g}")
    if port is not None and not serve:
        warn(ctx, "--port only applies with --serve; ignored")
    folder = V.check_output_folder(output, force)
    check_distinct([folder / name for name in V.SITE_FILES],
                   [mesh, *transport_paths, *light_paths, texture_path,
                    env_path if bg.kind in ("env", "auto") else None])
    server = V.bind(folder, port) if serve else None

    from ..progress import Progress

    bar = Progress(4, desc="view", enabled=progress_enabled(ctx, progress))
    try:
        # ---- load: the same objects, checks and messages as prt render
        t0 = time.perf_counter()
        mesh_obj = load_mesh(mesh, albedo=alb if isinstance(alb, tuple) else (0.8, 0.8, 0.8))
        texture = None if texture_path is None else read_texture(texture_path)
        loaded = [load_transport(path) for path in transport_paths]
        for t, path in zip(loaded, transport_paths):
            _check_view_bands(t.bands, path)
        if glossy_opts and not any(t.kind.startswith("glossy") for t in loaded):
            raise ParameterError("--specular and --exponent apply to a glossy transport; none "
                                 "of the transports is one (bake it with --mode glossy)")
        lightings = [(load_lighting(p), p) for p in light_paths]
        for lt, lp in lightings:
            _check_view_bands(lt.bands, lp)
        env = None
        if env_path is not None and bg.kind in ("env", "auto"):
            env, clamped = render_command._load_env(env_path, layout, gamma)
            if clamped:
                warn(ctx, f"{env_path}: {clamped} NaN/Inf or negative pixel(s) shown as 0 in "
                          "the background")
        # Each lighting's own map (the menu switches with the lighting); --env serves all.
        resolved = [R.resolve_background(bg, lt, env) for lt, _ in lightings]
        file_mesh = mesh_obj
        mesh_obj, texture, notes, cautions = render_command.as_baked(mesh_obj, loaded[0],
                                                                     texture, alb)
        _check_same_normals(file_mesh, mesh_obj, loaded, transport_paths)
        for note in notes:
            say(ctx, note)
        for note in cautions:
            warn(ctx, note)
        for r in resolved:
            for note in r.notes:
                warn(ctx, note)
        transports, surface, vertices, first = [], None, None, None
        for t, path in zip(loaded, transport_paths):
            # the glossy lobe as given, so that an automatic exposure meters prt render's image
            renderer = R.Renderer(mesh_obj, t, albedo="auto" if isinstance(alb, tuple) else alb,
                                  texture=texture, mesh_path=mesh, transport_path=path,
                                  shading=glossy_opts if t.kind.startswith("glossy") else None)
            if surface is None:
                surface, vertices, first = renderer.surface, renderer.vertices, renderer
            extra = V.shown_parts(t)
            if extra:
                warn(ctx, f"{path}: a {t.kind} transport; the viewer leaves out its "
                          f"{', '.join(extra)}")
            transports.append((t, path))
        for t, tp in transports:
            for lt, lp in lightings:
                if lt.bands != t.bands:
                    say(ctx, f"{lp} has {lt.bands} bands, {tp} {t.bands}: the page uses the "
                             f"first {min(lt.bands, t.bands)} with it")
        bar.update(1)
        camera = R.resolve_camera(vertices, width, height, origin=origin, target=target, up=up,
                                  fov=fov, direction=direction)
        pivot = target if target is not None else camera.target
        shown_bg = resolved[0].background
        if R.is_auto(ev):
            # The first view is prt render's image: meter it as prt render would.
            with first:
                res = first.render(lightings[0][0], camera, width, height,
                                   background=shown_bg, env=resolved[0].env, rotation=rot)
            chosen = R.image_exposure(res.image, res.hit_fraction, tonemap=tonemap)
            ev = chosen.ev
            say(ctx, chosen.describe())
        bar.update(1)
        envs = [r.env if r.background.kind == "env" and r.env is not env else None
                for r in resolved]
        data = V.build_view_data(surface, transports, lightings, camera=camera, width=width,
                                 height=height, exposure=ev, tonemap=tonemap,
                                 rotation=rot, background=shown_bg, env=env, envs=envs,
                                 target=pivot, up=up, mesh_path=mesh,
                                 rotation_text=rotate or "", shading=glossy_opts)
        V.check_limits(data, f"the viewer data of {mesh}")
        for entry in data.header["transports"]:
            for note in (entry["glossy"] or {}).get("notes", ()):
                warn(ctx, f"{entry['name']}: {note}")
        if any(len(lt["lights"]) for lt in data.header["lightings"]):
            # what prt render says of these transports with lights, said here too
            for entry in data.header["transports"]:
                for msg in entry["lights"]["warnings"]:
                    warn(ctx, msg)
        t_load = time.perf_counter() - t0
        bar.update(1)

        # ---- write
        t1 = time.perf_counter()
        size = V.write_site(folder, data, force)
        t_write = time.perf_counter() - t1
        bar.update(1)
        bar.close()
    except BaseException:
        bar.close()
        if server is not None:
            server.server_close()
        raise

    shown = f"{size / 1e6:.1f} MB" if size >= 1e6 else f"{size / 1e3:.0f} kB"
    say(ctx, f"wrote {folder}/ (index.html and {V.DATA_NAME}, {shown}): "
             f"{surface.n_vertices} vertices, {len(transports)} transport(s), "
             f"{len(lightings)} lighting(s), {width}x{height} canvas")
    say(ctx, f"time: load and lay out {t_load:.2f} s, write {t_write:.2f} s")
    if server is None:
        say(ctx, "open it through a web server (browsers do not let a page opened as a file "
                 f"read its data): prt view … --serve, or e.g. python3 -m http.server -d "
                 f"{folder}")
        return
    say(ctx, f"serving {folder}/ at {server.url} (this machine only; Ctrl-C to stop)")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        say(ctx, "stopped serving")
    finally:
        server.server_close()


def normals_made(meta) -> tuple[str, ...]:
    """How a transport's bake made the mesh's normals, from its metadata (what
    :func:`prt_cli.meshio.as_baked` follows): the flags among --fix-winding (re-wound),
    --flip-normals and --weld (welded at shared positions) that changed them."""
    from ..meshio import baked_weld

    meta = meta or {}
    made = [("--fix-winding", bool(meta.get("fix_winding", False))),
            ("--flip-normals", bool(meta.get("flip_normals", False))),
            ("--weld", bool(baked_weld(meta)))]
    return tuple(flag for flag, used in made if used)


def _check_same_normals(file_mesh, first_mesh, transports, paths) -> None:
    """Refuse (one line, before anything is written) a transport whose bake made the mesh's
    normals other than the first transport's (``first_mesh``, made from ``file_mesh`` as its
    bake made them): the page draws the surface with one set of normals — its lights' direct
    light, a glossy lobe, which side is a front all read them — so a transport shown with
    another's normals would be shaded with normals it was not baked with. Bakes made alike
    are not made again (each way once: a weld is made once per command); a weld that leaves
    the normals as they were (copies at a UV seam that share one normal) is no difference."""
    import numpy as np

    from ..meshio import as_baked

    first = normals_made(transports[0].meta)
    made_as = {first: first_mesh}
    for t, path in zip(transports[1:], paths[1:]):
        made = normals_made(t.meta)
        if made not in made_as:
            made_as[made] = as_baked(file_mesh, t.meta)
        if not np.allclose(np.asarray(made_as[made].normals, dtype=np.float64),
                           np.asarray(first_mesh.normals, dtype=np.float64), rtol=0.0,
                           atol=1e-6):
            def said(flags):
                return " ".join(flags) if flags else "the mesh file's own normals"

            raise InputError(f"was baked with {said(made)}, {paths[0]} with {said(first)}, "
                             "which make other normals: the page draws every transport with "
                             "one set of normals, so bake them alike or view this one in a "
                             "site of its own", path)


def _check_view_bands(bands: int, path) -> None:
    """Refuse a transport or lighting of more bands than the page reads (one line)."""
    from ..errors import InputError
    from ..viewer import MAX_VIEW_BANDS

    if bands > MAX_VIEW_BANDS:
        raise InputError("has {bands} bands; the viewer reads at most {most} (bake or project "
                         "with --bands {most} or fewer for it; prt render takes all {bands})",
                         path, bands=bands, most=MAX_VIEW_BANDS)


_with_render_options(command)
