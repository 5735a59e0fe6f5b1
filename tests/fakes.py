"""Result files of the shape the experiments write, built through their schemas (no training)."""

from newtonian_vae.reports import CompareReport, ModelResult, SeedResult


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
