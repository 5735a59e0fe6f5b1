"""The report's sections: per paper item its claim, table, figures, commands and verdict."""

from __future__ import annotations

from pathlib import Path

from ..models import MODELS
from ..protocol import (
    NOISE_CURVE,
    PATH_TOLERANCE_M,
    STANDIN_VALIDATION_SEEDS,
    TEST_DEMO_SEED,
    TEST_ROLLOUT_SEED,
    VALIDATION_DEMO_SEED,
)
from ..reports import CompareReport, DmpReport, ImitationReport, StandinReport
from .parts import cell, cm, judge, missing_steps, new_section, not_run, read_result, stat
from .steps import Budget, first_run, noise_step
from .verdicts import (
    FIG2_BAR,
    FIG4_BAR,
    GOAL_RADIUS_M,
    ONE_DEMO,
    PAPER_ENVS,
    STANDIN_GOAL_M,
    contrast_verdict,
    dmp_verdict,
    goals_verdict,
    min_corr,
    pid_success,
    standin_verdict,
    table1_verdict,
)


def _contrast_rows(result: CompareReport, env: str) -> list[list[str]]:
    rows = []
    for model, m in result.models.items():
        a, n = m.aggregate, len(m.per_seed)
        pct = {k: stat(a.success[k], 100, "{:.0f}") + " %" if k in a.success else "n/a" for k in ("P", "PID", "MPC")}
        rows.append(
            [
                env,
                model + (f" ({n} seeds)" if n > 1 else ""),
                stat(a.min_abs_correlation),
                stat(a.folded_fraction, 100, "{:.1f}") + " %",
                pct["P"],
                pct["PID"],
                pct["MPC"],
            ]
        )
    return rows


def _contrast_models(b: Budget) -> dict[str, tuple[str, ...]]:
    """Each environment of the budget's contrast with the models its ``nvae compare`` step trains."""
    out = {}
    for st in b.steps:
        if st.name.startswith("contrast_"):
            models = st.flag("--models")
            if models is None:
                models = list(MODELS)
            out[st.name.removeprefix("contrast_")] = tuple(models)
    return out


def build_sections(out: Path, b: Budget, records: dict) -> list[dict]:
    wanted = _contrast_models(b)
    unreadable = []
    contrast = {env: read_result(out, f"contrast_{env}", records, CompareReport, unreadable) for env in wanted}
    measured = {env: r for env, r in contrast.items() if r is not None}
    names = [f"contrast_{env}" for env in wanted]
    not_here = [env for env in PAPER_ENVS if env not in wanted]
    columns = ["environment", "model", "min abs correlation", "folded", "P success", "PID success", "MPC success"]
    rows = [row for env, r in measured.items() for row in _contrast_rows(r, env)]
    sections = []

    fig2 = new_section(
        "Fig. 2: latent spaces",
        "Only the NewtonianVAE's latent space correlates with the true position "
        "(point mass, reacher-2D, fetch-3D); E2C and the VAE mix or fold the coordinates.",
        records,
        names,
        columns=columns[:4],
        rows=[r[:4] for r in rows],
    )
    judge(fig2, records, contrast_verdict(contrast, wanted, min_corr, "min |correlation|", *FIG2_BAR))
    fig2["notes"] += unreadable
    fig2["figures"] = [str(out / env / "latent_spaces.png") for env in measured]
    if not_here:
        fig2["notes"].append(f"{', '.join(not_here)}: not part of the {b.name} budget")
    sections.append(fig2)

    fig4 = new_section(
        "Fig. 4: P-control trajectories, PID and MPC convergence",
        "Only in the NewtonianVAE's latent does a "
        "P-controller (K_p 8) lead the system from the start to the goal image; PID (8, 2, 0.5) converges for it "
        "and not for the baselines; MPC with CEM is the contrast.",
        records,
        names,
        columns=columns[:2] + columns[4:],
        rows=[r[:2] + r[4:] for r in rows],
    )
    judge(fig4, records, contrast_verdict(contrast, wanted, pid_success, "PID success", *FIG4_BAR))
    fig4["notes"] += unreadable
    for env, r in measured.items():
        fig4["figures"] += [str(out / env / "convergence_PID.png")]
        fig4["figures"] += [str(first_run(out, env, m, r.seed) / "control" / "trajectories_P.png") for m in r.models]
        fig4["notes"].append(f"{env}: success = final true distance < {r.threshold:g}, on {r.goals}")
    if not_here:
        fig4["notes"].append(f"{', '.join(not_here)}: not part of the {b.name} budget")
    sections.append(fig4)

    sections += _imitation_sections(out, b, records)
    sections.append(_standin_section(out, records))
    sections.append(_dmp_section(out, b, records))
    return sections


def _noise_rows(out: Path, records: dict, unreadable: list[str]) -> list[list[str]]:
    """Table 1's noisy cells and the demonstrator's at each level of the noise curve."""
    rows = []
    for std in NOISE_CURVE:
        r = read_result(out, noise_step(std), records, ImitationReport, unreadable)
        if r is None:
            continue
        cells = {(row.demos, row.method): row for row in r.rows if row.noise > 0}
        for n in r.config["demos"]:
            for method in r.config["methods"]:
                if (n, method) in cells:
                    rows.append([str(n), f"{method}, noise std {std:g}", "", cell(cells[(n, method)]), "", ""])
        if (0, "demonstrator") in cells:
            ceiling = cell(cells[(0, "demonstrator")])
            rows.append(["ceiling", f"scripted demonstrator, noise std {std:g}", "", ceiling, "", ""])
    return rows


def _imitation_sections(out: Path, b: Budget, records: dict) -> list[dict]:
    curve = [n for n in map(noise_step, NOISE_CURVE) if n in {st.name for st in b.steps}]
    names = ["contrast_reacher", "reacher_demos", "table1"]
    step = next((st for st in b.steps if st.name == "table1"), None)
    methods = tuple(",".join(step.flag("--methods") or []).split(",")) if step else ()
    unreadable = []
    r = read_result(out, "table1", records, ImitationReport, unreadable)
    t1 = new_section(
        "Table 1: imitation from demonstrations (reacher, reward max 3.0)",
        "Switching P-controllers found by "
        "the MDN reach all three balls in order from a single demonstration (3.0 clean, 2.17 with action noise); "
        "an LSTM needs 10 (0.81 with one); GAIL with 100 demonstrations reaches 0.62.",
        records,
        names,
        columns=["demos", "method", "clean (ours)", "noisy (ours)", "clean (paper)", "noisy (paper)"],
    )
    f5 = new_section(
        "Fig. 5: the mixture of P-controllers and the rollouts",
        "From one demonstration the MDN's components "
        "tile the latent space, one goal at each ball, and the FSM over them reproduces the task; "
        "the LSTM's rollouts drift.",
        records,
        names,
        columns=["demos", "component", "ball", "final finger error (cm)"],
    )
    t1["notes"] += unreadable
    f5["notes"] += unreadable
    # the noise curve is evidence beside Table 1, not part of its verdict: its steps' commands and time
    # are the section's, a step that did not finish is named
    t1["commands"] += [records[n]["command"] for n in curve if n in records]
    t1["seconds"] += sum(records[n]["seconds"] for n in curve if n in records)
    if (missing := missing_steps(records, curve)) and not not_run(records, curve):
        t1["notes"].append("noise curve not measured: " + missing)
    judge(t1, records, table1_verdict(r, methods))
    judge(f5, records, goals_verdict(r))
    if r is None:
        return [t1, f5]
    cells = {(row.demos, row.method, row.noise > 0): row for row in r.rows}
    paper = r.paper
    for n in r.config["demos"]:
        for method in r.config["methods"]:
            if method == "gail":
                if (n, "gail", False) in cells:
                    gail = cell(cells[(n, "gail", False)])
                    t1["rows"].append([str(n), "gail", gail, "", paper.get(str(n), {}).get("gail", ""), ""])
                continue
            clean, noisy = cells.get((n, method, False)), cells.get((n, method, True))
            p = paper.get(str(n), {})
            t1["rows"].append(
                [str(n), method]
                + [cell(c) for c in (clean, noisy)]
                + [p.get(f"{method} clean", ""), p.get(f"{method} noisy", "")]
            )
    clean, noisy = cells.get((0, "demonstrator", False)), cells.get((0, "demonstrator", True))
    if clean or noisy:  # the ceiling: the scripted demonstrator from the true state, same starts and noise
        scores = [cell(c) for c in (clean, noisy)]
        t1["rows"].append(["ceiling", "scripted demonstrator (true state)", *scores, "", ""])
    noise_unreadable = []
    noise_rows = _noise_rows(out, records, noise_unreadable)
    t1["notes"] += noise_unreadable
    if noise_rows:
        t1["rows"] += noise_rows
        t1["notes"].append(
            "noise std rows: the same starts and rollout seed with more action noise than Appendix B's 0.25 (the "
            "noisy column); on this damped arm std 0.5 costs switching-P about what the paper's noise did"
        )
    t1["notes"].append(
        f"{r.config['rollouts']} rollouts per cell, ± 95% interval; demonstrations of seed "
        f"{TEST_DEMO_SEED} and rollouts of seed {TEST_ROLLOUT_SEED} (validation seeds: settings were "
        f"chosen on demonstrations {VALIDATION_DEMO_SEED} and {TEST_DEMO_SEED}-{TEST_DEMO_SEED + 9}, on rollouts of "
        f"seed 0 and {TEST_ROLLOUT_SEED})"
    )
    t1["figures"] = [f for f in r.figures if Path(f).name == "rollouts.png"]
    goals = [g for g in r.goals if g.demos == ONE_DEMO]
    f5["rows"] = [[str(g.demos), str(g.component), str(g.ball), f"{100 * g.end_effector_error:.2f}"] for g in goals]
    f5["figures"] = [f for f in r.figures if Path(f).name in ("goals.png", "rollouts.png")]
    f5["notes"].append(f"a goal counts where its P-law ends within {GOAL_RADIUS_M:g} of its ball (the reward's radius)")
    return [t1, f5]


def _standin_section(out: Path, records: dict) -> dict:
    unreadable = []
    r = read_result(out, "standin", records, StandinReport, unreadable)
    s = new_section(
        "Fig. 6: goals and segmentation from recorded frames (PR2 stand-in)",
        "From 836 recorded frames and "
        "actions, no true state, the small-data model (A = 0, B = 0, C = 1, KL to N(0, 1)) and the MDN with the "
        "entropy term find the six goals of the PR2's hexagon and segment the sequence.",
        records,
        ["standin"],
        columns=["target", "goal error (cm)"],
    )
    s["notes"].append(
        "no PR2 recording is reachable here: Fetch's arm driven through six targets in a hexagon, "
        "exported as a Minari dataset without states (docs/recorded.md)"
    )
    s["notes"] += unreadable
    judge(s, records, standin_verdict(r))
    if r is None:
        return s
    fits = [r] if r.paper_fit is None else [r, r.paper_fit]
    if r.paper_fit is not None:
        s["columns"] = ["target", "goal error (cm)", "the paper's fit: goal error (cm)"]
    s["rows"] = [[str(k), *(f"{100 * f.goal_errors_m[k]:.1f}" for f in fits)] for k in range(len(r.goal_errors_m))]
    s["rows"].append(["held-out frames segmented correctly", *(f"{100 * f.segment_accuracy:.0f}%" for f in fits)])
    s["notes"].append(f"the MDN: {_standin_fit(r)}")
    if r.paper_fit is not None:
        s["notes"].append(f"the paper's fit, beside the verdict and never in it: {_standin_fit(r.paper_fit)}")
    within = sum(e < STANDIN_GOAL_M for e in r.goal_errors_m)
    seeds = STANDIN_VALIDATION_SEEDS
    role = "a validation seed" if r.seed in seeds else "not a validation seed"
    s["notes"].append(
        f"{within} of 6 goals within 3 cm of their targets; seed {r.seed} ({role}: settings were chosen or "
        f"rejected on seeds {seeds.start}-{seeds.stop - 1}), {r.epochs} epochs"
    )
    s["figures"] = [f.figure for f in fits]
    return s


def _standin_fit(f) -> str:
    """How a stand-in fit was made, in words."""
    chart = "in the latent's action-aligned chart" if f.chart == "action" else "in the latent"
    unit = "largest recorded action" if f.min_gain_unit == "recorded" else "action bound"
    return f"P-laws {chart}, the gain floor in units of each coordinate's {unit}, {f.restarts} starts"


def _dmp_section(out: Path, b: Budget, records: dict) -> dict:
    dmp_steps = [st for st in b.steps if st.name.startswith("dmp_")]
    # the raw acceleration as the action is the paper's variant: rows beside the verdict, not in it
    paper = [st.name for st in dmp_steps if st.flag("--action") == ["raw"]]
    names = [f"contrast_{b.dmp_env}"] + [st.name for st in dmp_steps if st.name not in paper]
    s = new_section(
        "Fig. 7: DMP path following in the latent space",
        "A DMP fitted to a demonstration in the NewtonianVAE's "
        "latent space follows the path from pixels (fetch-3D), also from a moved start.",
        records,
        names,
        columns=["demonstration", "start moved (cm)", "rollouts", "RMS path error (cm)", "final error (cm)"],
    )
    s["commands"] += [records[n]["command"] for n in paper if n in records]
    s["seconds"] += sum(records[n]["seconds"] for n in paper if n in records)
    offsets = {
        st.name: tuple(float(v) for v in ",".join(st.flag("--start-offsets") or ["0,0.05"]).split(",") if v)
        for st in dmp_steps
    }
    unreadable = []
    results = {name: read_result(out, name, records, DmpReport, unreadable) for name in offsets}
    s["notes"] += unreadable
    judged = [n for n in offsets if n not in paper]
    judge(s, records, dmp_verdict({n: results[n] for n in judged}, {n: offsets[n] for n in judged}))
    if (missing := missing_steps(records, paper)) and not not_run(records, paper):
        s["notes"].append("the paper's variant not measured: " + missing)
    for name, r in results.items():
        if r is None:
            continue
        for row in r.summary:
            s["rows"].append(
                [
                    f"{row.demo}, the DMP's acceleration as the action (the paper)" if name in paper else row.demo,
                    f"{100 * row.start_offset:g}",
                    str(row.rollouts),
                    cm(row.rms_m_mean),
                    cm(row.final_error_m_mean),
                ]
            )
        s["figures"] += r.figures
    if any(r is not None for r in results.values()):
        s["notes"].append(
            f"a path counts as followed within {100 * PATH_TOLERANCE_M:g} cm RMS; the G path of "
            "docs/dmp.md, drawn by a scripted tracker (visual) or in latent coordinates (latent); the action is the "
            "one the learned transition needs for the DMP's acceleration (docs/dmp.md) unless the row says otherwise; "
            "the paper's variant is shown beside the verdict, which judges the default"
        )
    return s
