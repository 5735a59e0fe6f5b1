"""The schema of ``nvae compare``'s ``report.json``: the one place that writes it and reads it back.

``compare`` builds a :class:`CompareReport` and writes it with :meth:`CompareReport.write`;
``reproduce`` reads it with :func:`load_compare`, which refuses a file that lacks a field or holds a
value of the wrong type in one line naming the file and the field. The types are pydantic models,
so a reader gets attributes (``report.models["newtonian"].aggregate.success["PID"].mean``) instead
of nested string keys.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from .errors import UserError
from .io import write_json


class _Schema(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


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
    code_version: dict[str, str | bool | None] | None = None

    def write(self, path: str | Path) -> None:
        write_json(path, self.model_dump(exclude_none=False))


def load_compare(path: str | Path) -> CompareReport:
    """The report at ``path``; a :class:`UserError` naming the file and the first bad field."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise UserError(f"{path}: not a readable report ({e})") from None
    try:
        return CompareReport.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        where = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise UserError(f"{path}: field {where}: {err['msg']}") from None
