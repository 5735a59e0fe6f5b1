"""Progress bars only where someone watches them: on a terminal, and not after ``--no-progress``.

A log file or a pipe gets the per-epoch lines the commands print, never carriage-return bars
(a bar redrawn into a file grows it by kilobytes per epoch). Every bar of the package comes from
:func:`bar`; the CLI sets :func:`set_enabled` once per command.
"""

from __future__ import annotations

import os
import sys

_enabled = True


def set_enabled(on: bool) -> None:
    """Turn every bar of this process on or off (``--no-progress``)."""
    global _enabled
    _enabled = bool(on)


def shown(requested: bool = True, stream=None) -> bool:
    """Whether a bar asked for with ``requested`` is drawn: bars are on, ``TQDM_DISABLE`` is not
    set (worker processes set it) and ``stream`` (stderr, where tqdm draws) is a terminal."""
    stream = sys.stderr if stream is None else stream
    is_tty = getattr(stream, "isatty", lambda: False)()
    return bool(requested and _enabled and not os.environ.get("TQDM_DISABLE") and is_tty)


def bar(iterable=None, *, progress: bool = True, **kwargs):
    """``tqdm(iterable, **kwargs)``, disabled unless :func:`shown`; a disabled bar still counts."""
    from tqdm.auto import tqdm

    return tqdm(iterable, disable=not shown(progress), **kwargs)
