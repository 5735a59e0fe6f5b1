"""The latent-model interface that controllers, training and evaluation depend on.

Every model maps frames to a configuration latent ``x`` (one coordinate per action
dimension for the NewtonianVAE) and back, and scores a batch of windows with its loss.
Controllers and evaluation only call :meth:`LatentModel.encode` and, for plots,
:meth:`LatentModel.decode`; training calls :meth:`LatentModel.loss` and, for its decisions, reads
what this interface exposes (:attr:`~LatentModel.signed_axes`, :attr:`~LatentModel.known_dt`,
:meth:`~LatentModel.log_likelihood`, :meth:`~LatentModel.hold_transition`,
:meth:`~LatentModel.reflect_axis`), never a model's class.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import torch
from torch import nn


@dataclass
class Batch:
    """A batch of aligned windows.

    ``frames[:, t]`` is ``I_t``; ``actions[:, t]`` is ``u_t``, applied between ``I_t`` and
    ``I_{t+1}``. Shapes: frames ``(B, L, H, W, 3)`` uint8, actions ``(B, L-1, du)`` float32.
    """

    frames: torch.Tensor
    actions: torch.Tensor

    def to(self, device: torch.device | str) -> Batch:
        return Batch(self.frames.to(device, non_blocking=True), self.actions.to(device, non_blocking=True))


def to_float_images(frames: torch.Tensor) -> torch.Tensor:
    """uint8 ``(..., H, W, 3)`` -> float ``(..., 3, H, W)`` in [0, 1]."""
    return frames.movedim(-1, -3).float().div_(255.0)


class LatentModel(nn.Module, abc.ABC):
    """Contract: ``encode(frames) -> (mean, std)`` of ``q(x | I)``, each ``(N, latent_dim)``;
    ``decode(x) -> image`` ``(N, 3, H, W)`` in [0, 1]; ``loss(batch, kl_weight) -> (loss,
    metrics)`` with ``loss`` a scalar to minimise and ``metrics`` a dict of floats."""

    latent_dim: int
    #: ``True`` when ``x`` *is* the configuration (one coordinate per action, in order), as in
    #: the NewtonianVAE; otherwise controllers use the coordinates that correlate best with
    #: the true configuration (``control.axes``), as the paper did for its baselines.
    designated_position: bool = True

    @abc.abstractmethod
    def encode(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]: ...

    @abc.abstractmethod
    def decode(self, x: torch.Tensor) -> torch.Tensor: ...

    @abc.abstractmethod
    def loss(self, batch: Batch, kl_weight: float) -> tuple[torch.Tensor, dict[str, float]]: ...

    def log_likelihood(self, x: torch.Tensor, images: torch.Tensor) -> torch.Tensor:
        """``log p(I | x)`` per frame, ``(N,)``, for latents ``(N, D)`` and float images ``(N, 3, H, W)``
        (read by training's decoder-use check). Models without a decoder's likelihood raise."""
        raise NotImplementedError(f"{type(self).__name__} has no image likelihood")

    @property
    def signed_axes(self) -> bool:
        """Whether action ``i`` must push latent axis ``i`` its own way (a positive diagonal gain),
        so that an axis the action moves the wrong way is a fault to repair. Default: no."""
        return False

    @property
    def known_dt(self) -> float | None:
        """The time step the model's transition is built on, where it has one (``None``: none)."""
        return None

    def hold_transition(self, epoch: int) -> None:
        """Before training epoch ``epoch`` (from 0): hold the transition fixed where the model's
        settings ask for it. Default: nothing to hold."""

    def reflect_axis(self, axis: int, optimizer: torch.optim.Optimizer | None = None) -> None:
        """Mirror latent axis ``axis`` (models with :attr:`signed_axes`)."""
        raise NotImplementedError(f"{type(self).__name__} has no signed axes to mirror")

    def prepare(self, frames: torch.Tensor) -> None:
        """Fit data-derived preprocessing on uint8 training frames ``(N, H, W, 3)`` before
        training starts (e.g. input normalisation). The default does nothing."""

    @torch.no_grad()
    def encode_mean(self, frames: torch.Tensor, chunk: int = 1024) -> torch.Tensor:
        """Posterior means of uint8 frames ``(N, H, W, 3)``, in chunks, without gradients."""
        was_training = self.training
        self.eval()
        out = [self.encode(frames[i : i + chunk])[0] for i in range(0, len(frames), chunk)]
        self.train(was_training)
        return torch.cat(out) if out else torch.zeros(0, self.latent_dim)

    def imagine(self, x_prev: torch.Tensor, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Predicted latents ``(N, H, D)`` for action sequences ``(N, H, du)`` from the latents
        of the last two frames ``(N, D)`` (used by MPC). Models without dynamics raise."""
        raise NotImplementedError(f"{type(self).__name__} has no latent dynamics to plan with")

    def dynamics_summary(self, x: torch.Tensor, u: torch.Tensor) -> dict:
        """Learned dynamics along one episode's posterior means ``x (T+1, D)`` and actions
        ``u (T, du)``, for reports (e.g. the mean A, B, C of the NewtonianVAE). Default: none."""
        return {}

    def describe(self) -> str:
        """One line per part with its parameter count."""
        lines = [f"{type(self).__name__}:"]
        for name, child in self.named_children():
            lines.append(f"  {name:<12} {sum(p.numel() for p in child.parameters()):>9,d} params")
        return "\n".join(lines)
