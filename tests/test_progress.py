"""Progress bars only on a terminal; a log line per epoch wherever the output goes."""

import io

import pytest

from newtonian_vae import progress
from newtonian_vae.cli import main


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_bar_is_drawn_only_on_a_terminal_with_bars_on(monkeypatch):
    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    assert progress.shown(True, _Terminal()) and not progress.shown(True, io.StringIO())
    assert not progress.shown(False, _Terminal())
    monkeypatch.setenv("TQDM_DISABLE", "1")  # what a sweep's worker processes set
    assert not progress.shown(True, _Terminal())
    monkeypatch.delenv("TQDM_DISABLE")
    try:
        progress.set_enabled(False)
        assert not progress.shown(True, _Terminal())
    finally:
        progress.set_enabled(True)


@pytest.mark.slow
def test_train_into_a_pipe_logs_one_line_per_epoch_and_no_bar(tmp_path, capsys):
    """Without --no-progress and with stderr not a terminal (pytest's capture), no carriage
    returns: the 55 KB log of two epochs was a bar redrawn into a file."""
    data = tmp_path / "data"
    assert main(["collect", "point_mass", "--episodes", "4", "--steps", "10", "--out", str(data)]) == 0
    run = tmp_path / "run"
    assert (
        main(
            [
                "train",
                str(data),
                "--out",
                str(run),
                "--epochs",
                "2",
                "--batch-size",
                "4",
                "--window",
                "5",
                "--starts",
                "1",
            ]
        )
        == 0
    )
    out = capsys.readouterr()
    assert "\r" not in out.err and "\r" not in out.out
    assert [line.split()[1] for line in out.out.splitlines() if line.startswith("epoch ")] == ["1/2", "2/2"]
