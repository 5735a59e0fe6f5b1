"""Result files of the shape the experiments write, built through their schemas (no training)."""

from newtonian_vae.reports import (
    CompareReport,
    DmpReport,
    DmpSummary,
    GoalRow,
    ImitationReport,
    ImitationRow,
    ModelResult,
    SeedResult,
    StandinReport,
)


def compare_report(env: str, models: dict[str, tuple[float | None, float | None]]) -> dict:
    """The JSON of an ``nvae compare`` report where ``models`` maps each model to its (min |correlation|,
    P and PID success) on one training seed. A ``None`` success leaves out the P and PID cells (a valid
    report); a ``None`` correlation leaves the field out of the seed's row, so the report does not read."""
    rows, dropped = {}, []
    for m, (corr, pid) in models.items():
        success = {} if pid is None else {"P": pid, "PID": pid}
        row = SeedResult(
            seed=0,
            correlations=[],
            min_abs_correlation=0.0 if corr is None else corr,
            fold=None,
            control_axes=[0],
            control_signs=[1],
            success=success,
            mean_final_distance={k: 0.01 for k in success},
            task_precision={},
            ms_per_step={k: 0.1 for k in success},
            train_seconds=1.0,
            epochs=1,
            warnings=[],
            threshold=0.05,
            commands=[],
        )
        rows[m] = ModelResult.of([row])
        if corr is None:
            dropped.append(m)
    report = CompareReport(
        env=env,
        preset="test",
        seed=0,
        seeds=[0],
        control_seed=0,
        goals="test goals",
        threshold=0.05,
        models=rows,
        command=f"nvae compare {env}",
    ).model_dump()
    for m in dropped:
        del report["models"][m]["per_seed"][0]["min_abs_correlation"]
    return report


def imitation_report(rows, goals, config: dict) -> dict:
    """The JSON of an ``nvae imitate`` report: ``rows`` of (demos, method, noise, mean reward), ``goals``
    of (demos, ball, final finger error in m)."""
    return ImitationReport(
        run="run",
        rows=[
            ImitationRow(
                method=method,
                demos=n,
                noise=noise,
                steps=120,
                rewards=[],
                mean=mean,
                ci95=0.1,
                per_ball=[],
                seconds=1.0,
            )
            for n, method, noise, mean in rows
        ],
        goals=[
            GoalRow(
                demos=n,
                component=k,
                ball=ball,
                end_effector_error=e,
                nearest_frame_error=e,
                goal=[0.0],
                reached_speed=0.0,
            )
            for k, (n, ball, e) in enumerate(goals)
        ],
        fits={},
        seconds={},
        figures=[],
        config=config,
        paper={},
    ).model_dump()


def standin_report(errors, accuracy: float | None) -> dict:
    """The JSON of the stand-in's result; a ``None`` accuracy leaves the field out (it does not read)."""
    report = StandinReport(
        frames=836,
        goal_errors_m=list(errors),
        segment_accuracy=0.0 if accuracy is None else accuracy,
        test_frames=100,
        mdn_fit_seconds=1.0,
        goal_components_by_target=list(range(len(errors))),
        figure="none.png",
        seed=1,
        epochs=1,
        entropy_weight=1.0,
        seconds={},
        machine={},
    ).model_dump()
    if accuracy is None:
        del report["segment_accuracy"]
    return report


def dmp_report(env: str, demo: str, rms) -> dict:
    """The JSON of an ``nvae dmp`` result: one summary row per (start offset, mean RMS error in m)."""
    summary = [
        DmpSummary(
            demo=demo,
            start_offset=o,
            rollouts=2,
            rms_m_mean=e,
            rms_m_max=e,
            final_error_m_mean=e,
            final_error_m_max=e,
        )
        for o, e in rms
    ]
    return DmpReport(env=env, rollouts=[], summary=summary, demonstration={}, settings={}, seconds=1.0).model_dump()
