"""Readings of the model during training that need no true state (what a user with recorded data
has): the latent's response to the actions, whether the decoder uses the latent, which axes the
action must push its own way. Training decisions (the early check, start selection) use only these."""

from __future__ import annotations

import numpy as np
import torch

from ..data.episodes import Episodes
from ..eval.latent import action_response, local_action_response, weak_response_fraction
from ..models.base import LatentModel, to_float_images


def response_row(model: LatentModel, episodes: Episodes, device, n: int = 8, n_local: int = 32) -> dict:
    """Diagonal of the latent's measured action response (:func:`action_response`) on the first
    ``n`` training episodes, as ``response_i``, and the share of frames of the first ``n_local``
    where it is weak or reversed in a latent neighbourhood (:func:`local_action_response`,
    below a quarter of the global response), as ``weak_response_i``: an unsupervised reading
    of a flat or folded axis. Empty for models without designated positions or with more
    latent axes than actions."""
    if not model.designated_position or model.latent_dim != episodes.action_dim:
        return {}
    m = min(max(n, n_local), episodes.num_episodes)
    x = np.concatenate(
        [
            model.encode_mean(torch.from_numpy(episodes.frames[i : min(i + 8, m)]).to(device).flatten(0, 1))
            .cpu()
            .numpy()
            for i in range(0, m, 8)
        ]
    ).reshape(m, episodes.num_steps + 1, -1)
    r = action_response(x[:n], episodes.actions[:n])
    weak = weak_response_fraction(local_action_response(x[:n_local], episodes.actions[:n_local]))
    return {
        **{f"response_{i}": float(r[i, i]) for i in range(model.latent_dim)},
        **{f"weak_response_{i}": w for i, w in enumerate(weak)},
    }


def signed_axes(model: LatentModel) -> bool:
    """Whether action ``i`` must push latent axis ``i`` its own way: the NewtonianVAE's positive
    diagonal ``C``. The unconstrained Full-NewtonianVAE (any ``C``) and the models without a
    designated position are only checked for a decoder that ignores the latent."""
    return model.signed_axes


@torch.no_grad()
def recon_gain(model: LatentModel, frames: torch.Tensor, n: int = 256) -> float:
    """How much the decoder uses the latent: mean ``log p(I | x(I)) - log p(I | x(I'))`` in nats
    per frame over ``n`` training frames, ``x`` the posterior mean and ``I'`` another frame of
    the set (a fixed shuffle). 0 when the decoder draws the same image whatever ``x`` is."""
    idx = torch.linspace(0, len(frames) - 1, min(n, len(frames))).long()
    images = to_float_images(frames[idx])
    x, _ = model.encode(frames[idx])
    perm = torch.randperm(len(x), generator=torch.Generator().manual_seed(0)).to(x.device)
    return (model.log_likelihood(x, images) - model.log_likelihood(x[perm], images)).mean().item()
