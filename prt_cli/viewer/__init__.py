"""``prt view``: the real-time half of PRT, as a static WebGL2 page.

The run-time stage of Precomputed Radiance Transfer (Sloan, Kautz & Snyder 2002) is "a dot
product per vertex, easily implemented in a shader": this package writes a folder that any
static web server can serve, whose vertex shader computes exactly what ``prt render`` computes
offline (conventions §5), and lets the user orbit the camera, rotate the lighting with the
exact SH rotation (Ivanic & Ruedenberg 1996, ported to JavaScript), switch transports and
lightings, and see split-off lights (conventions §7) shadowed with a shadow map.

One concept per module:

- :mod:`.data`     the binary data file (``scene.prtv``): layout, texture limits, writer, reader;
- :mod:`.glossy`   a glossy transport's glossy part in the data: the planar layout of its
  visibility or CPCA, the Gaunt coefficients, the lobe, the GPU memory it needs;
- :mod:`.scene`    prt's objects (surface, transports, lightings, camera, settings) → the data;
- :mod:`.site`     the folder: the page's static files (package data in ``static/``) and the
  all-or-nothing write;
- :mod:`.serve`    the loopback, read-only HTTP server of ``--serve``;
- :mod:`.headless` a headless Chromium for the tests and benchmarks.

The page itself (``static/``): ``main.js`` (start-up, ``window.prtReady``/``prtError``/
``prtView``), ``data.js`` (reads the data file), ``shrotation.js`` (SH rotation, Euler
angles), ``shgrid.js`` (the SH background, tabulated), ``camera.js`` (look-at, projection,
orbit), ``renderer.js`` (WebGL2: buffers, textures, the radiance pass by transform feedback,
shadow maps, frames), ``glossy.js`` (the glossy table G·l, the transfer passes, the glossy
surface's textures), ``glutil.js`` (programs, the planar layout), ``timing.js`` (each pass's
cost), ``ui.js`` (menus, slider, lobe, mouse); GLSL in ``radiance.vert`` (Σ l·T per vertex,
and the lights' bounce light Σ l_L (T − T⁰)), ``transfer.frag`` (M_p·l per vertex, raw and
CPCA) with ``pass.vert``, ``surface.*`` (Gouraud, texture, the lights' direct light through
the shadow maps; the glossy term and highlights, its corners pulled from textures),
``sh.glsl`` (ρ_l·Y(r)), ``transfer_vertex.glsl`` (the per-fragment transfer lookup),
``planar.glsl``, ``background.*``, ``shadow.*`` and ``common.glsl`` (exposure, tone mapping,
sRGB — the formulas of :mod:`prt_cli.imageio`).
"""

from .data import (DATA_NAME, MAX_DATA_BYTES, MAX_TEXTURE_LAYERS, MAX_VIEW_BANDS, MAX_VIEW_LIGHTS,
                   TextureLayout, ViewData, check_limits, read_data, unpack_transport,
                   write_data)
from .scene import build_view_data, shown_parts, split_uv_seams
from .serve import ViewerServer, bind
from .site import SITE_FILES, STATIC_FILES, check_output_folder, write_site

__all__ = ["DATA_NAME", "MAX_DATA_BYTES", "MAX_TEXTURE_LAYERS", "MAX_VIEW_BANDS", "MAX_VIEW_LIGHTS",
           "TextureLayout", "ViewData", "check_limits", "read_data", "unpack_transport",
           "write_data", "build_view_data", "shown_parts", "split_uv_seams", "ViewerServer",
           "bind", "SITE_FILES", "STATIC_FILES", "check_output_folder", "write_site"]
