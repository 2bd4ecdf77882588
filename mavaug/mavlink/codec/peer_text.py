"""Text received from a peer, made safe to print: :func:`printable`.

A parameter id or a STATUSTEXT comes from whoever sent the frame. Printed raw, its control
characters would reach the terminal (an escape sequence can recolour, move the cursor or rewrite
earlier lines) or split one log line into several. Whatever prints or logs received text passes
it through :func:`printable` first: the command line tools (:mod:`mavaug.cli`), the ground-station
client (:mod:`mavaug.mavlink.links.client`) and the vehicle's log of a refused PARAM_SET
(:mod:`sitl_plant.vehicle_params`).

This module is part of the wire layer and imports nothing of the project.
"""

from __future__ import annotations

#: characters printed at most by default (a STATUSTEXT holds 50, a parameter id 16)
DEFAULT_LIMIT = 80

_NAMED = {"\\": "\\\\", "\n": "\\n", "\r": "\\r", "\t": "\\t"}


def _escape(ch: str) -> str:
    named = _NAMED.get(ch)
    if named is not None:
        return named
    if ch.isprintable():
        return ch
    code = ord(ch)
    if code <= 0xFF:
        return f"\\x{code:02x}"
    if code <= 0xFFFF:
        return f"\\u{code:04x}"
    return f"\\U{code:08x}"


def printable(text: str, limit: int = DEFAULT_LIMIT) -> str:
    """``text`` as one printable line: control characters escaped, at most ``limit`` characters.

    Every character Python does not call printable (C0 and C1 controls, DEL, line and paragraph
    separators, format characters such as the bidirectional overrides) becomes a backslash
    escape (``\\n``, ``\\r``, ``\\t``, ``\\x1b``, ``\\u202e``), and a backslash is doubled, so the
    result is unambiguous and never moves the cursor or breaks the line. A result that would be
    longer than ``limit`` characters is cut after the last whole escape that fits and ends in
    ``... (N characters)``, N the length of ``text``.

    Parameters
    ----------
    text : str
        The text as received (bytes are decoded as ASCII with replacement first).
    limit : int
        Characters of ``text`` (escaped) kept at most; at least 1.

    Returns
    -------
    str
        The printable form, a single line.
    """
    if isinstance(text, (bytes, bytearray)):
        text = bytes(text).decode("ascii", errors="replace")
    limit = max(1, int(limit))
    if len(text) <= limit and text.isprintable() and "\\" not in text:
        return text
    out = []
    used = 0
    for ch in text:
        piece = _escape(ch)
        if used + len(piece) > limit:
            return "".join(out) + f"... ({len(text)} characters)"
        out.append(piece)
        used += len(piece)
    return "".join(out)
