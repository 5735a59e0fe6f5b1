"""``nvae imitate`` (Table 1: switching P-controllers, LSTM, GAIL), ``nvae dmp`` (Fig. 7) and ``nvae segment``
(Fig. 6: goals and a segmentation of recorded episodes)."""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

from ..configs import CHARTS
from ..errors import UserError
from ..io import claim_folder, recorded_in, write_json, write_result, write_text
from ..presets import profile
from .common import (
    add_seed,
    check_device,
    command,
    components,
    coordinates_list,
    counts_list,
    distances_list,
    int_at_least,
    nonneg_float,
    positive_float,
    positive_int,
    renamed,
)


def add_imitate(sub) -> None:
    i = command(sub, "imitate")
    i.add_argument("run", type=Path, help="a trained reacher run directory")
    i.add_argument("demos_dir", metavar="DEMOS", type=Path, help="folder written by 'nvae collect reacher --demos N'")
    i.add_argument(
        "--demo-counts",
        dest="demos",
        type=counts_list,
        default="1,10,100",
        help="demonstration counts, one table row each",
    )
    renamed(i, "--demos", "--demo-counts")
    i.add_argument("--methods", default="switching-p,lstm,gail", help="methods: switching-p, lstm, gail")
    i.add_argument("--rollouts", type=positive_int, default=100, help="rollouts per cell of the table")
    i.add_argument(
        "--components",
        type=components,
        default="3",
        help="mixture components, or 'auto' (held-out likelihood; BIC for one demonstration; on ten reacher "
        "demonstrations it picks 6 and the FSM stalls, docs/imitation.md)",
    )
    i.add_argument("--gate", default="linear", choices=["linear", "mlp"], help="pi(x): linear softmax (paper) or MLP")
    i.add_argument(
        "--gain",
        default="coupled",
        choices=["coupled", "diagonal", "full"],
        help="K_n: floored diagonal plus ridge-penalised couplings, the diagonal alone, or unconstrained",
    )
    i.add_argument(
        "--entropy-weight", type=nonneg_float, default=0.0, help="weight of the batch-wise entropy term L^ENT"
    )
    i.add_argument(
        "--no-ordered-start",
        action="store_true",
        help="fit the mixture from k-means++ starts only, without the start cut from the demonstrations' time order",
    )
    i.add_argument(
        "--noise-std",
        type=positive_float,
        help="std of the action noise of the noisy rollouts (default: Appendix B's 0.25)",
    )
    i.add_argument(
        "--no-ceiling",
        action="store_true",
        help="do not score the scripted demonstrator (Table 1's ceiling row: 200 rollouts from the true state)",
    )
    i.add_argument("--lstm-iterations", type=positive_int, default=2000, help="the LSTM's full-batch Adam steps")
    i.add_argument("--lstm-lr", type=positive_float, default=3e-3, help="the LSTM's learning rate")
    i.add_argument(
        "--lstm-input-noise",
        type=nonneg_float,
        default=0.0,
        help="std of noise added to the LSTM's normalised latent inputs in training (0: none)",
    )
    i.add_argument("--gail-episodes", type=positive_int, default=5000, help="GAIL generator episodes (paper: 5000)")
    i.add_argument(
        "--gail-demos", type=counts_list, default="100", help="demonstration counts at which GAIL is trained"
    )
    i.add_argument("--preset", default="default", choices=["default", "tiny"], help="tiny: seconds, for tests")
    i.add_argument("--out", type=Path, default=Path("runs/imitate"), help="output directory")
    i.add_argument("--json", type=Path, help="also write the results here")
    i.add_argument("--device", default="cpu", help="cpu or cuda: where the run's encoder runs")
    add_seed(i)
    i.set_defaults(handler=imitate)


def imitate(args: argparse.Namespace) -> int:
    import numpy as np

    from ..data.episodes import load
    from ..imitation.lstm import LSTMConfig
    from ..imitation.mdn import MDNConfig
    from ..imitation.table import ImitateConfig, markdown, preset, run_imitation
    from ..provenance import stamped
    from ..reports import ImitationReport
    from ..train.config import load_run_config
    from ..workflow import check_env_revision

    counts = args.demos
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    device = check_device(args.device)
    run_cfg = load_run_config(Path(args.run))
    if profile(run_cfg.env) != "reacher":
        raise UserError(f"{args.run}: a run on {run_cfg.env} data; imitation's task (Table 1) is the reacher's")
    episodes = load(args.demos_dir)
    if episodes.env != run_cfg.env:
        raise UserError(f"{args.demos_dir}: demonstrations of {episodes.env}, but the run is on {run_cfg.env}")
    check_env_revision(episodes.env, episodes.env_revision, args.demos_dir)
    check_env_revision(run_cfg.env, run_cfg.env_revision, args.run)
    demo_index = np.flatnonzero(episodes.demonstration)
    if len(demo_index) == 0:
        raise UserError(
            f"{args.demos_dir}: holds no demonstrations (record them with 'nvae collect reacher --demos N')"
        )
    if max(counts) > len(demo_index):
        raise UserError(
            f"--demo-counts {','.join(map(str, counts))}: asks for {max(counts)} demonstrations, "
            f"{args.demos_dir} holds {len(demo_index)}"
        )
    try:
        cfg = ImitateConfig(
            demos=counts,
            methods=methods,
            rollouts=args.rollouts,
            seed=args.seed,
            gail_demos=args.gail_demos,
            ceiling=not args.no_ceiling,
            **({} if args.noise_std is None else {"noise_std": args.noise_std}),
            lstm=LSTMConfig(iterations=args.lstm_iterations, lr=args.lstm_lr, input_noise=args.lstm_input_noise),
            mdn=MDNConfig(
                components=args.components,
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
    out = Path(args.out)
    claim_folder(out, "imitate", legacy=recorded_in("imitation.json"))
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
        report.write(args.json, args.command)
    print(table)
    print("figures: " + ", ".join(result["figures"]))
    return 0


def add_dmp(sub) -> None:
    m = command(sub, "dmp")
    m.add_argument("run", type=Path, help="a trained point_mass or fetch run directory")
    m.add_argument(
        "--demo",
        default="visual",
        choices=["visual", "latent"],
        help="visual: an episode of the robot moving along the path, encoded; latent: the path drawn in the "
        "first two latent coordinates (the paper's)",
    )
    m.add_argument("--path", default="g", choices=["g"], help="the demonstrated path's shape")
    m.add_argument(
        "--demo-episodes",
        type=Path,
        help="with --demo visual: a recorded episodes file whose first episode is the demonstration "
        "(instead of the scripted one)",
    )
    m.add_argument(
        "--start-offsets", type=distances_list, default="0,0.05", help="distances (m) the rollouts' starts are moved by"
    )
    m.add_argument("--rollouts", type=positive_int, default=10, help="rollouts per start offset")
    m.add_argument("--steps", type=int_at_least(10), default=100, help="steps of the demonstration (the paper: 100)")
    m.add_argument(
        "--dims", type=coordinates_list, help="latent coordinates the forcing term shapes, e.g. 0,1 (all if not given)"
    )
    m.add_argument(
        "--weights", type=int_at_least(2), default=50, help="basis functions of the forcing term per coordinate"
    )
    m.add_argument("--omega-dt", type=positive_float, default=0.5, help="stiffness of the DMP's PD part: omega * dt")
    m.add_argument(
        "--action",
        default="model",
        choices=["model", "raw"],
        help="model: the action the learned transition needs for the DMP's acceleration; raw: the "
        "acceleration itself (the paper)",
    )
    m.add_argument("--preset", default="default", choices=["default", "tiny"], help="tiny: seconds, for tests")
    m.add_argument("--out", type=Path, default=Path("runs/dmp"), help="output directory")
    m.add_argument("--json", type=Path, help="also write the results here")
    m.add_argument("--device", default="cpu", help="cpu or cuda: where the run's model runs")
    add_seed(m)
    m.set_defaults(handler=dmp)


def dmp(args: argparse.Namespace) -> int:
    from ..data.episodes import load
    from ..data.paths import PATH_SETTINGS
    from ..eval.plots import seed_text
    from ..imitation.dmp import DMPConfig
    from ..imitation.path_following import PathConfig, check_demo_episode, run_path_following
    from ..provenance import stamped
    from ..reports import DmpReport
    from ..train.config import load_run_config
    from ..train.run_files import load_model
    from ..workflow import check_env_revision, data_seed, run_env

    offsets, dims = args.start_offsets, args.dims
    device = check_device(args.device)
    run_cfg = load_run_config(Path(args.run))
    if profile(run_cfg.env) not in PATH_SETTINGS:
        raise UserError(f"{args.run}: a run on {run_cfg.env}; paths are defined for {', '.join(PATH_SETTINGS)}")
    if args.demo_episodes is not None and args.demo != "visual":
        raise UserError("--demo-episodes goes with --demo visual")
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
    out = Path(args.out)
    claim_folder(out, "dmp", legacy=recorded_in("dmp.json"))
    env = run_env(run_cfg, args.run)
    try:
        if episodes is not None:
            check_demo_episode(episodes, run_cfg.env, f"--demo-episodes {args.demo_episodes}")
            check_env_revision(episodes.env, episodes.env_revision, f"--demo-episodes {args.demo_episodes}")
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
            seeds=seed_text(training=run_cfg.train.seed, data=data_seed(run_cfg)),
        )
    except ValueError as e:
        raise UserError(str(e)) from None
    finally:
        env.close()
    report = DmpReport.model_validate(stamped(result))
    report.write(out / "dmp.json")
    if args.json:
        report.write(args.json, args.command)
    for row in result["summary"]:
        print(
            f"{row['demo']} demonstration, start moved {100 * row['start_offset']:g} cm, {row['rollouts']} rollouts: "
            f"RMS {100 * row['rms_m_mean']:.2f} cm (max {100 * row['rms_m_max']:.2f}), final error "
            f"{100 * row['final_error_m_mean']:.2f} cm"
        )
    print("figures: " + ", ".join(result["figures"]))
    return 0


def add_segment(sub) -> None:
    s = command(sub, "segment")
    s.add_argument("run", type=Path, help="a trained run (e.g. nvae train DATA --preset small-data)")
    s.add_argument("--data", type=Path, help="the episodes to segment (default: the run's training data)")
    s.add_argument("--components", type=positive_int, default=6, help="P-controllers of the mixture (goals)")
    s.add_argument(
        "--chart",
        default="action",
        choices=CHARTS,
        help="the mixture's coordinates: action, the latent's action-aligned chart (for velocity-like "
        "actions; docs/recorded.md); latent, the latent itself (the paper)",
    )
    s.add_argument(
        "--min-gain-unit",
        default="recorded",
        choices=("recorded", "bound"),
        help="unit of the gain floor: each coordinate's largest recorded |action|, or the action bound "
        "(the paper's fit)",
    )
    s.add_argument(
        "--fit-starts",
        dest="restarts",
        type=positive_int,
        default=32,
        help="starts of the mixture's fit (the paper's fit: 8)",
    )
    renamed(s, "--restarts", "--fit-starts")
    s.add_argument("--entropy-weight", type=nonneg_float, default=1.0, help="weight of Appendix B's entropy term")
    s.add_argument("--out", type=Path, default=Path("runs/segment"), help="output directory")
    s.add_argument("--device", default="cpu", help="cpu or cuda: where the run's encoder runs")
    s.add_argument("--json", type=Path, help="also write segmentation.json's content here")
    add_seed(s)
    s.set_defaults(handler=segment)


def segment(args: argparse.Namespace) -> int:
    """Fit on every episode's frames but its last ``test_frames`` (the run's held-out frames), label
    every step; write ``segmentation.json`` and a figure of each goal's nearest recorded frame."""
    import numpy as np

    from ..data.episodes import load
    from ..eval.imitation_plots import goal_frames_figure
    from ..eval.plots import seed_text
    from ..imitation.mdn import MDNConfig
    from ..imitation.segment import segment_episodes
    from ..provenance import stamped
    from ..train.config import load_run_config
    from ..train.run_files import load_model
    from ..workflow import data_seed

    device = check_device(args.device)
    run_cfg = load_run_config(Path(args.run))
    out = Path(args.out)
    claim_folder(out, "segment", legacy=recorded_in("segmentation.json"))
    data = Path(args.data) if args.data is not None else Path(run_cfg.data)
    episodes = load(data)
    if (episodes.image_size, episodes.action_dim) != (run_cfg.image_size, run_cfg.action_dim):
        raise UserError(
            f"{data}: {episodes.image_size}x{episodes.image_size} frames and {episodes.action_dim}-D actions, but "
            f"the run was trained on {run_cfg.image_size}x{run_cfg.image_size} and {run_cfg.action_dim}-D"
        )
    steps = episodes.actions.shape[1]
    fit = max(2, steps + 1 - run_cfg.train.test_frames)
    if episodes.num_episodes * (fit - 1) < 2 * args.components:
        raise UserError(
            f"{data}: {episodes.num_episodes} episodes of {steps} steps are too few for {args.components} components"
        )
    model, run_cfg, state = load_model(Path(args.run), device)
    t0 = time.time()
    cfg = MDNConfig(
        components=args.components,
        entropy_weight=args.entropy_weight,
        seed=args.seed,
        min_gain_unit=args.min_gain_unit,
        restarts=args.restarts,
    )
    try:
        seg, labels = segment_episodes(model, state["latent_stats"], episodes, fit, cfg, args.chart, device)
    except ValueError as e:
        raise UserError(str(e)) from None
    counts = np.bincount(np.concatenate(labels), minlength=args.components)
    seeds = seed_text(training=run_cfg.train.seed, data=data_seed(run_cfg), mdn=args.seed)
    figure = goal_frames_figure(
        out / "goals.png", episodes, seg.nearest, title=f"{run_cfg.model} on {run_cfg.env} ({seeds})"
    )
    result = {
        "run": str(args.run),
        "data": str(data),
        "chart": args.chart,
        "components": args.components,
        "min_gain_unit": args.min_gain_unit,
        "restarts": args.restarts,
        "entropy_weight": args.entropy_weight,
        "seed": args.seed,
        "fitted_frames_per_episode": fit,
        "goals": [
            {"component": k, "episode": e, "frame": t, "steps": int(counts[k])} for k, (e, t) in enumerate(seg.nearest)
        ],
        "labels": labels,
        "mdn": seg.mdn.summary(),
        "chart_step_residual": seg.chart_residual,
        "fit_seconds": seg.fit_seconds,
        "seconds": time.time() - t0,
        "figure": str(figure),
    }
    result = stamped(result)
    write_json(out / "segmentation.json", result)
    if args.json:
        write_result(args.json, args.command, result)
    for g in result["goals"]:
        print(f"component {g['component']}: goal nearest episode {g['episode']} frame {g['frame']}, {g['steps']} steps")
    if seg.chart_residual is not None:
        r = seg.chart_residual
        held = "" if r["held_out"] is None else f", {r['held_out']:.2f} held out"
        print(
            f"the chart's step residual (0: the actions add up in it; about 1: they do not, use --chart latent): "
            f"{r['fitted']:.2f} fitted{held}"
        )
    print(f"wrote {out / 'segmentation.json'} and {figure}")
    return 0
