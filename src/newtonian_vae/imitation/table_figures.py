"""Table 1's figures: the goals the mixture found with the gate's regions and each goal decoded
(Fig. 5 left), a demonstration framed by its active component, and rollouts in the latent space
(Fig. 5 right)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..eval import imitation_plots as ip
from .demos import LatentDemos
from .policies import SwitchingP

#: Colours of the balls (``envs.reacher.BALL_COLORS``), for the goal figure's captions.
BALL_NAMES = ("red", "green", "blue")


def _component_grid(sp: SwitchingP, points: np.ndarray, n: int = 120):
    """The gate's most probable component over a grid that covers ``points``, and its extent."""
    lo, hi = points.min(0), points.max(0)
    pad = 0.12 * (hi - lo) + 1e-6
    lo, hi = lo - pad, hi + pad
    g0, g1 = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    grid = np.stack(np.meshgrid(g0, g1, indexing="ij"), -1).reshape(-1, 2)
    labels = sp.mdn.pi(grid).argmax(-1).reshape(n, n)
    return labels, (lo[0], hi[0], lo[1], hi[1])


def goal_figures(
    out: Path, sp: SwitchingP, demos: LatentDemos, episodes, model, report, n, name: str = "reacher"
) -> list[str]:
    goals = sp.mdn.goals_latent()
    if goals.shape[1] != 2:
        return []
    shown = min(demos.num_demos, 10)
    pts = np.concatenate([demos.x[:shown].reshape(-1, 2), goals])
    labels, extent = _component_grid(sp, pts)
    with torch.no_grad():
        device = next(model.parameters()).device
        images = model.decode(torch.as_tensor(goals, dtype=torch.float32, device=device))
    images = (images.clamp(0, 1).movedim(-3, -1) * 255).round().byte().cpu().numpy()
    captions = [
        f"goal {r['component']}: ball {r['ball']} ({BALL_NAMES[r['ball']]})\n"
        f"P-law ends {100 * r['end_effector_error']:.1f} cm off"
        for r in report
    ]
    order = " -> ".join(f"{c} (ball {report[c]['ball']})" for c in sp.fsm.order)
    paths = [out / "goals.png", out / "segmentation.png"]
    ip.goals_figure(
        paths[0],
        labels,
        extent,
        [demos.x[i] for i in range(shown)],
        sp.labels[:shown],
        goals,
        images,
        captions,
        f"{name}: MDN of {len(goals)} P-controllers on {n} demonstration(s) ({shown} shown)\nFSM order {order}",
    )
    ip.segmentation_figure(
        paths[1], episodes.frames[0], sp.labels[0], f"{name}: demonstration 0, framed by active component"
    )
    return [str(p) for p in paths]


def rollout_figure(out: Path, data: dict, n: int, name: str = "reacher") -> str:
    sp: SwitchingP = data["sp"]
    goals = sp.mdn.goals_latent()
    panels = []
    for method in ("switching-p", "lstm"):
        for regime in ("clean", "noisy"):
            result = data.get((method, n, regime))
            if result is not None:
                shown = result[:8]
                mean = np.mean([r.reward for r in result])
                panels.append(
                    (
                        f"{method}, {regime}, {n} demo(s)\n{len(shown)} of {len(result)} rollouts, "
                        f"mean reward {mean:.2f}",
                        [r.latents for r in shown],
                    )
                )
    pts = np.concatenate([np.concatenate([t for _, ts in panels for t in ts]), goals])
    labels, extent = _component_grid(sp, pts)
    path = out / "rollouts.png"
    ip.rollouts_figure(
        path, panels, labels, extent, goals, title=f"{name}: rollouts in latent space, {n} demonstration(s)"
    )
    return str(path)
