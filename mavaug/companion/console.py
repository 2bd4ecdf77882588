"""Where ``mavaug connect``'s status lines and messages go: a terminal, or a pipe or file.

On a terminal (``isatty``) the status line is redrawn in place: a carriage return, the line,
and "erase to the end of the line" (``ESC [ K``), cut to the terminal's width so that it never
wraps (a wrapped line cannot be redrawn from its start). Any other message first ends the
status line with a newline, so the last status stays on screen above it; :meth:`Console.end`
does the same at exit. Piped or written to a file, every status line is a line of its own, one
per status period, as a log reader expects.
"""

from __future__ import annotations

import shutil
import sys

#: erase from the cursor to the end of the line (ANSI / ECMA-48 EL 0)
ERASE_TO_EOL = "\x1b[K"


class Console:
    """Status lines and messages on one text stream.

    Parameters
    ----------
    stream : text file, optional
        Default: ``sys.stdout`` at each write (so that a test's or a caller's redirection holds).
    tty : bool, optional
        Redraw in place; default: ``stream.isatty()``.
    width : int, optional
        The terminal's columns; default: :func:`shutil.get_terminal_size` at each status line.
    """

    def __init__(self, stream=None, tty: bool | None = None, width: int | None = None):
        self._stream = stream
        self.tty = bool(self.stream.isatty()) if tty is None else tty
        self._width = width
        self._open = False    # a status line is on screen without its newline

    @property
    def stream(self):
        return self._stream if self._stream is not None else sys.stdout

    def status(self, line: str) -> None:
        """Show a status line: in place on a terminal, else as a line of its own.

        Parameters
        ----------
        line : str
            The line (cut at the terminal's width).
        """
        s = self.stream
        if not self.tty:
            s.write(line + "\n")
        else:
            cols = self._width or shutil.get_terminal_size().columns
            if len(line) > cols - 1:
                line = line[:max(1, cols - 1)]
            s.write("\r" + line + ERASE_TO_EOL)
            self._open = True
        s.flush()

    def message(self, line: str) -> None:
        """A line that stays: after the status line (ended with a newline first).

        Parameters
        ----------
        line : str
            The line.
        """
        self.end()
        s = self.stream
        s.write(line + "\n")
        s.flush()

    def end(self) -> None:
        """End a status line drawn in place with a newline (at exit, before other output)."""
        if self._open:
            self._open = False
            s = self.stream
            s.write("\n")
            s.flush()
