"""Atomic writes: every file is written to a temporary sibling, then renamed into place."""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ""):
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + suffix, dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual permissions
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_json(path: str | os.PathLike, obj) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=False) + "\n")


def write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def read_keyed(path: str | os.PathLike, key: dict):
    """The value :func:`write_keyed` stored at ``path`` under ``key``; ``None`` when there is none, it is
    unreadable, or it was stored under another key (a cache of results keyed by what produced them)."""
    try:
        stored = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(stored, dict) or stored.get("key") != json.loads(json.dumps(key)):
        return None
    return stored.get("result")


def write_keyed(path: str | os.PathLike, key: dict, value) -> None:
    write_json(path, {"key": key, "result": value})


def check_output(path: str | os.PathLike, flag: str, folder: bool) -> None:
    """Raise :class:`UserError` in one line, before any work, if ``path`` cannot be written: a file
    where a folder goes (or the reverse), a file on the way to it, or a place this process cannot
    create files in (tried with a probe file, removed at once: permission bits do not stop root,
    a read-only file system does). Creates nothing that stays."""
    from .errors import UserError

    p = Path(path)
    if p.exists() and p.is_dir() != folder:
        raise UserError(
            f"{flag} {path}: is a {'file' if folder else 'folder'}; give a {'folder' if folder else 'file'}"
        )
    place = p if folder and p.is_dir() else p.parent
    while not place.exists():
        place = place.parent
    if not place.is_dir():
        raise UserError(f"{flag} {path}: {place} is a file, so nothing can be written under it")
    try:
        fd, probe = tempfile.mkstemp(prefix=".nvae-probe.", dir=place)
    except OSError as e:
        raise UserError(f"{flag} {path}: cannot write in {place} ({e.strerror})") from None
    os.close(fd)
    os.unlink(probe)
    if not folder and p.exists() and not os.access(p, os.W_OK):
        raise UserError(f"{flag} {path}: the file is read-only")
