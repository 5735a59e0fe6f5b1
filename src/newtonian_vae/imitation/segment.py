"""Goals and a segmentation of recorded sequences from their latents and actions alone (Fig. 6's
PR2 setting): the mixture of P-controllers (:mod:`.mdn`) fitted in the latent (the paper) or in its
action-aligned chart (:mod:`.chart`), each step labelled by its most responsible component."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from ..configs import CHARTS
from .chart import ActionChart, fit_action_chart
from .demos import latent_frame
from .mdn import FittedMDN, MDNConfig
from .mdn_fit import fit_mdn


@dataclass
class Segmentation:
    """The fitted mixture, the coordinates it works in, and where its goals are."""

    mdn: FittedMDN
    #: The mixture's coordinates of every frame of every sequence (the latent's own units, or the
    #: normalised chart); ``mdn.responsibilities`` takes them.
    coords: list[np.ndarray]
    actions: list[np.ndarray]
    chart: ActionChart | None
    #: For each component, ``(sequence, frame)`` of the searched frame whose coordinates are nearest its goal.
    nearest: list[tuple[int, int]]
    fit_seconds: float
    #: With the chart, :meth:`~.chart.ActionChart.step_residual` on the fitted frames and on the held-out
    #: ones (``None`` where none are held out): a check of its premise (docs/recorded.md).
    chart_residual: dict | None = None

    def labels(self, i: int) -> np.ndarray:
        """The most responsible component of every step of sequence ``i``, ``(T_i - 1,)``."""
        return self.mdn.responsibilities(self.coords[i][:-1], self.actions[i]).argmax(1)


def fit_segmentation(
    x: list[np.ndarray],
    u: list[np.ndarray],
    fit_frames: list[int],
    center: np.ndarray,
    scale: np.ndarray,
    cfg: MDNConfig,
    chart: str = "action",
    near_frames: list[int] | None = None,
) -> Segmentation:
    """Fit the mixture to sequences of latents ``x[i] (T_i, D)`` (the latent's own units) and actions
    ``u[i] (T_i - 1, du)``, on the first ``fit_frames[i]`` frames of each (the chart too; the rest
    held out); ``center`` and ``scale`` normalise the latent. Each goal's nearest frame is searched
    among the first ``near_frames[i]`` frames of each sequence (default ``fit_frames``)."""
    if chart not in CHARTS:
        raise ValueError(f"chart must be one of {', '.join(CHARTS)}, got {chart!r}")
    if not (len(x) == len(u) == len(fit_frames)) or not x:
        raise ValueError("one action sequence and one fitted length per latent sequence are needed")
    if any(not 2 <= f <= len(xi) for f, xi in zip(fit_frames, x, strict=True)):
        raise ValueError(f"each sequence needs 2 to all of its frames fitted, got {fit_frames}")
    z = [(np.asarray(xi, np.float64) - center) / scale for xi in x]
    u = [np.asarray(ui, np.float64) for ui in u]
    phi, residual = None, None
    if chart == "action":
        phi = fit_action_chart([(zi[:f], ui[: f - 1]) for zi, ui, f in zip(z, u, fit_frames, strict=True)])
        residual = _residuals(phi, z, u, fit_frames)
        coords = [phi(zi) for zi in z]
        z, center, scale = coords, np.zeros(u[0].shape[1]), np.ones(u[0].shape[1])
    else:
        coords = [np.asarray(xi, np.float64) for xi in x]
    speed = [np.linalg.norm(np.diff(zi, axis=0, prepend=zi[:1]), axis=1) for zi in z]
    rows = [slice(0, f - 1) for f in fit_frames]
    t0 = time.time()
    mdn = fit_mdn(
        np.concatenate([zi[r] for zi, r in zip(z, rows, strict=True)]),
        np.concatenate([ui[r] for ui, r in zip(u, rows, strict=True)]),
        np.concatenate([si[r] for si, r in zip(speed, rows, strict=True)]),
        cfg,
        center,
        scale,
    )
    seconds = time.time() - t0
    near = fit_frames if near_frames is None else near_frames
    nearest = []
    for g in mdn.goals_latent():
        d = [np.linalg.norm((c[:n] - g) / scale, axis=1) for c, n in zip(coords, near, strict=True)]
        i = int(np.argmin([di.min() for di in d]))
        nearest.append((i, int(np.argmin(d[i]))))
    return Segmentation(mdn, coords, u, phi, nearest, seconds, residual)


def segment_episodes(
    model, latent_stats: dict, episodes, fit: int, cfg: MDNConfig, chart: str = "action", device: str = "cpu"
) -> tuple[Segmentation, list[list[int]]]:
    """``nvae segment``'s fit: every episode of ``episodes`` (frames ``(T, H, W, 3)``, actions
    ``(T - 1, du)``) encoded by ``model`` on ``device``, the mixture fitted on each one's first ``fit``
    frames (:func:`fit_segmentation`, normalised by the run's ``latent_stats``), and the label of
    every step of every episode."""
    with torch.no_grad():
        x = [
            model.encode_mean(torch.from_numpy(np.asarray(f)).to(device)).cpu().numpy().astype(np.float64)
            for f in episodes.frames
        ]
    center, scale = latent_frame(latent_stats)
    u = [np.asarray(a, np.float64) for a in episodes.actions]
    seg = fit_segmentation(x, u, [fit] * len(x), center, scale, cfg, chart)
    return seg, [seg.labels(i).tolist() for i in range(len(x))]


def _residuals(phi: ActionChart, z, u, fit_frames) -> dict:
    """The chart's step residual over the fitted steps and over the held-out ones, every sequence pooled."""
    fitted = [(zi[:f], ui[: f - 1]) for zi, ui, f in zip(z, u, fit_frames, strict=True)]
    held = [(zi[f - 1 :], ui[f - 1 :]) for zi, ui, f in zip(z, u, fit_frames, strict=True)]
    return {"fitted": phi.pooled_step_residual(fitted), "held_out": phi.pooled_step_residual(held)}
