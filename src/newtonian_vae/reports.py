"""The schemas of the result files that one experiment writes and another reads: ``nvae compare``'s
report, ``nvae imitate``'s Table 1, the recorded-data stand-in's and ``nvae dmp``'s results.

A writer validates its result through its schema and writes it (:meth:`_Schema.write`); a reader
(``reproduce``) loads it with :func:`load`, which refuses a file that lacks a field or holds a value
of the wrong type in one line naming the file and the field. The types are pydantic models, so a
reader gets attributes (``report.models["newtonian"].aggregate.success["PID"].mean``) instead of
nested string keys. Free-form parts (fit logs, settings) stay dictionaries.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from .errors import UserError
from .io import WRITTEN_BY, write_json, write_result


class _Schema(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    def write(self, path: str | Path, command: str | None = None) -> None:
        """Write the report as JSON, atomically; as ``nvae command``'s result when ``command`` is given
        (the output guard then lets only that command replace it)."""
        if command is None:
            write_json(path, self.model_dump())
        else:
            write_result(path, command, self.model_dump())


#: What made a result (``provenance.code_version``); ``None`` in files written before it was recorded.
CodeVersion = dict[str, str | bool | None] | None


class Stat(_Schema):
    """Mean, sample sd, min and max of one number over training seeds."""

    mean: float
    sd: float
    min: float
    max: float

    @classmethod
    def of(cls, values: Iterable[float | None]) -> Stat | None:
        """The statistics of the values that are not ``None``; ``None`` when there are none."""
        values = [v for v in values if v is not None]
        if not values:
            return None
        sd = float(np.std(values, ddof=1)) if len(values) > 1 else 0.0
        return cls(mean=float(np.mean(values)), sd=sd, min=float(np.min(values)), max=float(np.max(values)))


class AxisCorrelation(_Schema):
    """A latent axis matched to a true coordinate (``nvae eval``) and their correlation."""

    axis: int
    coordinate: str
    correlation: float
    sign: int


class Fold(_Schema):
    """The fold map's summary (``nvae eval``): the share of a grid of true positions where the
    latent's orientation on ``axes`` reverses (folded) or nearly vanishes (weak)."""

    axes: list[int]
    grid: list[int]
    folded_fraction: float
    weak_fraction: float


class TaskPrecision(_Schema):
    """``Env.task_precision`` of one controller: mean final end-effector error (m) and the share of
    episodes ending within the task's reward condition."""

    mean_end_effector_error: float
    reward_condition_share: float


class SeedResult(_Schema):
    """One model trained on one seed: its latent's correlations, and P / PID / MPC control from the
    report's goals (controllers keyed by label)."""

    seed: int
    correlations: list[AxisCorrelation]
    min_abs_correlation: float
    fold: Fold | None
    control_axes: list[int]
    control_signs: list[int]
    success: dict[str, float]
    mean_final_distance: dict[str, float]
    task_precision: dict[str, TaskPrecision | None]
    ms_per_step: dict[str, float]
    train_seconds: float
    epochs: int
    warnings: list[str]
    threshold: float
    commands: list[str]


_TASK_FIELDS = tuple(TaskPrecision.model_fields)


class TaskPrecisionStats(_Schema):
    mean_end_effector_error: Stat | None
    reward_condition_share: Stat | None


class Aggregate(_Schema):
    """Every number of :class:`SeedResult` over the training seeds (``None``: no seed has it)."""

    min_abs_correlation: Stat | None
    folded_fraction: Stat | None
    success: dict[str, Stat | None]
    mean_final_distance: dict[str, Stat | None]
    task_precision: dict[str, TaskPrecisionStats]

    @classmethod
    def of(cls, per_seed: list[SeedResult]) -> Aggregate:
        first = per_seed[0]
        return cls(
            min_abs_correlation=Stat.of(r.min_abs_correlation for r in per_seed),
            folded_fraction=Stat.of(r.fold.folded_fraction if r.fold else None for r in per_seed),
            success={c: Stat.of(r.success.get(c) for r in per_seed) for c in first.success},
            mean_final_distance={
                c: Stat.of(r.mean_final_distance.get(c) for r in per_seed) for c in first.mean_final_distance
            },
            task_precision={
                c: TaskPrecisionStats(
                    **{
                        k: Stat.of(getattr(r.task_precision[c], k) for r in per_seed)
                        for k in TaskPrecision.model_fields
                    }
                )
                for c, t in first.task_precision.items()
                if t
            },
        )


class ModelResult(_Schema):
    """One model over every training seed."""

    # Reports written before this schema also held a copy of the first seed's fields here.
    model_config = ConfigDict(extra="ignore", frozen=True)

    per_seed: list[SeedResult]
    aggregate: Aggregate

    @classmethod
    def of(cls, per_seed: list[SeedResult]) -> ModelResult:
        return cls(per_seed=per_seed, aggregate=Aggregate.of(per_seed))


class CompareReport(_Schema):
    """``nvae compare ENV``'s report: every model trained on the same data (collected with ``seed``),
    on training seeds ``seeds``, scored on the goals of ``control_seed``."""

    env: str
    preset: str
    seed: int
    seeds: list[int]
    control_seed: int
    goals: str
    threshold: float
    models: dict[str, ModelResult]
    command: str
    code_version: CodeVersion = None


class BallReached(_Schema):
    """Of one cell's rollouts: the share that scored ``ball`` and the finger's median closest approach
    to it at joint speed < 0.2 (m; ``None`` where none came slow)."""

    ball: int
    reached_share: float
    median_closest_slow_distance: float | None


class ImitationRow(_Schema):
    """One cell of Table 1: a method from ``demos`` demonstrations (0: the scripted demonstrator), with
    action noise of std ``noise``, scored over rollouts of ``steps`` steps."""

    method: str
    demos: int
    noise: float
    steps: int
    rewards: list[int]
    mean: float
    ci95: float
    per_ball: list[BallReached]
    seconds: float
    train_seconds: float | None = None


class GoalRow(_Schema):
    """A goal of the mixture fitted on ``demos`` demonstrations (Fig. 5): the ball its P-law reaches and
    how close the finger ends to it (m)."""

    demos: int
    component: int
    ball: int
    end_effector_error: float
    nearest_frame_error: float
    goal: list[float]
    reached_speed: float


class ImitationReport(_Schema):
    """``nvae imitate``'s result: Table 1's cells, Fig. 5's goals, the fits and the settings."""

    run: str
    rows: list[ImitationRow]
    goals: list[GoalRow]
    fits: dict[str, dict[str, Any]]
    seconds: dict[str, float]
    figures: list[str]
    config: dict[str, Any]
    paper: dict[str, dict[str, str]]
    code_version: CodeVersion = None


class StandinFit(_Schema):
    """One mixture fit of the stand-in's trained run: goal errors (m, by target), the share of
    held-out frames segmented right, and the fit's settings."""

    goal_errors_m: list[float]
    segment_accuracy: float
    figure: str
    chart: str
    min_gain_unit: str
    restarts: int


class StandinReport(_Schema):
    """The recorded-data stand-in's result (Fig. 6): each of the six goals' distance to its target (m),
    ordered by target, and the share of held-out frames segmented to the right target."""

    frames: int
    goal_errors_m: list[float]
    segment_accuracy: float
    test_frames: int
    mdn_fit_seconds: float
    goal_components_by_target: list[int]
    figure: str
    seed: int
    epochs: int
    entropy_weight: float
    seconds: dict[str, float]
    machine: dict[str, Any]
    #: ``MDNConfig.min_gain_unit`` of the fit (results made before it was recorded used ``bound``).
    min_gain_unit: str = "bound"
    #: The mixture's coordinates (``latent``: the paper; ``action``: the action-aligned chart) and its
    #: fit's starts (results made before they were recorded: ``latent`` and 8).
    chart: str = "latent"
    restarts: int = 8
    #: The paper's fit (P-laws in the latent, the floor in bound units, 8 starts) of the same run,
    #: where the result's own fit is another; ``None`` otherwise.
    paper_fit: StandinFit | None = None
    code_version: CodeVersion = None


class DmpSummary(_Schema):
    """Fig. 7, one start offset (m): the path error over its rollouts (m), at the best delay and (in
    results made since it was recorded) at none, with the count of rollouts per delay."""

    demo: str
    start_offset: float
    rollouts: int
    rms_m_mean: float
    rms_m_max: float
    final_error_m_mean: float
    final_error_m_max: float
    rms_m_no_delay_mean: float | None = None
    lag_steps: dict[str, int] | None = None


class DmpReport(_Schema):
    """``nvae dmp``'s result: per rollout and per start offset, the path error of the DMP in the latent."""

    env: str
    rollouts: list[dict[str, Any]]
    summary: list[DmpSummary]
    demonstration: dict[str, Any]
    settings: dict[str, Any]
    figures: list[str] = []
    seconds: float
    code_version: CodeVersion = None


Report = TypeVar("Report", bound=_Schema)


def load(path: str | Path, schema: type[Report]) -> Report:
    """The report of type ``schema`` at ``path``; a :class:`UserError` naming the file and the first bad
    field."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise UserError(f"{path}: not a readable report ({e})") from None
    if isinstance(data, dict):
        data.pop(WRITTEN_BY, None)
    try:
        return schema.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        where = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise UserError(f"{path}: field {where}: {err['msg']}") from None
