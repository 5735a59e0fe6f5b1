"""The CLI's commands: each composes environments, data, models, control and evaluation."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from .data.collect import random_rollouts
from .data.demos import record_demonstrations
from .data.episodes import Episodes, load
from .errors import UserError
from .io import write_json
from .protocol import DEFAULT_GAINS
from .provenance import stamped
from .reports import DmpReport, ImitationReport
from .workflow import FOLD_GRID, control_run, evaluate_run, prepare_run, run_training  # noqa: F401
from .workflow import make_env as _make_env


def _data_target(args) -> Path:
    """``--out DIR``'s ``episodes.npz``, refusing a non-directory and, without ``--overwrite``, existing data."""
    out = Path(args.out)
    target = out / "episodes.npz"
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    if target.exists() and not args.overwrite:
        raise UserError(f"--out {out}: already holds episodes.npz (pass --overwrite to replace it)")
    return target


def _check_positive(**values) -> None:
    for name, v in values.items():
        if v is not None and v < 1:
            raise UserError(f"--{name.replace('_', '-')} must be at least 1, got {v}")


def _device(name: str) -> str:
    if name not in ("cpu", "cuda") and not name.startswith("cuda:"):
        raise UserError(f"--device must be cpu or cuda, got {name!r}")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise UserError("--device cuda: no CUDA device is available")
    return name


# ---------------------------------------------------------------- collect
def collect(args: argparse.Namespace) -> int:
    _check_positive(episodes=args.episodes, steps=args.steps, demos=args.demos, action_hold=args.action_hold)
    if args.limit_margin < 0:
        raise UserError(f"--limit-margin must not be negative, got {args.limit_margin}")
    target = _data_target(args)
    env = _make_env(args.env)
    try:
        t0 = time.time()
        if args.demos:
            try:
                episodes = record_demonstrations(env, args.demos, args.steps, args.seed, progress=not args.no_progress)
            except NotImplementedError as e:
                raise UserError(f"--demos: {e}") from None
        else:
            episodes = random_rollouts(
                env, args.episodes, args.steps, args.seed, not args.no_progress, args.action_hold, args.limit_margin
            )
        seconds = time.time() - t0
    finally:
        env.close()
    episodes.save(target)
    n = episodes.num_episodes * args.steps
    kind = "demonstrations" if args.demos else "episodes"
    print(f"wrote {target}: {episodes.num_episodes} {kind} x {args.steps} steps ({n / seconds:.0f} steps+renders/s)")
    if args.demos:
        from .eval.plots import frame_grid

        frame_grid(episodes.frames[0], target.parent / "demonstration_0.png")
        print(f"first demonstration as a frame grid: {target.parent / 'demonstration_0.png'}")
    return 0


# ---------------------------------------------------------------- train
def _train_flag_keys() -> dict[str, str]:
    """Each ``nvae train`` flag's setting: ``model``, ``codec.NAME`` (an encoder / decoder field,
    which every model gets), else ``newtonian.NAME`` or ``train.NAME``."""
    from dataclasses import fields

    from .models.codec import CodecConfig
    from .models.newtonian import NewtonianConfig
    from .train.config import TrainConfig

    keys = {"model": "model"}
    for section, cls in (("train", TrainConfig), ("newtonian", NewtonianConfig), ("codec", CodecConfig)):
        keys |= {f.name: f"{section}.{f.name}" for f in fields(cls)}  # later sections win: codec over newtonian
    return keys


def _train_config_from_args(args, episodes: Episodes):
    """``nvae train``'s config: the defaults, the environment's settings, ``--preset`` and the flags
    given, in that order (:func:`settings.resolve`)."""
    from .settings import resolve

    keys = _train_flag_keys()
    flags = {keys[dest]: value for dest, value in vars(args).items() if dest in keys and value is not None}
    flags["train.device"] = _device(args.device)
    return resolve(
        env=episodes.env,
        dt=episodes.dt,
        action_dim=episodes.action_dim,
        image_size=episodes.image_size,
        data=str(Path(args.data).resolve()),
        preset=getattr(args, "preset", None),
        flags=flags,
    ).config


def _distributed(device: str) -> tuple[int, int]:
    """Join the process group that ``torchrun`` describes in the environment (gloo on CPU, NCCL on
    GPUs, one GPU per local rank); ``(rank, world size)``, ``(0, 1)`` without torchrun."""
    import os

    import torch.distributed as dist

    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world == 1 or dist.is_initialized():
        return (dist.get_rank(), dist.get_world_size()) if dist.is_initialized() else (0, 1)
    dist.init_process_group("nccl" if device.startswith("cuda") else "gloo")
    return dist.get_rank(), world


def train(args: argparse.Namespace) -> int:
    episodes = load(args.data, mmap=True)  # frames read in place: data sets larger than memory
    fresh = _train_config_from_args(args, episodes)
    rank, world = _distributed(fresh.train.device)
    if world > 1 and fresh.train.device.startswith("cuda"):
        import os
        from dataclasses import replace

        fresh = replace(fresh, train=replace(fresh.train, device=f"cuda:{os.environ.get('LOCAL_RANK', '0')}"))
    out = Path(args.out)
    try:
        model, summary = run_training(out, episodes, fresh, progress=not args.no_progress and rank == 0, rank=rank)
    finally:
        if world > 1:
            import torch.distributed as dist

            dist.destroy_process_group()
    if rank != 0:
        return 0
    if world > 1:
        print(f"trained on {world} processes (torch.distributed, {'nccl' if 'cuda' in fresh.train.device else 'gloo'})")
    print(model.describe())
    fps = summary["frames_per_s"]
    print(
        f"trained {out} to epoch {summary['epochs']} in {summary['seconds']:.0f} s"
        + (f" ({fps:.0f} frames/s)" if fps else "")
    )
    for w in summary["warnings"]:
        print(f"warning: {w}")
    return 0


# ---------------------------------------------------------------- eval
def eval(args: argparse.Namespace) -> int:  # noqa: A001
    _check_positive(episodes=args.episodes, steps=args.steps)
    result = evaluate_run(Path(args.run), args.episodes, args.steps, args.seed, _device(args.device))
    for m in result["axes"]:
        print(f"latent axis {m['axis']} <-> true {m['coordinate']}: correlation {m['correlation']:+.4f}")
    print(f"best linear map from latent to position: RMS error {result['linear_fit_rmse']:.4f}")
    for i in result["axes_against_action"]:
        print(
            f"warning: latent axis {i} accelerates against action {i} on held-out episodes "
            f"({result['action_response'][i][i]:+.3g} per unit action); P-control along it diverges"
        )
    if "weak_response" in result:
        weak = ", ".join(f"{w:.1%}" for w in result["weak_response"])
        print(f"frames where the action's local effect on each axis is weak or reversed (< 1/4 of its mean): {weak}")
    r2 = ", ".join(f"{v:.4f}" for v in result["cubic_fit_r2"])
    print(f"latent axes as cubic polynomials of the true position: R^2 {r2}")
    if "fold" in result:
        f = result["fold"]
        print(
            f"latent orientation over a {f['grid'][0]}x{f['grid'][1]} grid of true positions: folded on "
            f"{f['folded_fraction']:.1%}, nearly flat (< 0.2 of the median Jacobian) on {f['weak_fraction']:.1%}"
        )
    print("figures: " + ", ".join(result["figures"]))
    if args.json:
        write_json(args.json, stamped(result))
    return 0


# ---------------------------------------------------------------- control
def _parse_gains(values):
    from .control.pid import PIDGains

    try:
        return [PIDGains.parse(v) for v in (DEFAULT_GAINS if values is None else values)]
    except ValueError as e:
        raise UserError(str(e)) from None


def control(args: argparse.Namespace) -> int:
    _check_positive(episodes=args.episodes, steps=args.steps)
    gains = _parse_gains(args.gains)
    mpc = None
    if args.mpc:
        from .control.cem import CEMConfig

        try:
            mpc = CEMConfig(args.cem_horizon, args.cem_population, args.cem_elites, args.cem_iterations)
        except ValueError as e:
            raise UserError(str(e).replace("cem.", "--cem-")) from None
    result = control_run(
        Path(args.run),
        gains,
        args.episodes,
        args.steps,
        args.seed,
        not args.no_anti_windup,
        args.units,
        _device(args.device),
        mpc,
    )
    for label, res in result["controllers"].items():
        print(
            f"{label}: success {100 * res['success_rate']:.0f}% of {len(res['episodes'])} episodes "
            f"(final distance < {res['threshold']:g}), mean final distance {res['mean_final_distance']:.4f}, "
            f"{1e3 * res['seconds_per_step']:.1f} ms per step"
        )
        if res.get("task_precision"):
            t = res["task_precision"]
            print(
                f"{label}: task precision: mean end-effector error {t['mean_end_effector_error']:.4f}, "
                f"{100 * t['reward_condition_share']:.0f}% end within the task's reward condition"
            )
    print("figures: " + ", ".join(result["figures"]))
    if args.json:
        write_json(args.json, stamped(result))
    return 0


# ---------------------------------------------------------------- demo
def demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    summary = run_demo(args.env, args.out, args.preset, args.seed, _device(args.device), epochs=args.epochs)
    if args.json:
        write_json(args.json, stamped(summary))
    return 0


# ---------------------------------------------------------------- compare
def compare(args: argparse.Namespace) -> int:
    from .compare import run_compare

    _check_positive(seeds=args.seeds, jobs=args.jobs)
    out = Path(args.out or f"runs/compare_{args.env}")
    result = run_compare(
        args.env,
        out,
        args.preset,
        args.seed,
        args.models,
        _device(args.device),
        seeds=args.seeds,
        control_seed=args.control_seed,
        epochs=args.epochs,
        episodes=args.episodes,
        jobs=args.jobs,
    )
    print((out / "report.md").read_text())
    if args.json:
        result.write(args.json)
    return 0


# ---------------------------------------------------------------- config
def config(args: argparse.Namespace) -> int:
    """Print the resolved settings of a run of ``args.env`` with the source of each value."""
    from .envs import UnknownEnvironment, env_class
    from .settings import parse_overrides, resolve

    try:
        cls = env_class(args.env)
    except UnknownEnvironment as e:
        raise UserError(str(e)) from None
    resolved = resolve(
        env=args.env,
        dt=cls.dt,
        action_dim=cls.action_dim,
        image_size=cls.image_size,
        data="DATA",
        preset=args.preset,
        flags={"model": args.model} if args.model else {},
        overrides=parse_overrides(args.set),
    )
    model = resolved.config.model
    rows = [r for r in resolved.rows() if not args.changed or r[2] != "default"]
    width = max(len(k) for k, _, _ in rows)
    print(f"settings of a {model} run on {args.env}" + (f", preset {args.preset}" if args.preset else ""))
    for key, value, source in rows:
        print(f"  {key:<{width}}  {value!s:<16}  {source}")
    if args.json:
        write_json(
            args.json,
            {
                "env": args.env,
                "preset": args.preset,
                "model": model,
                "settings": {k: {"value": v, "source": s} for k, v, s in rows},
            },
        )
    return 0


# ---------------------------------------------------------------- sweep
def sweep(args: argparse.Namespace) -> int:
    from .sweep import run_sweep

    _check_positive(seeds=args.seeds, jobs=args.jobs)
    from .settings import parse_overrides

    overrides = parse_overrides(args.set)
    out = Path(args.out or f"runs/sweep_{args.env}")
    result = run_sweep(
        args.env,
        args.seeds,
        out,
        args.preset,
        overrides,
        _device(args.device),
        args.first_seed,
        data_seed=args.data_seed,
        control_seed=args.control_seed,
        model=args.model,
        jobs=args.jobs,
    )
    print((out / "sweep.md").read_text())
    if args.json:
        write_json(args.json, stamped(result))
    return 0


# ---------------------------------------------------------------- imitate
def _counts(flag: str, text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"--{flag} must be comma-separated whole numbers, got {text!r}") from None
    if not values or min(values) < 1:
        raise UserError(f"--{flag} must be positive counts, got {text!r}")
    return sorted(set(values))


def imitate(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from .imitation.lstm import LSTMConfig
    from .imitation.mdn import MDNConfig
    from .imitation.table import ImitateConfig, markdown, preset, run_imitation
    from .io import write_text
    from .train.config import load_run_config

    counts = _counts("demos", args.demos)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    _check_positive(rollouts=args.rollouts, gail_episodes=args.gail_episodes, lstm_iterations=args.lstm_iterations)
    if args.noise_std is not None and not args.noise_std > 0:
        raise UserError(f"--noise-std must be positive, got {args.noise_std}")
    if not args.lstm_lr > 0 or args.lstm_input_noise < 0:
        bad = f"--lstm-lr must be positive, got {args.lstm_lr}" if not args.lstm_lr > 0 else None
        raise UserError(bad or f"--lstm-input-noise must not be negative, got {args.lstm_input_noise}")
    components = 0 if args.components == "auto" else None
    if components is None:
        try:
            components = int(args.components)
        except ValueError:
            raise UserError(f"--components must be a number or 'auto', got {args.components!r}") from None
        _check_positive(components=components)
    if args.entropy_weight < 0:
        raise UserError(f"--entropy-weight must not be negative, got {args.entropy_weight}")
    device = _device(args.device)
    run_cfg = load_run_config(Path(args.run))
    if run_cfg.env != "reacher":
        raise UserError(f"{args.run}: a run on {run_cfg.env} data; imitation's task (Table 1) is the reacher's")
    episodes = load(args.demos_dir)
    if episodes.env != run_cfg.env:
        raise UserError(f"{args.demos_dir}: demonstrations of {episodes.env}, but the run is on {run_cfg.env}")
    demo_index = np.flatnonzero(episodes.demonstration)
    if len(demo_index) == 0:
        raise UserError(
            f"{args.demos_dir}: holds no demonstrations (record them with 'nvae collect reacher --demos N')"
        )
    if max(counts) > len(demo_index):
        raise UserError(
            f"--demos {args.demos}: asks for {max(counts)} demonstrations, {args.demos_dir} holds {len(demo_index)}"
        )
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    try:
        cfg = ImitateConfig(
            demos=counts,
            methods=methods,
            rollouts=args.rollouts,
            seed=args.seed,
            gail_demos=_counts("gail-demos", args.gail_demos),
            ceiling=not args.no_ceiling,
            **({} if args.noise_std is None else {"noise_std": args.noise_std}),
            lstm=LSTMConfig(iterations=args.lstm_iterations, lr=args.lstm_lr, input_noise=args.lstm_input_noise),
            mdn=MDNConfig(
                components=components,
                gate=args.gate,
                gain=args.gain,
                entropy_weight=args.entropy_weight,
                ordered_start=not args.no_ordered_start,
            ),
        )
        cfg = preset(args.preset, cfg)
        cfg = replace(
            cfg, gail=replace(cfg.gail, episodes=args.gail_episodes if args.preset == "default" else cfg.gail.episodes)
        )
    except ValueError as e:
        raise UserError(str(e)) from None
    result = run_imitation(
        Path(args.run),
        episodes.subset(demo_index),
        cfg,
        out,
        progress=not args.no_progress,
        log=lambda line: print(line, flush=True),
        device=device,
    )
    table = markdown(result)
    write_text(out / "table.md", table)
    report = ImitationReport.model_validate(stamped(result))
    report.write(out / "imitation.json")
    if args.json:
        report.write(args.json)
    print(table)
    print("figures: " + ", ".join(result["figures"]))
    return 0


# ---------------------------------------------------------------- dmp
def dmp(args: argparse.Namespace) -> int:
    from .data.paths import PATH_SETTINGS
    from .imitation.dmp import DMPConfig
    from .imitation.path_following import PathConfig, run_path_following
    from .train.config import load_run_config
    from .train.run_files import load_model

    try:
        offsets = [float(v) for v in args.start_offsets.split(",") if v.strip()]
    except ValueError:
        raise UserError(
            f"--start-offsets must be comma-separated distances in metres, got {args.start_offsets!r}"
        ) from None
    dims = None
    if args.dims:
        try:
            dims = tuple(int(v) for v in args.dims.split(","))
        except ValueError:
            raise UserError(f"--dims must be comma-separated latent coordinates, got {args.dims!r}") from None
    device = _device(args.device)
    run_cfg = load_run_config(Path(args.run))
    if run_cfg.env not in PATH_SETTINGS:
        raise UserError(f"{args.run}: a run on {run_cfg.env}; paths are defined for {', '.join(PATH_SETTINGS)}")
    if args.demo_episodes is not None and args.demo != "visual":
        raise UserError("--demo-episodes goes with --demo visual")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    tiny = args.preset == "tiny"
    try:
        cfg = PathConfig(
            demo=args.demo,
            path=args.path,
            steps=20 if tiny else args.steps,
            start_offsets=offsets,
            rollouts=args.rollouts,
            grid=7 if tiny else 21,
            seed=args.seed,
            dmp=DMPConfig(
                weights_per_dim=10 if tiny else args.weights, omega_dt=args.omega_dt, dims=dims, action=args.action
            ),
        )
    except ValueError as e:
        raise UserError(str(e)) from None
    episodes = None
    if args.demo_episodes is not None:
        episodes = load(args.demo_episodes)
    model, run_cfg, state = load_model(Path(args.run), device)
    env = _make_env(run_cfg.env)
    try:
        if episodes is not None:
            from .imitation.path_following import check_demo_episode

            check_demo_episode(episodes, run_cfg.env, f"--demo-episodes {args.demo_episodes}")
            episodes = episodes.subset(slice(0, 1))
        result = run_path_following(
            model,
            env,
            state["latent_stats"],
            cfg,
            out,
            episodes,
            log=lambda line: print(line, flush=True),
            name=f"{run_cfg.model} on {run_cfg.env}",
        )
    except ValueError as e:
        raise UserError(str(e)) from None
    finally:
        env.close()
    report = DmpReport.model_validate(stamped(result))
    report.write(out / "dmp.json")
    if args.json:
        report.write(args.json)
    for row in result["summary"]:
        print(
            f"{row['demo']} demonstration, start moved {100 * row['start_offset']:g} cm, {row['rollouts']} rollouts: "
            f"RMS {100 * row['rms_m_mean']:.2f} cm (max {100 * row['rms_m_max']:.2f}), final error "
            f"{100 * row['final_error_m_mean']:.2f} cm"
        )
    print("figures: " + ", ".join(result["figures"]))
    return 0


# ---------------------------------------------------------------- import
def import_(args: argparse.Namespace) -> int:
    from .data.importer import import_folder, import_minari, parse_crop

    target = _data_target(args)
    crop = parse_crop(args.crop)
    t0 = time.time()
    if args.minari:
        episodes = import_minari(str(args.src), args.dt, crop, args.length)
    else:
        if args.dt is not None:
            raise UserError("--dt goes with --minari (a folder gives dt in its meta.json)")
        episodes = import_folder(Path(args.src), crop, args.length)
    episodes.save(target)
    n, t = episodes.frames.shape[:2]
    print(
        f"wrote {target}: {n} episodes x {t - 1} steps, {episodes.action_dim}-D actions, dt {episodes.dt:g} s, "
        f"frames {episodes.image_size}x{episodes.image_size}, no true state ({time.time() - t0:.1f} s)"
    )
    return 0


# ---------------------------------------------------------------- export
def export(args: argparse.Namespace) -> int:
    from .control.pid import PIDGains
    from .export.write import benchmark, check_replaceable, export_policy, spread_frames
    from .train.run_files import load_model

    # Every flag and the target are checked before anything is written.
    try:
        gains = PIDGains.parse(args.gains)
    except ValueError as e:
        raise UserError(str(e)) from None
    if not (np.isfinite(args.seconds) and args.seconds > 0):
        raise UserError(f"--seconds must be a positive number of seconds, got {args.seconds}")
    out = Path(args.out)
    if args.json is not None:
        js = Path(args.json).resolve()
        if js.is_dir():
            raise UserError(f"--json {args.json}: is a folder; give a file path")
        if js == out.resolve() or out.resolve() in js.parents:
            raise UserError(f"--json {args.json}: inside --out {out}, which holds the policy only")
    check_replaceable(out)
    model, run_cfg, state = load_model(Path(args.run))
    try:
        episodes = load(run_cfg.data, mmap=True)
    except UserError as e:
        raise UserError(f"{e} (the run's data: export checks the encoder on its recorded frames)") from None
    if (episodes.image_size, episodes.action_dim) != (run_cfg.image_size, run_cfg.action_dim):
        raise UserError(
            f"{run_cfg.data}: {episodes.image_size}x{episodes.image_size} frames and {episodes.action_dim}-D actions, "
            f"but the run was trained on {run_cfg.image_size}x{run_cfg.image_size} and {run_cfg.action_dim}-D"
        )
    torch.set_num_threads(1)
    try:
        check = export_policy(model, run_cfg, state, out, episodes, args.format, gains)
    except ValueError as e:
        raise UserError(str(e)) from None
    except OSError as e:
        raise UserError(f"--out {out}: {e.strerror or type(e).__name__} ({e.filename or out})") from None
    result = {"policy": str(out), "format": args.format, **check}
    error = check["max_abs_error_vs_pytorch"]
    print(
        f"wrote {out}: encoder.{'onnx' if args.format == 'onnx' else 'pt'} + policy.json "
        f"(max |difference| to PyTorch {error:.1e} on {check['frames_checked']} recorded frames)"
    )
    if args.benchmark:
        # the folder was just written by this command, so its TorchScript encoder is trusted
        frames = spread_frames(episodes, 100)
        result.update(benchmark(out, frames, args.seconds, allow_torchscript=args.format == "torchscript"))
        print(
            f"frame -> action on one thread: median {result['median_ms']:.3f} ms, p99 {result['p99_ms']:.3f} ms, "
            f"loop {result['loop_hz']:.0f} Hz over {result['seconds']:.1f} s"
        )
    if args.json:
        write_json(args.json, stamped(result))
    return 0


# ---------------------------------------------------------------- reproduce
def reproduce(args: argparse.Namespace) -> int:
    from .reproduce import run_reproduce

    _check_positive(jobs=args.jobs)
    report = run_reproduce(
        args.out, args.budget, args.seed, report_only=args.report_only, jobs=args.jobs, reuse_stale=args.reuse_stale
    )
    failed = [name for name, r in report["steps"].items() if r["status"] == "failed"]
    if failed:
        raise UserError(
            f"steps failed: {', '.join(failed)} (logs in {args.out / 'logs'}); the report says what is missing"
        )
    return 0
