"""Put PNG images side by side with a label under each: ``montage.py -o OUT.png A.png B.png --labels a b``.

Used by ``make demo`` for the unshadowed | shadowed | interreflected comparison (Pillow; written
atomically through :mod:`prt_cli.atomic`).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from PIL import Image, ImageDraw

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from prt_cli.atomic import atomic_path  # noqa: E402


def montage(paths, labels, out, gap=6, label_h=22):
    images = [Image.open(p).convert("RGB") for p in paths]
    h = max(im.height for im in images)
    w = sum(im.width for im in images) + gap * (len(images) - 1)
    sheet = Image.new("RGB", (w, h + label_h), (16, 16, 16))
    draw = ImageDraw.Draw(sheet)
    x = 0
    for im, label in zip(images, labels):
        sheet.paste(im, (x, 0))
        tw = draw.textlength(label)
        draw.text((x + (im.width - tw) / 2, h + 5), label, fill=(230, 230, 230))
        x += im.width + gap
    with atomic_path(out) as tmp:
        sheet.save(tmp, format="PNG")


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("images", nargs="+")
    ap.add_argument("--labels", nargs="*", default=None)
    a = ap.parse_args()
    labels = a.labels or [os.path.basename(p) for p in a.images]
    if len(labels) != len(a.images):
        ap.error("need one label per image")
    montage(a.images, labels, a.output)


if __name__ == "__main__":
    main()
