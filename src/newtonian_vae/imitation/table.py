"""Table 1 of the paper: switching P-controllers, an LSTM and GAIL imitating the reacher's
sequential task from 1, 10 and 100 demonstrations, scored over rollouts with the task reward."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from ..envs.reacher import BALL_POSITIONS, forward_kinematics
from ..envs.reacher_task import CLEAN_HORIZON, NOISE_STD, NOISY_HORIZON
from ..eval.plots import seed_text
from ..progress import bar as progress_bar
from ..train.run_files import load_model
from ..workflow import data_seed, run_env
from .demos import LatentDemos, encode_demos
from .fsm import drop_transits, from_segmentation, runs
from .gail import GAILConfig, train_gail
from .lstm import LSTMConfig, LSTMPolicy, fit_lstm
from .mdn import MDNConfig
from .mdn_fit import choose_components, fit_demos
from .policies import DemonstratorPolicy, SingleP, SwitchingP, SwitchingPPolicy
from .rollout import evaluate, mean_ci95, per_ball, rollout, starts
from .table_figures import goal_figures, rollout_figure

METHODS = ("switching-p", "lstm", "gail")

#: Table 1 of the paper: mean reward (max 3) and the 95% interval over 100 rollouts.
PAPER_TABLE = {
    1: {
        "switching-p clean": "3.0 ± 0.0",
        "switching-p noisy": "2.17 ± 0.32",
        "lstm clean": "0.81 ± 0.35",
        "lstm noisy": "0.27 ± 0.20",
        "gail": "---",
    },
    10: {
        "switching-p clean": "3.0 ± 0.0",
        "switching-p noisy": "2.01 ± 0.34",
        "lstm clean": "3.00 ± 0.00",
        "lstm noisy": "1.42 ± 0.34",
        "gail": "---",
    },
    100: {
        "switching-p clean": "3.0 ± 0.0",
        "switching-p noisy": "2.06 ± 0.30",
        "lstm clean": "3.00 ± 0.00",
        "lstm noisy": "1.23 ± 0.30",
        "gail": "0.62",
    },
}


@dataclass
class ImitateConfig:
    """Settings of ``nvae imitate``."""

    demos: list[int] = field(default_factory=lambda: [1, 10, 100])
    methods: list[str] = field(default_factory=lambda: list(METHODS))
    rollouts: int = 100
    #: Demonstration counts at which GAIL is trained (the paper: only 100); when none of them is
    #: among ``demos``, GAIL is trained at the largest of ``demos``.
    gail_demos: list[int] = field(default_factory=lambda: [100])
    clean_steps: int = CLEAN_HORIZON
    noisy_steps: int = NOISY_HORIZON
    noise_std: float = NOISE_STD
    #: Runs shorter than this many frames are merged into a neighbour before the FSM is read.
    min_run: int = 3
    #: A run whose closest approach to its goal is farther than this times the goal's distance to
    #: the nearest other goal is transit and joins the next run (``fsm.drop_transits``); ``None``:
    #: every run counts (the FSM then read a transit through a third goal's region as a visit).
    transit_ratio: float | None = 0.5
    #: Frames before each switch over which the FSM's termination thresholds are read (the
    #: scripted demonstrator holds each ball for 4 steps before it moves on).
    settle: int = 5
    #: Frames the termination condition must hold; ``None``: the demonstrations' median.
    dwell: int | None = None
    #: ``False``: those frames are counted since the goal became current (under action noise the
    #: arm hovers in and out of a goal's tight clean-demonstration radius); ``True``: in a row.
    dwell_consecutive: bool = False
    #: Steps of one component's P-law alone when measuring where its goal takes the arm.
    reach_steps: int = 60
    #: Score the scripted demonstrator from the true state (Table 1's ceiling row) on the same starts.
    ceiling: bool = True
    seed: int = 0
    mdn: MDNConfig = field(default_factory=MDNConfig)
    lstm: LSTMConfig = field(default_factory=LSTMConfig)
    gail: GAILConfig = field(default_factory=GAILConfig)

    def __post_init__(self):
        if not self.demos or min(self.demos) < 1:
            raise ValueError(f"--demo-counts must be positive counts, got {self.demos}")
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown or not self.methods:
            raise ValueError(f"--methods must be among {','.join(METHODS)}, got {','.join(self.methods) or 'none'}")
        if self.rollouts < 1:
            raise ValueError(f"--rollouts must be at least 1, got {self.rollouts}")

    def gail_counts(self) -> list[int]:
        chosen = [n for n in self.demos if n in self.gail_demos]
        return chosen or [max(self.demos)]


#: ``tiny`` runs every part in seconds, for tests.
def preset(name: str, cfg: ImitateConfig) -> ImitateConfig:
    if name == "default":
        return cfg
    if name != "tiny":
        raise ValueError(f"--preset must be default or tiny, got {name!r}")
    return replace(
        cfg,
        clean_steps=12,
        noisy_steps=16,
        reach_steps=8,
        mdn=replace(cfg.mdn, restarts=2, iterations=60),
        lstm=replace(cfg.lstm, iterations=20),
        gail=replace(cfg.gail, episodes=4, horizon=16, envs=1, n_steps=32, batch_size=16, n_epochs=1),
    )


def fit_switching_p(demos: LatentDemos, cfg: ImitateConfig) -> SwitchingP:
    """The MDN (with an automatic number of components when ``cfg.mdn.components == 0``), the
    segmentation of every demonstration and the FSM read off it."""
    mcfg, selection = cfg.mdn, None
    if mcfg.components == 0:
        chosen, selection = choose_components(demos, mcfg)
        mcfg = replace(mcfg, components=chosen)
    mdn = fit_demos(demos, mcfg)
    segs, zs, speeds, labels = [], [], [], []
    for i in range(demos.num_demos):
        z = demos.normalise(demos.x[i])
        speed = np.linalg.norm(demos.v[i] / demos.scale, axis=-1)
        lab = mdn.model.responsibilities(z[:-1], demos.u[i]).argmax(-1)
        r = runs(lab, cfg.min_run)
        if cfg.transit_ratio is not None:
            r = drop_transits(r, z, mdn.goals_normalised(), cfg.transit_ratio)
        full = np.concatenate([[c] * (b - a) for c, a, b in r]).astype(int)
        segs.append(r)
        zs.append(z)
        speeds.append(speed)
        labels.append(full)
    fsm = from_segmentation(segs, zs, speeds, mdn.goals_normalised(), cfg.settle)
    if cfg.dwell is not None:
        fsm.termination = [replace(t, dwell=cfg.dwell) for t in fsm.termination]
    return SwitchingP(mdn, fsm, labels, selection)


def goal_report(sp: SwitchingP, demos: LatentDemos, env, model, cfg: ImitateConfig) -> list[dict]:
    """Per component: the ball nearest to where its P-law alone takes the arm from the state
    where the first demonstration began that component's run (``end_effector_error``, metres),
    and the finger's distance to the same ball at the demonstration frame whose latent is
    nearest to the goal (``nearest_frame_error``)."""
    goals = sp.mdn.goals_latent()
    x_all = demos.x.reshape(-1, demos.x.shape[-1])
    s_all = demos.states.reshape(-1, demos.states.shape[-1])
    rows = []
    for c in range(len(goals)):
        start = None
        for i, lab in enumerate(sp.labels):
            hits = np.flatnonzero(lab == c)
            if len(hits):
                start = demos.states[i, hits[0]]
                break
        if start is None:
            start = demos.states[0, 0]

        policy = SingleP(sp.mdn, c, env.action_low, env.action_high)
        r = rollout(env, model, policy, start, cfg.reach_steps, 0.0, np.random.default_rng(0))
        finger = forward_kinematics(r.states[-1, :2])
        d = np.linalg.norm(BALL_POSITIONS - finger, axis=1)
        ball = int(d.argmin())
        nearest = s_all[np.argmin(np.linalg.norm(x_all - goals[c], axis=1))]
        rows.append(
            {
                "component": c,
                "ball": ball,
                "end_effector_error": float(d[ball]),
                "nearest_frame_error": float(np.linalg.norm(forward_kinematics(nearest[:2]) - BALL_POSITIONS[ball])),
                "goal": goals[c].tolist(),
                "reached_speed": float(np.linalg.norm(r.states[-1, 2:4])),
            }
        )
    return rows


def _row(method, n, noise, steps, rollouts, seconds, **extra) -> dict:
    rewards = [int(r.reward) for r in rollouts]
    mean, ci = mean_ci95(rewards)
    return {
        "method": method,
        "demos": n,
        "noise": noise,
        "steps": steps,
        "rewards": rewards,
        "mean": mean,
        "ci95": ci,
        "per_ball": per_ball(rollouts),
        "seconds": seconds,
        **extra,
    }


def run_imitation(
    run: Path, demo_episodes, cfg: ImitateConfig, out: Path, progress: bool = True, log=print, device: str = "cpu"
) -> dict:
    """Everything of Table 1 for one trained run and one set of demonstrations; the run's model
    encodes on ``device``, the small policies (mixture, LSTM, GAIL) train on the CPU."""
    t_start = time.time()
    seconds: dict[str, float] = {}
    model, run_cfg, state = load_model(run, device)
    torch.set_num_threads(1)
    env = run_env(run_cfg, run)
    seeds = seed_text(
        training=run_cfg.train.seed, data=data_seed(run_cfg), demos=int(demo_episodes.seed), imitation=cfg.seed
    )
    names = f"{run_cfg.model} on {run_cfg.env} ({seeds})"  # what the figures' titles name
    figures: list[str] = []
    try:
        t0 = time.time()
        latent = encode_demos(model, demo_episodes.subset(slice(0, max(cfg.demos))), state["latent_stats"])
        seconds["encode_demos"] = time.time() - t0
        start_states = starts(cfg.rollouts, cfg.seed + 101)
        regimes = [("clean", 0.0, cfg.clean_steps), ("noisy", cfg.noise_std, cfg.noisy_steps)]
        rows, goals, fits, plots_data = [], [], {}, {}

        def score(policy, label, n, noise, steps):
            bar = progress_bar(
                total=len(start_states),
                desc=f"{label} x{n} {'noisy' if noise else 'clean'}",
                progress=progress,
                leave=False,
            )
            t = time.time()
            result = evaluate(env, model, policy, start_states, steps, noise, cfg.seed + 202, bar.update)
            bar.close()
            return result, time.time() - t

        for _regime, noise, steps in regimes if cfg.ceiling else []:  # the scripted demonstrator, true state
            result, s = score(DemonstratorPolicy(env.demonstrator()), "demonstrator", 0, noise, steps)
            rows.append(_row("demonstrator", 0, noise, steps, result, s))
            log(_line(rows[-1]))
        for n in cfg.demos:
            demos = latent.first(n)
            if "switching-p" in cfg.methods:
                t0 = time.time()
                sp = fit_switching_p(demos, replace(cfg, mdn=replace(cfg.mdn, seed=cfg.seed)))
                fit_s = time.time() - t0
                report = goal_report(sp, demos, env, model, cfg)
                goals += [{"demos": n, **g} for g in report]
                fits[f"switching-p x{n}"] = {
                    "mdn": sp.mdn.summary(),
                    "fsm": sp.fsm.summary(),
                    "component_selection": sp.selection,
                    "fsm_balls": [report[c]["ball"] for c in sp.fsm.order],
                    "fit_seconds": fit_s,
                }
                policy = SwitchingPPolicy(
                    sp.mdn, sp.fsm, demos.dt, env.action_low, env.action_high, cfg.dwell_consecutive
                )
                for regime, noise, steps in regimes:
                    result, s = score(policy, "switching-p", n, noise, steps)
                    rows.append(_row("switching-p", n, noise, steps, result, s))
                    plots_data[("switching-p", n, regime)] = result
                    log(_line(rows[-1]))
                if n == min(cfg.demos):
                    figures += goal_figures(out, sp, demos, demo_episodes, model, report, n, name=names)
                    plots_data["sp"] = sp
            if "lstm" in cfg.methods:
                t0 = time.time()
                net, mse = fit_lstm(demos, replace(cfg.lstm, seed=cfg.seed))
                fits[f"lstm x{n}"] = {"train_mse": mse, "fit_seconds": time.time() - t0}
                policy = LSTMPolicy(net, demos.center, demos.scale, env.action_low, env.action_high)
                for regime, noise, steps in regimes:
                    result, s = score(policy, "lstm", n, noise, steps)
                    rows.append(_row("lstm", n, noise, steps, result, s))
                    plots_data[("lstm", n, regime)] = result
                    log(_line(rows[-1]))
            if "gail" in cfg.methods and n in cfg.gail_counts():
                ep = demo_episodes.subset(slice(0, n))
                s_exp = ep.states[:, :-1].reshape(-1, ep.states.shape[-1])
                a_exp = ep.actions.reshape(-1, ep.actions.shape[-1])
                gcfg = replace(cfg.gail, seed=cfg.seed)
                log(f"GAIL from proprioception on {n} demonstrations: {gcfg.episodes} episodes x {gcfg.horizon} steps")
                policy, glog = train_gail(s_exp, a_exp, gcfg, progress=progress)
                fits[f"gail x{n}"] = {"config": asdict(gcfg), **glog}
                result, s = score(policy, "gail", n, 0.0, cfg.clean_steps)
                rows.append(_row("gail", n, 0.0, cfg.clean_steps, result, s, train_seconds=glog["seconds"]))
                log(_line(rows[-1]))
        if "sp" in plots_data:
            figures.append(rollout_figure(out, plots_data, min(cfg.demos), name=names))
    finally:
        env.close()
    seconds["total"] = time.time() - t_start
    return {
        "run": str(run),
        "rows": rows,
        "goals": goals,
        "fits": fits,
        "seconds": seconds,
        "figures": figures,
        "config": {k: v for k, v in asdict(cfg).items()},
        "paper": {str(k): v for k, v in PAPER_TABLE.items()},
    }


def _line(row: dict) -> str:
    regime = "noisy" if row["noise"] else "clean"
    return (
        f"{row['method']:<11} {row['demos']:>3} demos, {regime} {row['steps']} steps: reward {row['mean']:.2f} "
        f"± {row['ci95']:.2f} over {len(row['rewards'])} rollouts"
    )


def markdown(result: dict) -> str:
    """Table 1, ours beside the paper's, plus the goals and the wall time."""
    cells: dict[int, dict[str, str]] = {}
    for r in result["rows"]:
        key = r["method"] if r["method"] == "gail" else f"{r['method']} {'noisy' if r['noise'] else 'clean'}"
        cells.setdefault(r["demos"], {})[key] = f"{r['mean']:.2f} ± {r['ci95']:.2f}"
    cols = ["switching-p clean", "switching-p noisy", "lstm clean", "lstm noisy", "gail"]
    n_roll = len(result["rows"][0]["rewards"]) if result["rows"] else 0
    lines = [
        f"# Table 1: imitation on the reacher (mean reward of 3, 95% interval over {n_roll} rollouts)",
        "",
        "| demos | | Switching-P clean | Switching-P noisy | LSTM clean | LSTM noisy | GAIL (proprioception) |",
        "|---|---|---|---|---|---|---|",
    ]
    for n in sorted(cells):
        if n == 0:  # the demonstrator's row: what the task allows under each regime
            ceiling = [cells[0].get(f"demonstrator {r}", "---") for r in ("clean", "noisy")]
            lines.append(f"| ceiling | scripted demonstrator (true state) | {ceiling[0]} | {ceiling[1]} | | | |")
            continue
        lines.append(f"| {n} | ours | " + " | ".join(cells[n].get(c, "---") for c in cols) + " |")
        if n in PAPER_TABLE:
            lines.append(f"| {n} | paper | " + " | ".join(PAPER_TABLE[n][c] for c in cols) + " |")
    if result["goals"]:
        lines += [
            "",
            "Goals found by the mixture (end-effector error of where each goal's P-law takes the arm):",
            "",
            "| demos | component | ball | error (cm) | nearest demo frame (cm) |",
            "|---|---|---|---|---|",
        ]
        for g in result["goals"]:
            lines.append(
                f"| {g['demos']} | {g['component']} | {g['ball']} | {100 * g['end_effector_error']:.2f} | "
                f"{100 * g['nearest_frame_error']:.2f} |"
            )
    lines += ["", f"Wall time: {result['seconds']['total'] / 60:.1f} min. Run: `{result['run']}`."]
    return "\n".join(lines) + "\n"
