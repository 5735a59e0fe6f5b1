"""The NewtonianVAE (paper, section 4).

Position ``x_t ~ q(x_t | I_t)`` is inferred by the encoder, velocity is a finite difference
``v_t = (x_t - x_{t-1}) / dt``, and the transition prior is

    p(x_{t+1} | x_t, u_t; v_t) = N(x_t + dt * v_{t+1}, sigma^2)
    v_{t+1} = v_t + dt * (A x_t + B v_t + C u_t)                           (eq. nvae_trans)

with ``[A, log(-B), log C] = diag(f(x_t, v_t, u_t))``, ``f`` an MLP with two hidden layers
of 16 ReLU units. The ELBO (eq. nvae_elbo) reconstructs the *next* frame from a sample of
the transition prior and adds ``KL(q(x_{t+1} | I_{t+1}) || p(x_{t+1} | x_t, u_t; v_t))``;
as in Appendix B it is extended to 2-step-ahead prediction.
"""

from __future__ import annotations

import torch

from ..configs import NewtonianConfig
from .base import Batch
from .codec import PixelCodec, batch_health, gaussian_kl
from .transition import FixedTransition, FullTransition, Transition, diagonal


class NewtonianVAE(PixelCodec):
    def __init__(self, action_dim: int, config: NewtonianConfig | None = None, image_size: int = 64):
        self.config = config or NewtonianConfig()
        super().__init__(action_dim, self.config, image_size)
        if self.config.transition == "diagonal":
            c_init = self.config.action_gain_init / self.config.dt**2
            c_min = self.config.action_gain_min / self.config.dt**2
            warmup = self.config.transition_warmup > 0
            self.transition = Transition(
                action_dim, self.config.transition_hidden, c_init, c_min, constant_start=warmup
            )
        elif self.config.transition == "fixed":
            gain = self.config.action_gain_init if self.config.action_gain_init > 0 else self.config.dt**2
            self.transition = FixedTransition(action_dim, gain / self.config.dt**2)
        else:  # the same initial action scale as the diagonal model (a fair contrast)
            c_init = self.config.action_gain_init / self.config.dt**2 if self.config.action_gain_init > 0 else 1.0
            self.transition = FullTransition(
                action_dim, self.config.transition_hidden, c_init, constant_start=self.config.transition_warmup > 0
            )

    def predict(self, x_prev: torch.Tensor, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """Prior mean of ``x_{t+1}`` from ``x_{t-1}, x_t, u_t`` (``v_t`` by finite difference)."""
        dt = self.config.dt
        return self.transition(x, (x - x_prev) / dt, u, dt)[0]

    def imagine(self, x_prev: torch.Tensor, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        out, v = [], (x - x_prev) / self.config.dt
        for k in range(actions.shape[1]):
            x, v = self.transition(x, v, actions[:, k], self.config.dt)
            out.append(x)
        return torch.stack(out, 1)

    @property
    def signed_axes(self) -> bool:
        """The diagonal and fixed transitions' ``C > 0``; the Full model's ``C`` may have any sign."""
        return self.config.transition in ("diagonal", "fixed")

    @property
    def known_dt(self) -> float:
        return self.config.dt

    def hold_transition(self, epoch: int) -> None:
        """Hold ``f`` (A, B, C) fixed during the ``transition_warmup`` epochs: its parameters get no
        gradient, so Adam leaves them and their state untouched."""
        if self.config.transition_warmup > 0:
            for p in self.transition.parameters():
                p.requires_grad_(epoch >= self.config.transition_warmup)

    @torch.no_grad()
    def reflect_axis(self, axis: int, optimizer: torch.optim.Optimizer | None = None) -> None:
        """Mirror latent axis ``axis`` (``x_i -> -x_i``): the encoder's output, the decoder's and the
        transition's inputs (``x_i`` and ``v_i``) change sign, so reconstructions and ``A``, ``B``,
        ``C`` stay the same while the action's effect on the axis changes direction. Adam's first
        moments of those weights change sign too, so training goes on as if the run had learned
        the mirrored axis. Only for the diagonal and fixed transitions, whose ``C > 0`` fixes the
        direction (the fixed one has no inputs to mirror)."""
        if self.config.transition == "full":
            raise ValueError("only the diagonal and fixed NewtonianVAE have an action direction to repair")
        d = self.latent_dim
        slices = list(self.latent_weights(axis))
        if self.config.transition == "diagonal":
            first = self.transition.f[0]
            slices += [(first.weight, (slice(None), axis)), (first.weight, (slice(None), d + axis))]
        for param, index in slices:
            param[index] *= -1
            state = optimizer.state.get(param, {}) if optimizer is not None else {}
            if "exp_avg" in state:
                state["exp_avg"][index] *= -1

    @torch.no_grad()
    def dynamics_summary(self, x: torch.Tensor, u: torch.Tensor) -> dict:
        v = (x[1:] - x[:-1]) / self.config.dt
        a, b, c = self.transition.matrices(x[1:-1], v[:-1], u[1:])
        out = {k: diagonal(m).mean(0).tolist() for k, m in (("A", a), ("B", b), ("C", c))}
        if self.config.transition == "full":
            out["C_full"] = c.mean(0).tolist()
        return out

    def loss(self, batch: Batch, kl_weight: float) -> tuple[torch.Tensor, dict[str, float]]:
        """Negative ``horizon``-step ELBO per predicted frame, for windows ``(B, L)`` with ``L >= 2 + horizon``.

        For each ``t >= 1`` the prior predicts ``x_{t+1}`` from ``(x_{t-1}, x_t, u_t)``; with
        horizon 2 it predicts ``x_{t+2}`` from ``(x_t, x^_{t+1}, u_{t+1})`` where ``x^_{t+1}``
        is the sample of the first prediction, and so on for longer horizons.
        """
        c = self.config
        u = batch.actions
        length = batch.frames.shape[1]
        if length < 2 + c.horizon:
            raise ValueError(f"windows need at least {2 + c.horizon} frames, got {length}")
        mean, std, images = self.encode_windows(batch.frames)
        x = mean + std * torch.randn_like(mean)
        sp = torch.full_like(mean[:, 0], c.transition_std)

        recon, kl = [], []
        x_cur = x[:, 1 : length - c.horizon]
        v = (x[:, 1 : length - c.horizon] - x[:, : length - 1 - c.horizon]) / c.dt
        for k in range(c.horizon):
            t_next = slice(2 + k, length - (c.horizon - 1) + k)  # indices of x_{t+1+k}
            u_k = u[:, 1 + k : length - c.horizon + k]
            last = (x_cur, v, u_k)  # the inputs of this prediction, for the logged A, B, C
            mp, _ = self.transition(x_cur, v, u_k, c.dt)
            x_hat = mp + sp[:, None] * torch.randn_like(mp)
            recon.append(self.log_likelihood(x_hat.flatten(0, 1), images[:, t_next].flatten(0, 1)))
            kl.append(gaussian_kl(mean[:, t_next], std[:, t_next], mp, sp[:, None]).flatten())
            v, x_cur = (x_hat - x_cur) / c.dt, x_hat

        recon_t, kl_t = torch.stack(recon).mean(), torch.stack(kl).mean()
        loss = -recon_t + kl_weight * kl_t
        prior_kl = gaussian_kl(mean, std, torch.zeros_like(mean), torch.ones_like(std)).mean()
        if c.standard_normal_kl > 0:
            loss = loss + c.standard_normal_kl * prior_kl
        with torch.no_grad():
            # A, B, C of the last prediction from the first window position, with its own action u_{t+horizon}.
            a, b, cc = (diagonal(m) for m in self.transition.matrices(*(z[:, 0] for z in last)))
        metrics = {
            "loss": loss.item(),
            "recon": recon_t.item(),
            "kl": kl_t.item(),
            "kl_weight": kl_weight,
            "prior_kl": prior_kl.item(),
            "posterior_std": std.mean().item(),
            **batch_health(mean),
            **{f"A_{i}": v.item() for i, v in enumerate(a.mean(0))},
            **{f"B_{i}": v.item() for i, v in enumerate(b.mean(0))},
            **{f"C_{i}": v.item() for i, v in enumerate(cc.mean(0))},
        }
        return loss, metrics
