"""What a bake records of the mesh's texture, so that later steps use it without being told.

A model whose material does not name its texture (GAMES202's Mary) is baked with
``prt bake --texture mary.png``; the transport file then records that path, and ``prt render``,
``prt view`` and ``prt export`` read the texture from the record when they are not given one
(and say so). Two fields, both text:

- ``texture_relative``: the path relative to the transport file's folder — tried first, so a
  project folder that is moved or copied (with its textures) keeps working;
- ``texture``: the absolute path at bake time (left out with ``--reproducible``, so the same
  inputs give the same bytes wherever the project lives).

A record that cannot be used (a field of the wrong type, a file that is gone, unreadable or
not an image) is one line naming the path and why; the render goes on without the texture.
"""

from __future__ import annotations

import os

#: The metadata fields of the record.
TEXTURE_FIELDS = ("texture_relative", "texture")


def texture_record(texture_path, output_path, *, absolute: bool = True) -> dict:
    """The fields recording ``texture_path`` in a file written to ``output_path``:
    ``texture_relative`` (to the output's folder) and, when ``absolute``, ``texture``."""
    tex = os.path.abspath(os.fspath(texture_path))
    folder = os.path.dirname(os.path.abspath(os.fspath(output_path)))
    record = {"texture_relative": os.path.relpath(tex, folder)}
    if absolute:
        record["texture"] = tex
    return record


def recorded_texture(meta: dict, record_path) -> tuple:
    """The texture a file's ``meta`` records (:func:`texture_record`), read.

    record_path : the file that holds the record (its folder anchors ``texture_relative``).
    Returns (texture (H, W, 3) float32 linear, line saying where it came from), (None, line
    saying why it cannot be used) or (None, None) when nothing is recorded.
    """
    from ..errors import PrtError
    from ..texture import read_texture

    meta = meta or {}
    name = str(record_path) if record_path else "the transport"
    values = {k: meta.get(k) for k in TEXTURE_FIELDS if meta.get(k) not in (None, "")}
    if not values:
        return None, None
    bad = [k for k, v in values.items() if not isinstance(v, str) or "\x00" in v]
    if bad:
        return None, (f"{name}: its recorded texture cannot be used ('{bad[0]}' is not a "
                      "path); rendering without it — pass --texture")
    candidates = []
    if "texture_relative" in values:
        base = os.path.dirname(os.path.abspath(str(record_path))) if record_path else os.getcwd()
        candidates.append(os.path.normpath(os.path.join(base, values["texture_relative"])))
    if "texture" in values and os.path.isabs(values["texture"]):
        candidates.append(values["texture"])
    if not candidates:
        return None, (f"{name}: its recorded texture {values.get('texture')!r} is not an "
                      "absolute path; rendering without it — pass --texture")
    path = next((p for p in candidates if os.path.lexists(p)), candidates[0])
    try:
        texture = read_texture(path)
    except PrtError as exc:
        return None, (f"{name} records the texture {path} given to its bake, which cannot be "
                      f"read ({exc.message}); rendering without it — pass --texture")
    return texture, f"texture {path}, as given to the bake of {name} (--texture overrides it)"
