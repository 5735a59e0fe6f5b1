"""The code version every result file and report carries.

:func:`code_version` is the one place that answers "which code made this": the git commit of the
repository the package is imported from, with a ``-dirty`` mark when tracked files have uncommitted
changes, or, for an installed copy outside any repository, the package version.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGE = "newtonian-vae"


def _git(root: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def package_version() -> str:
    """The installed distribution's version, else the package's ``__version__``."""
    try:
        return metadata.version(PACKAGE)
    except metadata.PackageNotFoundError:
        from . import __version__

        return __version__


def code_version(source: str | Path | None = None) -> dict:
    """``{"version": str, "commit": str | None, "dirty": bool | None}`` of the code at ``source`` (a file
    of the package; default: the package's ``__init__.py``).

    In a git checkout that tracks ``source``: ``commit`` is ``git rev-parse HEAD``, ``dirty`` whether a
    tracked file differs from it (untracked files do not count) and ``version`` the commit plus
    ``-dirty`` when it does. Elsewhere (an installed wheel, no git): the package version, with
    ``commit`` and ``dirty`` ``None``. A ``-dirty`` version names the commit, not the edits: two
    different sets of uncommitted edits read the same."""
    source = Path(source or Path(__file__).with_name("__init__.py")).resolve()
    root = _git(source.parent, "rev-parse", "--show-toplevel")
    # The file must be tracked there: a wheel installed in a virtual environment inside some other
    # checkout is not that checkout's code.
    if root and _git(Path(root), "ls-files", "--error-unmatch", str(source)) is not None:
        commit = _git(Path(root), "rev-parse", "HEAD")
        status = _git(Path(root), "status", "--porcelain", "--untracked-files=no")
        if commit and status is not None:
            dirty = bool(status)
            return {"version": commit + ("-dirty" if dirty else ""), "commit": commit, "dirty": dirty}
    return {"version": package_version(), "commit": None, "dirty": None}


def settings_key(settings, version: dict) -> str:
    """A short hash of ``settings`` (anything JSON can write) and ``version["version"]``: equal keys mean
    the same settings run by the same code."""
    text = json.dumps({"settings": settings, "version": version["version"]}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def stamped(result: dict) -> dict:
    """``result`` with the code version that made it (``code_version``), for every result file."""
    return result if "code_version" in result else {**result, "code_version": code_version()}
