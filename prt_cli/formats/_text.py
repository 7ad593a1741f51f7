"""Atomic text output, shared by the text exports."""

from __future__ import annotations

from ..atomic import atomic_path


def _write_text(path, text: str) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
