"""Frame -> action from an exported policy folder, with numpy and onnxruntime (or TorchScript) only.

``POLICY/encoder.onnx`` (or ``encoder.pt``) maps uint8 frames ``(N, H, W, 3)`` to the posterior
mean ``x (N, D)``, preprocessing included; ``POLICY/policy.json`` holds what the controller needs:
the latent axes and signs it acts on, the latent's half-range (the PID's units), the gains, ``dt``
and the action bounds. :class:`LatentPIDPolicy` is eq. (1) on those coordinates::

    policy = LatentPIDPolicy("POLICY", goal_frame=goal_image)
    action = policy(frame)          # in any Gymnasium loop: obs (64, 64, 3) uint8 -> action
    action, state = policy.predict(obs)   # the same, as a stable-baselines3 policy is called

A frame is what the run was trained on (:func:`as_frames`): uint8, RGB channel order, height x
width x channel ``(H, W, 3)``, values 0-255, e.g. ``np.asarray(PIL.Image.open(path).convert("RGB"))``;
OpenCV's BGR frames need ``frame[..., ::-1]``. A frame of another height or width is resized to the
run's ``image_size`` with area averaging (Pillow), as ``nvae import`` resizes recorded frames; any other
dtype (a float image in [0, 1] included) or channel count is refused in one line.

ONNX is the default and the only format loaded unless asked: onnxruntime reads an ONNX file as
data. A TorchScript encoder (``encoder.pt``, ``nvae export --format torchscript``) is code:
``torch.jit.load`` runs what the file holds, so load one (``allow_torchscript=True``) only from
a trusted source, e.g. a folder you exported yourself.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from ..control.pid import PID, PIDGains

FORMAT_VERSION = 1
#: ``policy.json``'s ``kind``: the folder was written by ``nvae export`` (which replaces only such folders).
POLICY_MARKER = "newtonian_vae.policy"
#: The encoder file of each format.
ENCODER_FILES = {"onnx": "encoder.onnx", "torchscript": "encoder.pt"}
#: What a frame must be, for the one-line refusals of :func:`as_frames` (``{s}``: the image size).
FRAME_CONTRACT = "uint8 RGB (H, W, 3) or a batch (N, H, W, 3), values 0-255, resized to ({s}, {s}, 3)"


def as_frames(frames: np.ndarray, image_size: int) -> tuple[np.ndarray, bool]:
    """``(frames (N, S, S, 3) uint8, single)`` for the encoder (``S = image_size``) from one frame
    ``(H, W, 3)`` (``single``: ``N = 1``) or a batch ``(N, H, W, 3)``, uint8 RGB.

    A frame of another ``H`` or ``W`` is resized to ``S x S`` by the importer's
    :func:`~newtonian_vae.data.importer.to_frame` (PIL's ``BOX`` filter: each output pixel the
    mean of the input pixels it covers), the preprocessing of ``nvae import``; a non-square frame
    is squashed, not cropped, as there, so crop it as the training frames were (``--crop``). Any
    dtype other than uint8 is refused, whatever its values (a float image in [0, 1] is
    ``(255 * image).round().astype(np.uint8)``), as is any shape but ``(..., H, W, 3)``: a
    ``ValueError`` of one line naming the expected shape."""
    frames = np.asarray(frames)
    contract = FRAME_CONTRACT.format(s=image_size)
    if frames.dtype != np.uint8:
        raise ValueError(
            f"frame of dtype {frames.dtype}: expected {contract}; a float image in [0, 1] converts with "
            "(255 * image).round().astype(np.uint8)"
        )
    if frames.ndim not in (3, 4) or frames.shape[-1] != 3 or 0 in frames.shape[-3:-1]:
        raise ValueError(f"frame of shape {frames.shape}: expected {contract}")
    single = frames.ndim == 3
    if single:
        frames = frames[None]
    if frames.shape[1:3] != (image_size, image_size):
        from PIL import Image

        from ..data.importer import to_frame

        frames = np.stack([to_frame(Image.fromarray(f), image_size) for f in frames])
    return np.ascontiguousarray(frames), single


class Encoder:
    """The exported posterior mean, on one thread by default. A TorchScript encoder runs code from
    its file when loaded: it is refused unless ``allow_torchscript`` (a policy from a trusted source)."""

    def __init__(self, policy_dir: str | Path, threads: int = 1, allow_torchscript: bool = False):
        policy_dir = Path(policy_dir)
        meta = json.loads((policy_dir / "policy.json").read_text())
        self.format = meta.get("format")
        self.image_size = int(meta["image_size"])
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
            with warnings.catch_warnings():  # torch 2.13 deprecates TorchScript; it still loads
                warnings.filterwarnings("ignore", r"`torch\.jit\.load` is deprecated", DeprecationWarning)
                self._module = torch.jit.load(str(policy_dir / "encoder.pt"))
            self._torch = torch

    def __call__(self, frames: np.ndarray) -> np.ndarray:
        """Posterior means ``(N, D)`` float32 of frames ``(N, H, W, 3)``, or ``x (D,)`` of one frame
        ``(H, W, 3)``; uint8 RGB, resized when not ``image_size`` square (:func:`as_frames`)."""
        frames, single = as_frames(frames, self.image_size)
        if self.format == "onnx":
            x = self._session.run(None, {self._input: frames})[0]
        else:
            with self._torch.no_grad():
                x = self._module(self._torch.from_numpy(np.require(frames, requirements=["W"]))).numpy()
        return x[0] if single else x


class LatentPIDPolicy:
    """PID in the latent from a goal image (or goal latent): ``obs -> action``. ``allow_torchscript``:
    see :class:`Encoder` (only for a policy from a trusted source).

    The PID's memory (its error sum and last error) carries from one call to the next, one memory
    per environment of a batch; :meth:`reset` (or a new goal) clears it. :meth:`predict` is the
    same controller called as a stable-baselines3 policy is, so code written for one (a loop over
    a ``VecEnv``, ``stable_baselines3.common.evaluation.evaluate_policy``) runs it unchanged."""

    def __init__(
        self,
        policy_dir: str | Path,
        goal_frame: np.ndarray | None = None,
        goal_latent: np.ndarray | None = None,
        gains: PIDGains | None = None,
        threads: int = 1,
        allow_torchscript: bool = False,
    ):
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
        self.pid = PID(
            g,
            self.meta["dt"],
            np.asarray(self.meta["action_low"]),
            np.asarray(self.meta["action_high"]),
            self.meta.get("anti_windup", True),
            scale,
        )
        self.x_goal = None
        self._state = None
        if goal_frame is not None or goal_latent is not None:
            self.set_goal(goal_frame, goal_latent)

    def encode(self, frame: np.ndarray) -> np.ndarray:
        """``x (D,)`` float64 of one frame ``(H, W, 3)`` uint8 RGB (:func:`as_frames`)."""
        x = self.encoder(frame)
        if x.ndim != 1:
            raise ValueError(f"frame of shape {np.shape(frame)}: expected one uint8 RGB frame (H, W, 3)")
        return x.astype(np.float64)

    def set_goal(self, goal_frame: np.ndarray | None = None, goal_latent: np.ndarray | None = None) -> None:
        """The goal of every environment, from a goal frame or a latent ``(D,)``; clears the PID's memory."""
        self.x_goal = self.encode(goal_frame) if goal_latent is None else np.asarray(goal_latent, float)
        self.reset()

    def reset(self) -> None:
        """Clear the PID's memory: the next call starts an episode."""
        self.pid.reset()
        self._state = None

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        """The action ``(du,)`` for one frame ``(H, W, 3)`` (or ``(N, du)`` for a batch ``(N, H, W, 3)``)."""
        return self.predict(frame)[0]

    def predict(
        self,
        obs: np.ndarray,
        state: tuple[np.ndarray, np.ndarray] | None = None,
        episode_start: np.ndarray | bool | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """stable-baselines3's ``predict``: ``(action, state)`` for ``obs``, one frame ``(H, W, 3)``
        (action ``(du,)``) or a ``VecEnv``'s batch ``(N, H, W, 3)`` (actions ``(N, du)``), uint8 RGB.

        ``state`` is the PID's memory, ``(error sum (N, d), last error (N, d))`` on the ``d``
        controlled axes, NaN in the rows of environments yet to act; a state returned by an earlier
        call continues from it. ``None`` continues from the policy's own memory (that of the last
        call, which is also what a loop that drops the returned state gets), or starts afresh when
        the last call had another number of environments. ``episode_start`` (a bool, or ``(N,)``
        bools as a ``VecEnv`` loop passes its ``dones``) clears the memory of the environments
        whose episode starts with this frame. ``deterministic`` is accepted for compatibility: the
        policy has no noise to sample."""
        if self.x_goal is None:
            raise ValueError("set a goal first (set_goal with a goal frame or latent)")
        x = self.encoder(obs).astype(np.float64)
        single = x.ndim == 1
        x = x[None] if single else x
        n, d = len(x), len(self.axes)
        if state is None:
            state = self._state if self._state is not None and self._state[0].shape[0] == n else None
        if state is None:
            integral, last = np.full((n, d), np.nan), np.full((n, d), np.nan)
        else:
            integral, last = (np.array(s, dtype=float) for s in state)
            if integral.shape != (n, d) or last.shape != (n, d):
                raise ValueError(f"state of shapes {integral.shape}, {last.shape}: expected two ({n}, {d}) arrays")
        if episode_start is not None:
            starts = np.broadcast_to(np.asarray(episode_start, bool).reshape(-1), (n,))
            integral[starts] = last[starts] = np.nan
        goal = self.signs * self.x_goal[self.axes]
        actions = []
        for i in range(n):  # the PID of environment i, with its memory
            fresh = np.isnan(last[i]).any()
            self.pid.integral, self.pid.prev_error = (None, None) if fresh else (integral[i].copy(), last[i].copy())
            actions.append(self.pid(self.signs * x[i, self.axes], goal))
            integral[i], last[i] = self.pid.integral, self.pid.prev_error
        self._state = (integral, last)
        actions = np.stack(actions)
        return (actions[0] if single else actions), (integral.copy(), last.copy())
