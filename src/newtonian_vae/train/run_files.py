"""What a run writes and reads: the checkpoint (written atomically after every epoch), the metric
rows, the files a restart or a start selection moves, the data digest a resume checks, TensorBoard.

A restart or a start selection changes several files: the checkpoint that records it is the
commit, and a resume completes the file steps after it (:func:`finish_file_steps`). Every file
step goes through this module's functions, so a test can stop a run at any of them.
"""

from __future__ import annotations

import hashlib
import json
import pickle
import re
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from ..data.episodes import Episodes
from ..errors import UserError
from ..io import atomic_path
from ..models import build_model
from ..models.base import LatentModel
from ..provenance import code_version
from .config import RunConfig, load_run_config


def data_digest(episodes: Episodes) -> str:
    """sha256 of what a run trains on: the environment, ``dt`` and the arrays ``frames``,
    ``actions`` and ``states`` (dtype, shape and bytes), read one episode at a time (memory-mapped
    frames stay on disk). The same episodes saved twice give the same digest."""
    h = hashlib.sha256(f"{episodes.env}|{float(episodes.dt)!r}".encode())
    for a in (episodes.frames, episodes.actions, episodes.states):
        h.update(f"|{a.dtype.str}{a.shape}".encode())
        for episode in a:
            h.update(np.ascontiguousarray(episode).data)
    return h.hexdigest()


def check_same_data(run: Path, run_data: str, run_digest: str | None, data: str, digest: str) -> None:
    """Refuse to resume ``run`` (trained on ``run_data``, digest ``run_digest``) on ``data``
    (digest ``digest``) unless they are the same episodes; a run without a digest (made before it
    was recorded) passes."""
    if run_digest is None or run_digest == digest:
        return
    if run_data == data:
        raise UserError(
            f"--out {run}: {data} has changed since this run trained on it (sha256 {run_digest[:12]} "
            f"then, {digest[:12]} now); give a new --out to train on it"
        )
    raise UserError(
        f"--out {run}: this run was trained on {run_data} (sha256 {run_digest[:12]}), not on {data} "
        f"(sha256 {digest[:12]}); resume it on its own data or give a new --out"
    )


def load_model(run: Path, device: str = "cpu") -> tuple[LatentModel, RunConfig, dict]:
    """The model of the last checkpoint of ``run``, in eval mode, with its config and state."""
    cfg = load_run_config(run)
    path = Path(run) / "checkpoint.pt"
    if not path.exists():
        raise UserError(f"{path}: no checkpoint (train this run first)")
    try:
        state = read_checkpoint(path, device)
        model = build_model(cfg).to(device)
        model.load_state_dict(state["model"])
    except (RuntimeError, KeyError, EOFError, OSError) as e:
        raise UserError(f"{path}: unreadable checkpoint ({type(e).__name__})") from None
    model.eval()
    return model, cfg, state


def read_checkpoint(path: Path, device="cpu") -> dict:
    """A checkpoint's tensors and plain data, loaded with ``weights_only=True``. A file that is not
    a PyTorch checkpoint is named for what it is; one that holds anything else (a pickled object,
    which could run code when loaded) is refused."""
    kind = _not_a_checkpoint(path)
    if kind:
        raise UserError(f"{path}: not a PyTorch checkpoint ({kind}; torch.save writes a zip archive)")
    try:
        return torch.load(path, map_location=device, weights_only=True)
    except pickle.UnpicklingError as e:
        found = re.search(r"Unsupported global: GLOBAL ([\w.]+)", str(e))
        what = f" ({found.group(1)})" if found else ""
        raise UserError(
            f"{path}: refused: holds objects other than tensors and plain data{what}, which could run code when "
            "loaded; save state_dict tensors only"
        ) from None
    except (RuntimeError, EOFError, OSError, ValueError, KeyError, IndexError) as e:
        raise UserError(f"{path}: unreadable checkpoint, damaged or cut short ({type(e).__name__})") from None


def _not_a_checkpoint(path: Path) -> str:
    """What ``path`` is when it is plainly not a checkpoint (``""`` when it may be one): torch.save
    writes a zip archive, and before PyTorch 1.6 a pickle (first byte 0x80)."""
    try:
        with open(path, "rb") as f:
            head = f.read(512)
    except OSError as e:
        return f"cannot be read: {e.strerror}"
    if not head:
        return "an empty file"
    if head[:4] == b"PK\x03\x04" or head[:1] == b"\x80":
        return ""  # a zip archive (maybe cut short: torch.load says so) or a legacy pickle
    if head.startswith(b"\x93NUMPY"):
        return "a NumPy .npy array"
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return "a binary file of another kind"
    return "a text file"


def save_checkpoint(
    path: Path,
    model,
    opt,
    epoch: int,
    cfg: RunConfig,
    monitor,
    stats,
    restarts: list[dict],
    reflected: list[dict],
    starts,
) -> None:
    with atomic_path(path) as tmp:
        torch.save(
            {
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "epoch": epoch,
                "config": cfg.to_dict(),
                "warnings": monitor.warnings,
                "monitor": monitor.state_dict(),
                "latent_stats": stats,
                "attempt": len(restarts),
                "restarts": restarts,
                "reflected": reflected,
                "code": code_version(),
                "starts": asdict(starts),
            },
            tmp,
        )


def copy_text(src: Path, dst: Path) -> None:
    with atomic_path(dst) as tmp:
        tmp.write_text(src.read_text() if src.exists() else "")


def move(src: Path, dst: Path) -> None:
    src.replace(dst)


def remove(path: Path) -> None:
    path.unlink(missing_ok=True)


def finish_file_steps(run: Path, state: dict, log=print) -> None:
    """Complete the file steps that follow a checkpoint which recorded a restart or a start
    selection, if the run stopped between them. The checkpoint is the commit: every step after it
    is repeatable, so a run stopped anywhere resumes with the files of one that never stopped."""
    restarts = state.get("restarts", [])
    attempt = run / f"metrics_attempt{len(restarts) - 1}.jsonl"
    if restarts and not attempt.exists() and (run / "metrics.jsonl").exists():
        log(f"{run}: completing restart {len(restarts)}: the failed attempt's rows go to {attempt.name}")
        move(run / "metrics.jsonl", attempt)
    selected = state.get("starts", {}).get("selected")
    if selected is None:
        return
    kept = run / f"metrics_start{selected}.jsonl"
    if kept.exists():
        log(f"{run}: completing the selection of start {selected + 1}: its rows go to metrics.jsonl")
        copy_text(kept, run / "metrics.jsonl")
        remove(kept)
    for path in sorted(run.glob("start*.pt")):
        remove(path)


def run_train_seconds(run: Path) -> float:
    """Training time of ``run`` over all its epochs, resumed sessions, restarted attempts and
    starts not selected included (from ``metrics*.jsonl``)."""
    paths = [*sorted(Path(run).glob("metrics_attempt*.jsonl")), *sorted(Path(run).glob("metrics_start*.jsonl"))]
    paths.append(Path(run) / "metrics.jsonl")
    return float(
        sum(json.loads(line)["seconds"] for p in paths if p.exists() for line in p.read_text().splitlines() if line)
    )


def truncate_jsonl(path: Path, epoch: int, log=print) -> None:
    """Drop rows past ``epoch`` (an epoch logged but interrupted before its checkpoint) and a torn
    last line (a row cut off as it was written, by a run that appended rows in place: its epoch
    was never checkpointed, since a row is written before its checkpoint)."""
    if not path.exists():
        return
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    rows = []
    for n, line in enumerate(lines, 1):
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            if n < len(lines):
                raise UserError(f"{path}: line {n} is not a JSON row (only a torn last line is repaired)") from None
            log(f"{path}: dropped a torn last line ({len(line)} characters of a row cut off as it was written)")
            continue
        if row["epoch"] <= epoch:
            rows.append(line)
    with atomic_path(path) as tmp:
        tmp.write_text("".join(r + "\n" for r in rows))


def append_jsonl(path: Path, row: dict) -> None:
    """Add ``row`` as the last line, atomically: a run stopped as it writes leaves the file with or
    without the row, never part of it."""
    old = path.read_text() if path.exists() else ""
    with atomic_path(path) as tmp:
        tmp.write_text(old + json.dumps(row) + "\n")


def tensorboard(run: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(str(run / "tensorboard"))
