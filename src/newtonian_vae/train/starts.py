"""The decisions a run takes between epochs, from what a user with recorded data has: the early
check (restart an attempt whose decoder ignores the latent or whose axis the action moves the wrong
way or too weakly) and, with several starts, the selection of the one whose decoder uses its
latent most (``recon_gain``)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from enum import Enum
from pathlib import Path

from . import run_files as files
from .collapse import early_failures
from .config import TrainConfig
from .diagnostics import signed_axes
from .distributed import barrier
from .run_files import read_checkpoint
from .state import Context, Starts, State, attempts


class After(Enum):
    """What a run does after an epoch's readings."""

    GO_ON = "go on"  # this attempt's next epoch
    RESTART = "restart"  # the early check failed: the next attempt, from epoch 0
    NEXT_START = "next start"  # this start is kept aside: the next start, from epoch 0
    SELECTED = "selected"  # every start has run: the selected one goes on (its row and statistics)


@dataclass
class Decision:
    """The decision after an epoch (:func:`decide`) and the epoch's row and latent statistics to go
    on with (the selected start's, where a start other than this one was selected)."""

    after: After
    row: dict
    stats: dict

    @property
    def begins_again(self) -> bool:
        return self.after in (After.RESTART, After.NEXT_START)

    def set_aside(self, run: Path, restarts: list) -> None:
        """The metric rows of the attempt or start that ends here: kept beside the run for a restart
        (``metrics_attemptK.jsonl``), dropped for a start kept aside (its copy was made when it was)."""
        if self.after is After.RESTART:
            files.move(run / "metrics.jsonl", run / f"metrics_attempt{len(restarts) - 1}.jsonl")
        elif self.after is After.NEXT_START:
            files.remove(run / "metrics.jsonl")


def decide(ctx: Context, st: State, row: dict, stats: dict, seed: int) -> Decision:
    """After an epoch: the early check (:func:`early_check`), then the start selection
    (:func:`select_start`)."""
    if early_check(ctx, st, row, seed):
        return Decision(After.RESTART, row, stats)
    return select_start(ctx, st, row, stats, seed) or Decision(After.GO_ON, row, stats)


def start_tag(t_cfg: TrainConfig, starts: Starts) -> str:
    """A start still being compared says whose message it is (dropped if the start is)."""
    return f"start {starts.start + 1}/{t_cfg.starts}: " if t_cfg.starts > 1 and starts.selected is None else ""


def early_check(ctx: Context, st: State, row: dict, seed: int) -> bool:
    """After ``restart_epoch``: whether this attempt fails the early check (a decoder that ignores
    the latent, an axis the action moves the wrong way or too weakly) and is to start again."""
    t_cfg, epoch = ctx.cfg.train, st.epoch
    if epoch + 1 != t_cfg.restart_epoch or t_cfg.restarts <= 0:
        return False
    dt = st.model.known_dt
    reasons = early_failures(row, flips=signed_axes(st.model), dt=dt, weak_ratio=t_cfg.restart_weak_ratio)
    if not reasons:
        return False
    if attempts(st.restarts, st.starts.current) == t_cfg.restarts:
        failed = f"epoch {epoch + 1}: failed the early check ({'; '.join(reasons)}); no restarts left"
        st.monitor.warnings.append(failed)
        ctx.log(f"{start_tag(t_cfg, st.starts)}warning: {st.monitor.warnings[-1]}")
        return False
    st.restarts.append({"seed": seed, "epoch": epoch + 1, "reasons": reasons, "start": st.starts.current})
    if st.starts.selected is not None:  # the selected start fails a later check: its next seed, not its own
        st.restarts[-1]["after_selection"] = True
    ctx.log(
        f"restart {attempts(st.restarts, st.starts.current)}/{t_cfg.restarts}: seed {seed} failed the check after "
        f"epoch {epoch + 1} ({'; '.join(reasons)}); starting again with seed {st.starts.seed(t_cfg, st.restarts)}"
    )
    return True


def select_start(ctx: Context, st: State, row: dict, stats: dict, seed: int) -> Decision | None:
    """At ``select_epoch`` of a run with several starts: :attr:`After.NEXT_START` when this start is
    kept aside for the next one, :attr:`After.SELECTED` with the row and statistics of the start
    selected once all have run (the best decoder use of its latent, ``recon_gain``); else ``None``."""
    t_cfg, run, epoch = ctx.cfg.train, ctx.run, st.epoch
    starts = st.starts
    if not (t_cfg.starts > 1 and starts.selected is None and epoch + 1 == min(t_cfg.select_epoch, t_cfg.epochs)):
        return None
    starts.candidates.append({"start": starts.start, "seed": seed, "recon_gain": row["recon_gain"]})
    ctx.log(
        f"start {starts.start + 1}/{t_cfg.starts} (seed {seed}): recon gain {row['recon_gain']:.1f} "
        f"nats/frame at epoch {epoch + 1}"
    )
    if len(starts.candidates) < t_cfg.starts:  # keep this start aside and begin the next
        if ctx.rank == 0:
            st.save(run / f"start{starts.start}.pt", ctx.cfg, epoch + 1, stats)
            files.copy_text(run / "metrics.jsonl", run / f"metrics_start{starts.start}.jsonl")
        starts.start += 1
        return Decision(After.NEXT_START, row, stats)
    best = max(starts.candidates, key=lambda c: c["recon_gain"])
    starts.selected = best["start"]
    ctx.log(f"selected start {best['start'] + 1} (seed {best['seed']}, recon gain {best['recon_gain']:.1f})")
    if best["start"] != starts.start:
        barrier(ctx.world)
        kept = read_checkpoint(run / f"start{best['start']}.pt", ctx.device)
        st.model.load_state_dict(kept["model"])
        st.opt.load_state_dict(kept["optimizer"])
        st.monitor.load_state_dict(kept["monitor"])
        stats = kept["latent_stats"]
        row = json.loads((run / f"metrics_start{best['start']}.jsonl").read_text().splitlines()[-1])
        barrier(ctx.world)  # every rank has read the kept start before rank 0 removes its files
        if ctx.rank == 0:
            files.copy_text(run / "metrics.jsonl", run / f"metrics_start{starts.start}.jsonl")
    if ctx.rank == 0:  # the checkpoint records the selection: the commit; the steps after it repeat on resume
        st.save(ctx.ckpt, ctx.cfg, epoch + 1, stats)
        files.finish_file_steps(run, {"starts": asdict(starts)}, log=lambda *_: None)
    return Decision(After.SELECTED, row, stats)
