"""Frame -> action from an exported policy folder, with numpy and onnxruntime (or TorchScript) only.

``POLICY/encoder.onnx`` (or ``encoder.pt``) maps uint8 frames ``(N, H, W, 3)`` to the posterior
mean ``x (N, D)``, preprocessing included; ``POLICY/policy.json`` holds what the controller needs:
the latent axes and signs it acts on, the latent's half-range (the PID's units), the gains, ``dt``
and the action bounds. :class:`LatentPIDPolicy` is eq. (1) on those coordinates::

    policy = LatentPIDPolicy("POLICY", goal_frame=goal_image)
    action = policy(frame)          # in any Gymnasium loop: obs (64, 64, 3) uint8 -> action

ONNX is the default and the only format loaded unless asked: onnxruntime reads an ONNX file as
data. A TorchScript encoder (``encoder.pt``, ``nvae export --format torchscript``) is code:
``torch.jit.load`` runs what the file holds, so load one (``allow_torchscript=True``) only from
a trusted source, e.g. a folder you exported yourself.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..control.pid import PID, PIDGains

FORMAT_VERSION = 1
#: ``policy.json``'s ``kind``: the folder was written by ``nvae export`` (which replaces only such folders).
POLICY_MARKER = "newtonian_vae.policy"
#: The encoder file of each format.
ENCODER_FILES = {"onnx": "encoder.onnx", "torchscript": "encoder.pt"}


class Encoder:
    """The exported posterior mean, on one thread by default. A TorchScript encoder runs code from
    its file when loaded: it is refused unless ``allow_torchscript`` (a policy from a trusted source)."""

    def __init__(self, policy_dir: str | Path, threads: int = 1, allow_torchscript: bool = False):
        policy_dir = Path(policy_dir)
        meta = json.loads((policy_dir / "policy.json").read_text())
        self.format = meta.get("format")
        if self.format not in ENCODER_FILES:
            raise ValueError(
                f"{policy_dir}/policy.json: format {self.format!r}, this runtime reads onnx or torchscript"
            )
        if self.format == "torchscript" and not allow_torchscript:
            raise ValueError(
                f"{policy_dir}: a TorchScript encoder runs code from its file when loaded; pass allow_torchscript=True "
                "only for a policy from a trusted source (or export it as ONNX)"
            )
        if self.format == "onnx":
            import onnxruntime as ort

            options = ort.SessionOptions()
            options.intra_op_num_threads = options.inter_op_num_threads = threads
            options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
            self._session = ort.InferenceSession(
                str(policy_dir / "encoder.onnx"), options, providers=["CPUExecutionProvider"]
            )
            self._input = self._session.get_inputs()[0].name
        else:
            import torch

            torch.set_num_threads(threads)
            self._module = torch.jit.load(str(policy_dir / "encoder.pt"))
            self._torch = torch

    def __call__(self, frames: np.ndarray) -> np.ndarray:
        """Posterior means ``(N, D)`` of uint8 frames ``(N, H, W, 3)``."""
        frames = np.ascontiguousarray(frames, dtype=np.uint8)
        if self.format == "onnx":
            return self._session.run(None, {self._input: frames})[0]
        with self._torch.no_grad():
            return self._module(self._torch.from_numpy(frames)).numpy()


class LatentPIDPolicy:
    """PID in the latent from a goal image (or goal latent): ``obs -> action``. ``allow_torchscript``:
    see :class:`Encoder` (only for a policy from a trusted source)."""

    def __init__(self, policy_dir: str | Path, goal_frame: np.ndarray | None = None,
                 goal_latent: np.ndarray | None = None, gains: PIDGains | None = None, threads: int = 1,
                 allow_torchscript: bool = False):  # fmt: skip
        policy_dir = Path(policy_dir)
        self.meta = json.loads((policy_dir / "policy.json").read_text())
        if self.meta.get("version") != FORMAT_VERSION:
            version = self.meta.get("version")
            raise ValueError(f"{policy_dir}/policy.json: version {version}, this runtime reads {FORMAT_VERSION}")
        self.encoder = Encoder(policy_dir, threads, allow_torchscript)
        self.axes = np.asarray(self.meta["axes"])
        self.signs = np.asarray(self.meta["signs"], float)
        g = gains or PIDGains(**self.meta["gains"])
        scale = np.asarray(self.meta["latent_half_range"], float)[self.axes]
        self.pid = PID(g, self.meta["dt"], np.asarray(self.meta["action_low"]), np.asarray(self.meta["action_high"]),
                       self.meta.get("anti_windup", True), scale)  # fmt: skip
        self.x_goal = None
        if goal_frame is not None or goal_latent is not None:
            self.set_goal(goal_frame, goal_latent)

    def encode(self, frame: np.ndarray) -> np.ndarray:
        return self.encoder(np.asarray(frame)[None])[0].astype(np.float64)

    def set_goal(self, goal_frame: np.ndarray | None = None, goal_latent: np.ndarray | None = None) -> None:
        self.x_goal = self.encode(goal_frame) if goal_latent is None else np.asarray(goal_latent, float)
        self.pid.reset()

    def reset(self) -> None:
        self.pid.reset()

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        if self.x_goal is None:
            raise ValueError("set a goal first (set_goal with a goal frame or latent)")
        x = self.encode(frame)
        return self.pid(self.signs * x[self.axes], self.signs * self.x_goal[self.axes])
