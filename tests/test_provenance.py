"""``provenance.code_version``: the commit of the checkout that tracks the code, ``-dirty`` when a
tracked file changed, else the package version; ``settings_key`` changes with settings and code."""

import subprocess

import pytest

from newtonian_vae import provenance


def _git(root, *args):
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, check=True).stdout.strip()


@pytest.fixture
def checkout(tmp_path):
    """A git repository with one committed file, ``code.py``."""
    _git(tmp_path, "init", "-q")
    (tmp_path / "code.py").write_text("A = 1\n")
    _git(tmp_path, "add", "code.py")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "one")
    return tmp_path


def test_a_clean_checkout_gives_its_commit(checkout):
    head = _git(checkout, "rev-parse", "HEAD")
    (checkout / "untracked.txt").write_text("not code\n")  # untracked files do not count
    assert provenance.code_version(checkout / "code.py") == {"version": head, "commit": head, "dirty": False}


def test_a_changed_tracked_file_marks_it_dirty(checkout):
    head = _git(checkout, "rev-parse", "HEAD")
    (checkout / "code.py").write_text("A = 2\n")
    assert provenance.code_version(checkout / "code.py") == {"version": f"{head}-dirty", "commit": head, "dirty": True}


def test_outside_a_checkout_or_untracked_gives_the_package_version(tmp_path, checkout):
    (checkout / "installed.py").write_text("")  # in a checkout that does not track it: a copy installed there
    for source in (checkout / "installed.py", tmp_path.parent / "elsewhere.py"):
        source.write_text("")
        version = provenance.code_version(source)
        assert version == {"version": provenance.package_version(), "commit": None, "dirty": None}


def test_this_package_reports_the_checkout_it_is_imported_from():
    version = provenance.code_version()
    root = _git(provenance.__file__.rsplit("/", 1)[0], "rev-parse", "--show-toplevel")
    assert version["commit"] == _git(root, "rev-parse", "HEAD")
    assert (
        version["version"].startswith(version["commit"]) and version["version"].endswith("-dirty") == version["dirty"]
    )


def test_the_settings_key_changes_with_the_settings_and_the_code():
    one, two = {"version": "a", "commit": "a", "dirty": False}, {"version": "a-dirty", "commit": "a", "dirty": True}
    key = provenance.settings_key({"command": "nvae compare point_mass"}, one)
    assert key == provenance.settings_key({"command": "nvae compare point_mass"}, dict(one))
    assert key != provenance.settings_key({"command": "nvae compare reacher"}, one)
    assert key != provenance.settings_key({"command": "nvae compare point_mass"}, two)
