"""Training loop with atomic checkpoints and exact resumption.

A run directory holds::

    RUN/config.json       resolved run config (data and its digest, environment, dt, model and training settings)
    RUN/checkpoint.pt     model + optimizer + epoch + config, written atomically after every epoch
    RUN/metrics.jsonl     one JSON line per epoch (means over its batches), rewritten atomically
    RUN/metrics_attempt{k}.jsonl, RUN/metrics_start{j}.jsonl
                          the epochs of restarted attempts and of starts not selected
    RUN/tensorboard/      the same metrics for TensorBoard

A restart or a start selection changes several files: the checkpoint that records it is the
commit, and a resume completes the file steps after it (:func:`run_files.finish_file_steps`).

Every epoch re-seeds its random numbers from ``(seed, epoch)``, so a run stopped after any
epoch and started again reaches the same state as one that never stopped.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from ..data.episodes import Episodes
from ..errors import UserError
from ..eval.true_state import latent_stats
from ..io import write_json
from ..models.base import Batch, LatentModel
from ..progress import bar as progress_bar
from . import run_files as files
from .collapse import flipped_axes
from .config import RunConfig, TrainConfig
from .diagnostics import recon_gain, response_row, signed_axes
from .distributed import barrier, broadcast, finite_on_every_rank, loss_fn, mean_over_ranks, rank_and_world
from .run_files import check_same_data, data_digest, read_checkpoint, run_train_seconds
from .schedule import kl_weight
from .starts import decide, start_tag
from .state import Context, Starts, State, fresh
from .windows import WindowSampler


def check_data_size(episodes, t_cfg: TrainConfig, data="the data") -> None:
    """Refuse, before any work, episodes too short for one training window once the validation
    and test frames are held out (the smallest data set that trains: one episode of
    ``window - 1 + val_frames + test_frames`` steps)."""
    held, t1, w = t_cfg.val_frames + t_cfg.test_frames, episodes.frames.shape[1], t_cfg.window
    if t1 - held >= w:
        return
    if held:
        short = (
            f"leave {t1 - held} to train on after --val-frames {t_cfg.val_frames} and --test-frames "
            f"{t_cfg.test_frames}, fewer than"
        )
    else:
        short = "are shorter than"
    raise UserError(
        f"{data}: episodes of {t1} frames {short} one training window (--window {w}); record at least "
        f"{w - 1 + held} steps per episode or lower --window"
    )


def split_frames(episodes, val_frames: int, test_frames: int):
    """``(train, validation)`` parts of every episode in time: the first frames train, the next
    ``val_frames`` validate, the last ``test_frames`` are left out (``validation`` is ``None``
    without ``val_frames``)."""
    held = val_frames + test_frames
    if held == 0:
        return episodes, None
    t1 = episodes.frames.shape[1]
    if t1 - held < 4:
        raise UserError(
            f"--val-frames {val_frames} and --test-frames {test_frames} leave {t1 - held} of the "
            f"episodes' {t1} frames to train on"
        )

    def part(a: int, b: int):
        return replace(
            episodes,
            frames=episodes.frames[:, a:b],
            actions=episodes.actions[:, a : b - 1],
            states=episodes.states[:, a:b],
        )

    train_end = t1 - held
    return part(0, train_end), (part(train_end, train_end + val_frames) if val_frames else None)


@torch.no_grad()
def validation_loss(model: LatentModel, episodes, t_cfg: TrainConfig, device) -> dict[str, float]:
    """The ELBO terms at full KL weight over every window of the held-out frames (fixed noise)."""
    state = torch.random.get_rng_state()
    torch.manual_seed(0)
    length = min(t_cfg.window, episodes.frames.shape[1])
    sampler = WindowSampler(episodes, length, t_cfg.batch_size, device)
    sums, n = {}, 0
    for batch in sampler.epoch(np.random.default_rng(0)):
        _, metrics = model.loss(batch, 1.0)
        for k in ("loss", "recon", "kl"):
            sums[k] = sums.get(k, 0.0) + metrics[k]
        n += 1
    torch.random.set_rng_state(state)
    return {f"val_{k}": v / max(n, 1) for k, v in sums.items()}


def _seed_epoch(seed: int, epoch: int) -> np.random.Generator:
    torch.manual_seed(seed * 100_003 + epoch)
    return np.random.default_rng([seed, epoch])


def train(run: Path, episodes: Episodes, cfg: RunConfig, progress: bool = True, log=print) -> tuple[LatentModel, dict]:
    """Train (or resume) the run in ``run``; return the model and a summary dict.

    ``cfg`` must already be the resolved config (see :func:`~newtonian_vae.workflow.prepare_run`).
    """
    t_cfg = cfg.train
    device = torch.device(t_cfg.device)
    rank, world = rank_and_world()
    if rank != 0:  # one writer: rank 0 logs, writes metrics and checkpoints; every rank trains the same model
        log, progress = (lambda *_: None), False
    cfg = replace(cfg, data_digest=cfg.data_digest or data_digest(episodes))
    st, reused = _open(run, episodes, cfg, device, rank, world, log)
    if reused is not None:
        return st.model, reused
    train_part, val_part = split_frames(episodes, t_cfg.val_frames, t_cfg.test_frames)
    all_frames = torch.from_numpy(train_part.frames.reshape(-1, *train_part.frames.shape[2:])).to(device)
    positions = train_part.states[..., : train_part.action_dim].reshape(len(all_frames), -1)  # (M, 0): no true state
    ctx = Context(run, cfg, device, rank, world, train_part, val_part, all_frames, positions, log)
    if st.epoch == 0:
        st.model.prepare(all_frames)
    if rank == 0:
        if not ctx.ckpt.exists():  # rows of a run stopped before its first checkpoint
            files.truncate_jsonl(run / "metrics.jsonl", 0, log)
        write_json(run / "config.json", cfg.to_dict())
    sampler = WindowSampler(train_part, t_cfg.window, t_cfg.batch_size, device)
    writer = files.tensorboard(run) if rank == 0 else None
    step_loss = loss_fn(st.model, world)
    t0 = time.time()
    summary = {"epochs": st.epoch, "frames_per_s": None}
    stats = None
    while st.epoch < t_cfg.epochs:
        epoch, seed = st.epoch, st.starts.seed(t_cfg, st.restarts)
        row, fps = _train_epoch(ctx, st, step_loss, sampler, seed, progress)
        measured = _reads(t_cfg, epoch)
        if measured or stats is None:  # a run's first epoch here reads, so every checkpoint has statistics
            stats, measured = _measure(ctx, st, row, seed), True
        _log_row(ctx, st, row, writer)
        decision = decide(ctx, st, row, stats, seed)
        if decision.begins_again:  # another attempt, or the next start: from epoch 0
            step_loss = ctx.begin(st)  # its checkpoint records the restart or the start: the commit
            if rank == 0:
                decision.set_aside(run, st.restarts)
            st.epoch, stats = 0, None
            continue
        row, stats = decision.row, decision.stats
        if rank == 0:
            st.save(ctx.ckpt, cfg, epoch + 1, stats)
        summary.update(epochs=epoch + 1, frames_per_s=fps, last=row)
        log(  # one line per epoch, with or without a bar: what a log file keeps
            f"epoch {epoch + 1}/{t_cfg.epochs}  loss {row['loss']:.1f}  recon {row['recon']:.1f}  "
            f"kl {row['kl']:.3f} (w {row['kl_weight']:.3f})  spread "
            + " ".join(f"{row[f'spread_{j}']:.3f}" for j in range(st.model.latent_dim))
            + f"  {fps:.0f} frames/s"
        )
        out_of_time = t_cfg.minutes is not None and time.time() - t0 > 60 * t_cfg.minutes
        if broadcast(out_of_time) if world > 1 else out_of_time:
            if not measured and rank == 0:  # the last checkpoint carries this epoch's latent statistics
                st.model.eval()
                st.save(ctx.ckpt, cfg, epoch + 1, latent_stats(st.model, ctx.all_frames, ctx.positions))
            log(f"stopping after epoch {epoch + 1}: the {t_cfg.minutes} minute budget is spent")
            break
        st.epoch += 1
    if writer is not None:
        writer.close()
    summary.update(
        seconds=time.time() - t0,
        run_seconds=run_train_seconds(run),
        warnings=list(st.monitor.warnings),
        restarts=st.restarts,
        reflected=st.reflected,
        starts=st.starts.candidates,
        selected=st.starts.selected,
    )
    st.model.eval()
    return st.model, summary


def _open(run: Path, episodes: Episodes, cfg: RunConfig, device, rank: int, world: int, log):
    """The run's state: fresh, or read from its checkpoint (on its own data only). A finished run
    comes back with its summary, to be reused as it is."""
    t_cfg, ckpt = cfg.train, run / "checkpoint.pt"
    state = read_checkpoint(ckpt, device) if ckpt.exists() else None
    barrier(world)  # every rank has read the run before rank 0 writes to it
    if state is not None:
        recorded = state.get("config", {})
        check_same_data(run, recorded.get("data"), recorded.get("data_digest"), cfg.data, cfg.data_digest)
    restarts = list(state.get("restarts", [])) if state else []
    reflected = list(state.get("reflected", [])) if state else []
    starts = Starts(**state["starts"]) if state and "starts" in state else Starts()
    st = State(*fresh(cfg, starts.seed(t_cfg, restarts), device), restarts, reflected, starts)
    if state is None:
        return st, None
    st.model.load_state_dict(state["model"])
    st.opt.load_state_dict(state["optimizer"])
    for group in st.opt.param_groups:  # the run's config is the source of truth, as for every other setting
        group["lr"] = t_cfg.lr
    st.epoch = state["epoch"]
    st.monitor.load_state_dict(state.get("monitor", {"warnings": state.get("warnings", [])}))
    if rank == 0:
        files.finish_file_steps(run, state, log)
        files.truncate_jsonl(run / "metrics.jsonl", st.epoch, log)
    if st.epoch < t_cfg.epochs:
        log(f"resuming {run} from epoch {st.epoch}")
        return st, None
    log(f"reusing {run}: trained to epoch {st.epoch} of {t_cfg.epochs}")  # no config rewrite, no new log files
    rows = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines() if x]
    st.model.eval()
    return st, {
        "epochs": st.epoch,
        "frames_per_s": rows[-1]["frames_per_s"] if rows else None,
        "last": rows[-1] if rows else None,
        "seconds": 0.0,
        "run_seconds": run_train_seconds(run),
        "warnings": list(st.monitor.warnings),
        "restarts": restarts,
        "reflected": reflected,
        "starts": starts.candidates,
        "selected": starts.selected,
        "reused": True,
    }


def _train_epoch(ctx: Context, st: State, step_loss, sampler: WindowSampler, seed: int, progress: bool):
    """One pass over the windows of the training episodes: the epoch's mean metrics and frames/s."""
    t_cfg, epoch, world = ctx.cfg.train, st.epoch, ctx.world
    rng = _seed_epoch(seed, epoch)
    sums: dict[str, float] = {}
    n_batches = sampler.batches_per_epoch()
    frames, t_epoch = 0, time.time()
    bar = progress_bar(total=n_batches, desc=f"epoch {epoch + 1}/{t_cfg.epochs}", progress=progress, leave=False)
    st.model.train()
    st.model.hold_transition(epoch)
    for i, batch in enumerate(sampler.epoch(rng)):
        beta = kl_weight(epoch + i / n_batches, t_cfg.kl_start, t_cfg.kl_end, t_cfg.kl_low, t_cfg.kl_high)
        if world > 1:  # this rank's share of the batch: the averaged gradient is the whole batch's
            batch = Batch(batch.frames[ctx.rank :: world], batch.actions[ctx.rank :: world])
        loss, metrics = step_loss(batch, beta)
        if not finite_on_every_rank(loss, world):
            raise _non_finite("loss", epoch, i, ctx.ckpt, t_cfg.lr)
        st.opt.zero_grad(set_to_none=True)
        loss.backward()
        if t_cfg.grad_clip > 0:
            norm = torch.nn.utils.clip_grad_norm_(st.model.parameters(), t_cfg.grad_clip)
            if not torch.isfinite(norm):  # the step would write NaN into every parameter it clips
                raise _non_finite("gradient", epoch, i, ctx.ckpt, t_cfg.lr)
        st.opt.step()
        for k, v in metrics.items():
            sums[k] = sums.get(k, 0.0) + v
        frames += batch.frames.shape[0] * batch.frames.shape[1]
        fps = frames / max(time.time() - t_epoch, 1e-9)
        bar.set_postfix(loss=f"{metrics['loss']:.1f}", kl=f"{metrics['kl']:.2f}", fps=f"{fps:.0f}")
        bar.update()
    bar.close()
    sums = mean_over_ranks(sums, world)  # the epoch's metrics over every rank's share of the batches
    row = {k: v / n_batches for k, v in sums.items()}
    row.update(epoch=epoch + 1, frames_per_s=fps, seconds=time.time() - t_epoch)
    return row, fps


def _reads(t_cfg: TrainConfig, epoch: int) -> bool:
    """Whether epoch ``epoch`` (from 0) takes its readings: every ``measure_every``-th epoch, and the
    epochs whose readings decide (the early check's, the start selection's) and the last."""
    e = epoch + 1
    return e % t_cfg.measure_every == 0 or e in (
        t_cfg.restart_epoch,
        min(t_cfg.select_epoch, t_cfg.epochs),
        t_cfg.epochs,
    )


def _measure(ctx: Context, st: State, row: dict, seed: int) -> dict:
    """Add the epoch's readings to ``row`` (the action response, the decoder's use of the latent,
    the validation ELBO; then, logged only, the latent against the true state), mirroring at the
    early check an axis that the action moves the wrong way. Returns the latent's statistics."""
    t_cfg, model, epoch = ctx.cfg.train, st.model, st.epoch
    model.eval()
    row.update(response_row(model, ctx.episodes, ctx.device), recon_gain=recon_gain(model, ctx.all_frames))
    if ctx.val_episodes is not None:
        row.update(validation_loss(model, ctx.val_episodes, t_cfg, ctx.device))
    if ctx.world > 1:  # rank 0's row (its share of the batches) drives every rank's decisions
        row.update(broadcast(row))
    row["attempt"] = len(st.restarts)
    if epoch + 1 == t_cfg.restart_epoch and t_cfg.reflect_flipped and signed_axes(model):
        for i in flipped_axes(row):
            r_i = row[f"response_{i}"]
            model.reflect_axis(i, st.opt)
            row[f"response_{i}"] = -r_i  # x_i -> -x_i negates its measured response exactly
            st.reflected.append({"seed": seed, "epoch": epoch + 1, "axis": i, "response": r_i})
            ctx.log(f"epoch {epoch + 1}: mirrored latent axis {i}, which action {i} moved the wrong way ({r_i:+.3g})")
    stats = latent_stats(model, ctx.all_frames, ctx.positions)
    if stats["folded"] is not None:
        row["folded"] = stats["folded"]
    for i, c in enumerate(stats["corr"] or []):
        row[f"corr_{i}"] = c
    for w in st.monitor.update(row):
        ctx.log(f"{start_tag(t_cfg, st.starts)}warning: {w}")
    row["warnings"] = len(st.monitor.warnings)
    return stats


def _log_row(ctx: Context, st: State, row: dict, writer) -> None:
    if ctx.rank == 0:
        files.append_jsonl(ctx.run / "metrics.jsonl", row)
    if writer is not None:
        for k, v in row.items():
            writer.add_scalar(f"train/{k}", v, st.epoch + 1)
        writer.flush()


def _non_finite(what: str, epoch: int, batch: int, ckpt: Path, lr: float) -> UserError:
    """The one-line error for a non-finite loss or gradient in batch ``batch`` of epoch ``epoch``
    (both from 0). The checkpoint on disk is the one of the last finished epoch, ``epoch`` (a
    resume replays the same batches, so only another learning rate gets past them)."""
    lower = lr / 3 if f"{lr / 3:.2g}" != f"{TrainConfig.lr:.2g}" else lr / 4  # the default --lr is not taken
    way_out = f"a lower --lr than the run's {lr:g} (e.g. --lr {lower:.2g})"
    where = f"non-finite {what} at epoch {epoch + 1}, batch {batch + 1}"
    if not ckpt.exists():
        return UserError(f"{where}, before the first checkpoint (nothing is kept): train again with {way_out}")
    return UserError(
        f"{where}: stopped; the last good checkpoint is epoch {epoch} ({ckpt}); run the same command "
        f"again with {way_out}: the run resumes from it at that rate"
    )
