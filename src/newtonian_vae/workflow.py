"""The steps every pipeline is made of, below the CLI: make an environment, train (or resume) a
run, evaluate its latent on held-out rollouts, run P/PID/MPC control from pixels. ``commands``
(the CLI), ``pipeline``, ``compare``, ``sweep``, ``demo`` and ``imitation`` call these; nothing
here imports them."""

from __future__ import annotations

import shutil
import sys
from contextlib import nullcontext
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from . import envs
from .control.evaluate import ControlConfig, run_control
from .data.collect import random_rollouts
from .data.episodes import Episodes
from .data.importer import RECORDED
from .errors import UserError
from .eval import latent as lat
from .eval import plots
from .io import LOCK_NAME, atomic_path, folder_lock, replace_outputs
from .train.config import TrainConfig, is_run, load_run_config
from .train.run_files import check_same_data, data_digest, load_model
from .train.trainer import check_data_size, train


def make_env(name: str, image_size: int | None = None) -> envs.Env:
    """Environment ``name`` (a one-line error for recorded data or an unknown name), rendering
    ``image_size`` square frames (a run's ``cfg.image_size``; the environment's default if ``None``)."""
    if name == RECORDED:
        raise UserError(
            "this run's data are recorded episodes (nvae import): no simulator and no true state, which this "
            "command needs; train and segmentation work on them"
        )
    try:
        return envs.make(name, image_size)
    except envs.UnknownEnvironment as e:
        raise UserError(str(e)) from None


def _stderr(message: str) -> None:
    print(message, file=sys.stderr)


def check_env_revision(env: str, revision: int | None, source, log=_stderr) -> None:
    """Refuse data (or a run trained on data) that ``env`` rendered in another revision than
    today's :attr:`~.envs.base.Env.revision`: their frames are another simulator's. Data that predate the
    record (``revision`` ``None``) of an environment that has changed since get one warning line."""
    if env == RECORDED or env not in envs.names():
        return
    cls = envs.env_class(env)
    now = cls.revision
    if revision is not None and int(revision) != now:
        notes = cls.revision_notes
        changed = "; ".join(f"revision {r}: {notes[r]}" for r in sorted(notes) if r > revision)
        raise UserError(
            f"{source}: collected in {env} revision {revision}, but this release simulates revision {now}"
            + (f" ({changed})" if changed else "")
            + "; collect new data and train on them"
        )
    if revision is None and now > 1:
        log(
            f"warning: {source}: no {env} revision recorded (collected before revisions were); {env} is at "
            f"revision {now} ({cls.revision_notes.get(now, '')}): results are only valid if the data are as new"
        )


def run_env(cfg, run, log=_stderr) -> envs.Env:
    """The environment run ``run`` (config ``cfg``) was trained in, checked to be the revision its
    data were collected in (:func:`check_env_revision`)."""
    check_env_revision(cfg.env, cfg.env_revision, run, log)
    return make_env(cfg.env, cfg.image_size)


def check_run_folder(out: Path) -> None:
    """Refuse ``out`` as a run folder unless it is absent, empty or a run (its lock file aside)."""
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    if out.is_dir() and any(p.name != LOCK_NAME for p in out.iterdir()) and not is_run(out):
        raise UserError(f"--out {out}: exists, is not empty and is not a run directory")


def prepare_run(out: Path, episodes: Episodes, fresh_cfg, log=print) -> tuple[object, bool]:
    """Resolve the config of run ``out``: a new run takes ``fresh_cfg`` and the digest of
    ``episodes``. An existing run resumes only on its own data (the same environment, action and
    image size, and the same digest where it recorded one) and keeps its own settings except the
    budget (``epochs``, ``minutes``) and a learning rate other than the default (the way past a
    non-finite loss), and how often it reads (``measure_every``: the same weights); one line names
    the other settings of ``fresh_cfg`` that differ from the run's, which it ignores. Returns (config, is_new)."""
    check_run_folder(out)
    check_env_revision(episodes.env, episodes.env_revision, fresh_cfg.data or "the data", log)
    digest = data_digest(episodes)
    if not is_run(out):
        check_data_size(episodes, fresh_cfg.train, fresh_cfg.data)
        return replace(fresh_cfg, data_digest=digest, env_revision=episodes.env_revision), True
    cfg = load_run_config(out)
    if cfg.env != episodes.env or cfg.action_dim != episodes.action_dim or cfg.image_size != episodes.image_size:
        raise UserError(f"--out {out}: this run was trained on {cfg.env} data, not on this {episodes.env} data")
    check_same_data(out, cfg.data, cfg.data_digest, fresh_cfg.data, digest)
    cfg.data_digest = digest  # a run made before digests were recorded records the data it goes on with
    cfg.train.epochs, cfg.train.minutes = fresh_cfg.train.epochs, fresh_cfg.train.minutes
    cfg.train.measure_every = fresh_cfg.train.measure_every
    lr = fresh_cfg.train.lr
    if lr != TrainConfig.lr and lr != cfg.train.lr:
        log(f"--out {out}: --lr {lr:g} in place of the run's {cfg.train.lr:g}")
        cfg.train.lr = lr
    ignored = _ignored_settings(fresh_cfg, cfg)
    if ignored:
        log(
            f"--out {out}: the run keeps its own settings, so these are ignored: {', '.join(ignored)} (a resume "
            "takes only --epochs, --minutes, --measure-every and a --lr other than the default)"
        )
    return cfg, False


#: Settings that come from the data, not from the command (compared by :func:`check_same_data`).
_FROM_DATA = {"data", "data_digest", "env_revision", "env", "dt", "action_dim", "image_size", "kind", "newtonian.dt"}


def _ignored_settings(fresh_cfg, cfg) -> list[str]:
    """``--flag value (the run's: value)`` for each setting of the run's model and training whose
    value in ``fresh_cfg`` differs from the run's ``cfg``."""
    section = {"e2c": "e2c", "vae": "vae"}.get(cfg.model, "newtonian")  # the newtonian variants share one
    fresh, run = fresh_cfg.to_dict(), cfg.to_dict()
    keys = ["model", *(f"{sec}.{k}" for sec in ("train", section) for k in run[sec])]
    out = []
    for key in keys:
        sec, _, name = key.rpartition(".")
        a, b = (fresh[sec].get(name) if sec else fresh.get(name)), (run[sec][name] if sec else run[name])
        if key not in _FROM_DATA and a != b:
            out.append(f"--{name.replace('_', '-')} {a} (the run's: {b})")
    return out


def run_training(
    out: Path, episodes: Episodes, fresh_cfg, progress: bool = True, rank: int = 0, log=print
) -> tuple[object, dict]:
    """Train or resume ``out``, its one writer (:func:`io.folder_lock`, rank 0 holds it); a new run that
    fails before its first checkpoint leaves nothing."""
    check_run_folder(out)  # before the lock file is made in it
    existed = out.exists()
    with folder_lock(out) if rank == 0 else nullcontext():
        try:
            cfg, is_new = prepare_run(out, episodes, fresh_cfg, log=log if rank == 0 else (lambda *_: None))
        except BaseException:
            if rank == 0 and not is_run(out):  # refused: leave the folder as it was
                shutil.rmtree(out) if not existed else (out / LOCK_NAME).unlink(missing_ok=True)
            raise
        try:
            return train(out, episodes, cfg, progress=progress, log=log)
        except BaseException:
            if rank == 0 and is_new and not (out / "checkpoint.pt").exists():
                if existed:
                    for child in out.iterdir():
                        shutil.rmtree(child) if child.is_dir() else child.unlink()
                else:
                    shutil.rmtree(out, ignore_errors=True)
            raise


#: Grid points per coordinate of the fold map (``eval/fold_map.png``).
FOLD_GRID = 33


def _position_grid(env: envs.Env, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames ``(n * n, H, W, 3)`` rendered over the first two position coordinates (row-major,
    the others at the middle of their range), with the two coordinates' grid values."""
    low, high = (np.asarray(b, float) for b in env.position_range)
    g0, g1 = np.linspace(low[0], high[0], n), np.linspace(low[1], high[1], n)
    mid = (low + high) / 2
    frames = np.stack([env.render_position(np.concatenate([[a, b], mid[2:]])) for a in g0 for b in g1])
    return g0, g1, frames


def data_seed(cfg) -> int | None:
    """The seed the run's training data were collected with (``episodes.npz``'s ``seed``), for figure
    titles; ``None`` when the data file is gone or unreadable."""
    try:
        path = Path(cfg.data)
        with np.load(path / "episodes.npz" if path.is_dir() else path, allow_pickle=False) as z:
            return int(z["seed"])
    except (OSError, KeyError, ValueError, TypeError):
        return None


def evaluate_run(run: Path, episodes: int, steps: int, seed: int, device: str = "cpu") -> dict:
    model, cfg, _ = load_model(run, device)
    seeds = plots.seed_text(training=cfg.train.seed, data=data_seed(cfg), held_out=seed)
    env = run_env(cfg, run)
    try:
        held_out = random_rollouts(env, episodes, steps, seed, progress=False)
        names, goal_names = env.position_names, env.goal_names
        g0, g1, grid_frames = _position_grid(env, FOLD_GRID)
    finally:
        env.close()
    frames = torch.from_numpy(held_out.frames.reshape(-1, *held_out.frames.shape[2:])).to(device)
    x = model.encode_mean(frames).cpu().numpy()
    positions = held_out.states[..., : len(names)].reshape(-1, len(names))
    summary = lat.latent_summary(x, positions, names, goal_names)
    x_episodes = x.reshape(*held_out.frames.shape[:2], -1)
    response = lat.action_response(x_episodes, held_out.actions)
    summary["action_response"] = response.tolist()
    summary["axes_against_action"] = lat.axes_against_action(response)
    if model.designated_position and x.shape[1] == held_out.action_dim:
        rel = lat.local_action_response(x_episodes, held_out.actions)
        summary["weak_response"] = lat.weak_response_fraction(rel)
    out = run / "eval"
    figures = ["latent_space.png", "latent_vs_true.png", "reconstructions.png"]
    by_coordinate = {m["coordinate"]: m["axis"] for m in summary["axes"]}
    pair = [by_coordinate.get(n) for n in names[:2]]
    if None not in pair:
        xg = model.encode_mean(torch.from_numpy(grid_frames).to(device)).cpu().numpy()
        rel = lat.fold_map(xg[:, pair].reshape(len(g0), len(g1), 2), g0, g1)
        summary["fold"] = {"axes": pair, "grid": [len(g0), len(g1)], **lat.fold_summary(rel)}
        plots.fold_map(
            rel,
            g0,
            g1,
            names,
            out / "fold_map.png",
            f"{cfg.model} on {cfg.env} ({seeds}): x[{pair[0]}], x[{pair[1]}] folded on "
            f"{summary['fold']['folded_fraction']:.1%} of the grid",
        )
        figures.append("fold_map.png")
    shown = tuple(m["axis"] for m in summary["axes"][:2])
    plots.latent_scatter(
        x,
        positions,
        out / "latent_space.png",
        f"{cfg.model} on {cfg.env} ({seeds}): latent of {episodes} held-out episodes, coloured by the true position",
        shown,
        names=names,
    )
    with atomic_path(out / plots.LATENT_POINTS, suffix=".npz") as tmp:  # for figures of several runs
        np.savez(tmp, x=x, positions=positions, axes=np.array(shown), names=np.array(names))
    plots.latent_vs_true(
        x,
        positions,
        summary["axes"],
        names,
        out / "latent_vs_true.png",
        title=f"{cfg.model} on {cfg.env} ({seeds})",
    )
    # Reconstructions and one-step predictions of held-out episode 0.
    ep_frames = frames.view(*held_out.frames.shape)[0]
    with torch.no_grad():
        xs = model.encode_mean(ep_frames)
        recon = model.decode(xs)
        u = torch.from_numpy(held_out.actions[0]).to(device)
        try:  # x_{t+1} predicted from x_{t-1}, x_t and u_t, for t >= 1
            pred = model.decode(model.imagine(xs[:-2], xs[1:-1], u[1:, None])[:, 0])
        except NotImplementedError:
            pred = None
    t = np.arange(2, min(12, len(ep_frames)))
    to_u8 = lambda im: (im.clamp(0, 1).movedim(-3, -1) * 255).round().byte().cpu().numpy()  # noqa: E731
    rows = [("real I_t", ep_frames[t].cpu().numpy()), ("reconstruction", to_u8(recon[t]))]
    if pred is not None:
        rows.append(("one-step prediction", to_u8(pred[t - 2])))
    plots.frame_rows(
        rows,
        out / "reconstructions.png",
        title=f"{cfg.model} on {cfg.env} ({seeds}): held-out episode 0, frames t = {t[0]}..{t[-1]}",
    )
    replace_outputs(
        out,
        [*figures, *(Path(f).with_suffix(".pdf").name for f in figures), plots.LATENT_POINTS],
        earlier=("latent_space.*", "latent_vs_true.*", "reconstructions.*", "fold_map.*", plots.LATENT_POINTS),
    )
    summary.update(
        run=str(run),
        env=cfg.env,
        model=cfg.model,
        held_out={"episodes": episodes, "steps": steps, "seed": seed},
        figures=[str(out / f) for f in figures],
    )
    summary["transition"] = model.dynamics_summary(xs, u)
    return summary


def control_run(
    run: Path,
    gains_list,
    episodes: int,
    steps: int,
    seed: int,
    anti_windup: bool = True,
    units: str = "range",
    device: str = "cpu",
    mpc=None,
) -> dict:
    """PID/P control for every gains in ``gains_list``, plus MPC when ``mpc`` (a
    :class:`~.control.cem.CEMConfig`) is given and the model has latent dynamics."""
    model, cfg, state = load_model(run, device)
    env = run_env(cfg, run)
    results = {}
    try:
        for gains in gains_list:
            ccfg = ControlConfig(episodes, steps, gains=gains, anti_windup=anti_windup, units=units, seed=seed)
            label = gains.label()
            if label in results:
                label = f"{label} K_p={gains.K_p:g},K_i={gains.K_i:g},K_d={gains.K_d:g}"
            results[label] = run_control(model, env, ccfg, state.get("latent_stats"))
        if mpc is not None:
            ccfg = ControlConfig(episodes, steps, units=units, seed=seed, controller="mpc", cem=mpc)
            try:
                results["MPC"] = run_control(model, env, ccfg, state.get("latent_stats"))
            except NotImplementedError as e:
                if len(gains_list) == 0:
                    raise UserError(f"--mpc: {e}") from None
        threshold = env.success_threshold
    finally:
        env.close()
    out = run / "control"
    seeds = plots.seed_text(training=cfg.train.seed, data=data_seed(cfg), goals=seed)
    plots.convergence(
        results,
        threshold,
        out / "convergence.png",
        f"true distance to goal ({env.distance_unit})",
        title=f"{cfg.model} on {cfg.env}, run {run.name} ({seeds})",
    )
    figures = [str(out / "convergence.png")]
    for label, res in results.items():
        path = out / f"trajectories_{label.split()[0]}.png"
        plots.latent_trajectories(res, path, model=cfg.model, env=cfg.env, seeds=seeds)
        figures.append(str(path))
    written = [Path(f).name for f in figures]
    written += [Path(f).with_suffix(".pdf").name for f in written]
    replace_outputs(out, written, earlier=("convergence.*", "trajectories_*.png", "trajectories_*.pdf"))
    return {"run": str(run), "env": cfg.env, "threshold": threshold, "controllers": results, "figures": figures}
