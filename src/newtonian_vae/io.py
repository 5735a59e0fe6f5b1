"""Atomic writes: every file is written to a temporary sibling, then renamed into place."""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import UserError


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


# The output guard: nvae replaces only what it wrote itself. A result file (``--json``) carries
# ``written_by`` (the command that wrote it) and is replaced only by the same command; an output
# folder carries a mark (:data:`FOLDER_MARK`) naming the kind of folder and the settings that made it,
# and is reused only by the same kind with the same settings. Both checks run before any work.

#: The key every ``--json`` result file carries: ``"nvae COMMAND"``.
WRITTEN_BY = "written_by"
#: The file that marks a folder as nvae's: ``{"kind": ..., "key": {...}}``.
FOLDER_MARK = ".nvae-folder.json"
#: Larger files are not read to find out whether nvae wrote them (no result file is this large).
_RESULT_MAX_BYTES = 64 * 2**20


def written_by(command: str) -> str:
    return f"nvae {command}"


def _stored_writer(path: Path) -> str | None:
    """The ``written_by`` of JSON result ``path``; ``None`` when it is not one nvae wrote."""
    if path.stat().st_size > _RESULT_MAX_BYTES:
        return None
    try:
        stored = json.loads(path.read_bytes())
    except (OSError, ValueError):
        return None
    value = stored.get(WRITTEN_BY) if isinstance(stored, dict) else None
    return value if isinstance(value, str) else None


def check_result_file(path: str | os.PathLike, command: str, flag: str = "--json") -> None:
    """Raise :class:`UserError` in one line unless ``path`` is absent or a result that ``nvae command``
    wrote (so a checkpoint, the data, another command's result or a user's file is never replaced)."""
    p = Path(path)
    if p.is_symlink():
        raise UserError(f"{flag} {path}: is a symbolic link; give the file itself")
    if not p.exists() or p.is_dir():
        return  # a folder is refused by check_output
    writer = _stored_writer(p)
    if writer == written_by(command):
        return
    what = f"a result of {writer}" if writer and writer.startswith("nvae ") else "a file nvae did not write"
    raise UserError(
        f"{flag} {path}: exists and is {what}; nvae replaces only its own {written_by(command)} result: give a new path"
    )


def write_result(path: str | os.PathLike, command: str, result: dict) -> None:
    """Write ``result`` (a dict) as command ``command``'s JSON result, atomically, with its writer."""
    write_json(path, {**result, WRITTEN_BY: written_by(command)})


def _listing(folder: Path, limit: int = 3) -> str:
    names = sorted(p.name for p in folder.iterdir())
    return ", ".join(names[:limit]) + (f" and {len(names) - limit} more" if len(names) > limit else "")


def claim_folder(path: str | os.PathLike, kind: str, key: dict | None = None, flag: str = "--out", legacy=None) -> None:
    """Make ``path`` nvae's ``kind`` folder made with settings ``key``, or refuse in one line before any
    work: a folder marked for another kind or other settings (naming the settings that differ), or a
    folder with files but no mark. ``legacy(folder) -> dict | None`` recognises a folder an earlier
    release wrote before marks existed and returns the part of its key it recorded (compared as a mark
    would be); it is then marked. A new or empty folder is created and marked."""
    p = Path(path)
    if p.is_symlink():
        raise UserError(f"{flag} {path}: is a symbolic link; give the folder itself")
    if p.exists() and not p.is_dir():
        raise UserError(f"{flag} {path}: exists and is not a folder")
    key = json.loads(json.dumps(key or {}))
    mark = p / FOLDER_MARK
    if mark.exists():
        try:
            stored = json.loads(mark.read_text())
            stored_kind, stored_key = stored["kind"], stored["key"]
        except (OSError, ValueError, TypeError, KeyError):
            raise UserError(f"{flag} {path}: its {FOLDER_MARK} does not read; give another folder") from None
    elif p.is_dir() and any(p.iterdir()):
        recorded = legacy(p) if legacy is not None else None
        if recorded is None:
            raise UserError(
                f"{flag} {path}: holds files ({_listing(p)}) and no record of an nvae {kind} that made them; "
                "give a new or empty folder"
            )
        stored_kind, stored_key = kind, {**key, **json.loads(json.dumps(recorded))}
    else:
        stored_kind, stored_key = kind, key
    if stored_kind != kind:
        raise UserError(f"{flag} {path}: is an nvae {stored_kind} folder, not a {kind} folder; give another folder")
    differ = [
        f"{k} {stored_key.get(k)!r} (now {key.get(k)!r})"
        for k in sorted(set(key) | set(stored_key))
        if stored_key.get(k) != key.get(k)
    ]
    if differ:
        raise UserError(
            f"{flag} {path}: was made with other settings: {', '.join(differ)}; give another folder for these"
        )
    if not mark.exists():
        write_json(mark, {"kind": kind, "key": key})


def recorded_in(name: str, *fields: str):
    """A ``legacy`` argument of :func:`claim_folder`: a folder holding nvae's JSON ``name`` (its result file)
    was written by an earlier release; its key is those ``fields`` of that file."""

    def read(folder: Path) -> dict | None:
        try:
            stored = json.loads((folder / name).read_text())
        except (OSError, ValueError):
            return None
        return {k: stored[k] for k in fields if k in stored} if isinstance(stored, dict) else None

    return read


#: The lock file of a folder with one writer (:func:`folder_lock`); its content is the writer's pid.
LOCK_NAME = ".nvae-lock"


@contextmanager
def folder_lock(folder: str | os.PathLike, flag: str = "--out"):
    """Hold an exclusive OS lock on ``folder`` (created if absent) while the block runs, or raise
    :class:`UserError` in one line when another process holds it. The kernel releases the lock when
    its holder exits, killed or not, so a stale lock file never blocks a later run."""
    import fcntl

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "another process"
            raise UserError(
                f"{flag} {folder}: another nvae process (pid {holder}) is writing it; wait for it to end or give "
                "another folder"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        yield
    finally:
        os.close(fd)


#: The list of files an output step wrote in a folder (:func:`replace_outputs`).
_OUTPUTS = ".nvae-outputs.json"


def replace_outputs(folder: str | os.PathLike, written: list[str], earlier: tuple[str, ...] = ()) -> None:
    """Record that this call wrote ``written`` (file names) in ``folder`` and remove the files an
    earlier call of the same step wrote there that this one did not (so no stale figure stays beside
    new results). Only files nvae listed are removed: those of the folder's record, or, in a folder an
    earlier release wrote, the names matching the glob patterns ``earlier``."""
    folder = Path(folder)
    record = folder / _OUTPUTS
    try:
        before = set(json.loads(record.read_text()))
    except (OSError, ValueError, TypeError):
        before = {p.name for pattern in earlier for p in folder.glob(pattern)}
    for name in sorted(before - set(written)):
        stale = folder / name
        if Path(name).name == name and stale.is_file():
            stale.unlink()
    write_json(record, sorted(written))
