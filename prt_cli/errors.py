"""Errors that prt reports to the user as one line (exit code 2 in the CLI).

Every message names the file (when there is one) and the problem, e.g.
``campus.hdr: lat-long map must be 2:1, got 640x640``.

Messages name *parameters*, not command-line flags. An API function writes the name of its
own parameter as a ``{placeholder}`` and passes every value it quotes as a keyword::

    raise ParameterError("{n_bands} must be between 1 and {hi}, got {got}", hi=16, got=17)

``str(exc)`` (what a Python caller sees) spells the parameter as itself — ``n_bands must be
between 1 and 16, got 17`` — and the command layer renders the same error with the flag the
user typed (``--bands must be …``) through the one parameter → flag table in
:mod:`prt_cli.commands.options`. Values are substituted once, when the error is made, so text
from the user or from a file (which may contain braces) is never read as a placeholder.
"""

from __future__ import annotations

import re
import string
from typing import Mapping

#: Parameter names travel inside the rendered text between two NUL characters: no file name,
#: command-line argument or option value can contain a NUL, so the marker is unambiguous.
_MARK = "\x00"
# The module's patterns are strings that re compiles (and caches) on first use: compiling them
# at import would cost every `prt --version` (bench/bench_startup.py).
_PARAM = f"{_MARK}([^{_MARK}]*){_MARK}"


class _Fields(dict):
    """Format mapping: quoted values as given, any other field is a parameter name."""

    def __missing__(self, key: str) -> str:
        return f"{_MARK}{key}{_MARK}"


def _fill(template: str, values: dict) -> str:
    try:
        fields = {name.split(".")[0].split("[")[0]
                  for _, name, _, _ in string.Formatter().parse(template) if name}
    except ValueError:           # an unbalanced brace: a literal message
        return template
    if not fields and not values:
        return template
    try:
        return template.format_map(_Fields(values))
    except (ValueError, KeyError, IndexError, AttributeError, TypeError):
        return template


#: Characters that would break prt's one line or drive the terminal: C0 and C1 controls, DEL.
_UNPRINTABLE = "[\x00-\x1f\x7f-\x9f]"
#: Lone surrogates: the bytes of a file name that is not valid UTF-8 (``os.fsdecode``).
_SURROGATE = "[\udc80-\udcff]"


def printable(text: str) -> str:
    """``text`` as one printable line: a newline, tab or other control character in a file name
    becomes its escape (``\\n``, ``\\t``, ``\\x1b``), and each byte of a name that is not
    valid UTF-8 becomes ``\\xNN`` — so an error stays exactly one line and names the file the
    way ``ls -b`` would."""
    text = re.sub(_SURROGATE, lambda m: f"\\x{ord(m.group()) - 0xDC00:02x}", text)
    named = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}
    return re.sub(_UNPRINTABLE, lambda m: named.get(m.group(), f"\\x{ord(m.group()):02x}"),
                  text)


class PrtError(Exception):
    """Base class: an expected failure caused by the user's input or environment.

    ``message`` is a template whose ``{name}`` fields are either keyword ``values`` (quoted
    as given) or parameter names (rendered by :meth:`render`). ``path`` is the file at fault.
    """

    def __init__(self, message: str, path: str | None = None, **values):
        self.path = None if path is None else str(path)
        self._text = _fill(str(message), values)
        super().__init__(self.with_path())

    @property
    def message(self) -> str:
        """The message without the path, parameters spelled as the API names them."""
        return self.render()

    @property
    def params(self) -> list[str]:
        """The parameter names the message mentions, in order."""
        return re.findall(_PARAM, self._text)

    def render(self, names: Mapping[str, str] | None = None) -> str:
        """The message with each parameter spelled as ``names[param]`` (default: itself)."""
        table = names or {}
        return re.sub(_PARAM, lambda m: table.get(m.group(1), m.group(1)), self._text)

    def with_path(self, names: Mapping[str, str] | None = None) -> str:
        """``path: message`` (or the message alone), parameters spelled through ``names``."""
        text = self.render(names)
        return f"{self.path}: {text}" if self.path else text

    def __str__(self) -> str:
        return self.with_path()


class InputError(PrtError):
    """An input file is missing, unreadable or has invalid content."""


class FormatError(PrtError):
    """A prt sidecar file (.npz) is foreign, corrupt or of an unsupported version."""


class MismatchError(PrtError):
    """Two inputs that must agree do not (transport vs. mesh, band counts, …)."""


class ParameterError(PrtError):
    """An option value is out of range or malformed."""


class OutputError(PrtError):
    """An output file cannot be written."""


class ClusterError(PrtError):
    """A Dask cluster cannot be used: dask.distributed is not installed, its scheduler does
    not answer or was lost, it has no workers, or a worker cannot run prt."""
