"""Episodes on disk: one ``.npz`` file per data set.

Alignment: ``frames[n, t]`` is ``I_t`` and ``actions[n, t]`` is ``u_t``; the camera sees
``I_{t+1}`` after ``u_t`` was applied for ``dt`` seconds. So an episode of ``T`` steps has
``T + 1`` frames and states and ``T`` actions.

Fields (see the README for the full table):

=============  ======================  ========
field          shape                   dtype
=============  ======================  ========
frames         (N, T+1, H, W, 3)       uint8
actions        (N, T, du)              float32
states         (N, T+1, ds)            float64
dt             ()                      float64
env            ()                      str
seed           ()                      int64
version        ()                      int64
demonstration  (N,)                    bool
env_revision   ()                      int64
=============  ======================  ========

``env_revision`` is the simulator's :attr:`~newtonian_vae.envs.base.Env.revision` the frames were rendered with; files
written before it was recorded, and recorded (imported) data, have none.
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..io import atomic_path

FORMAT_VERSION = 1

_FIELDS = {
    "frames": (np.uint8, 5),
    "actions": (np.float32, 3),
    "states": (np.float64, 3),
    "dt": (np.floating, 0),
    "env": (np.str_, 0),
    "seed": (np.integer, 0),
    "version": (np.integer, 0),
    "demonstration": (np.bool_, 1),
}


@dataclass
class Episodes:
    frames: np.ndarray
    actions: np.ndarray
    states: np.ndarray
    dt: float
    env: str
    seed: int
    demonstration: np.ndarray | None = None
    version: int = FORMAT_VERSION
    env_revision: int | None = None

    def __post_init__(self):
        if self.demonstration is None:
            self.demonstration = np.zeros(len(self.frames), dtype=bool)

    @property
    def num_episodes(self) -> int:
        return self.frames.shape[0]

    @property
    def num_steps(self) -> int:
        return self.actions.shape[1]

    @property
    def action_dim(self) -> int:
        return self.actions.shape[2]

    @property
    def image_size(self) -> int:
        return self.frames.shape[2]

    def subset(self, index) -> Episodes:
        return Episodes(
            self.frames[index],
            self.actions[index],
            self.states[index],
            self.dt,
            self.env,
            self.seed,
            self.demonstration[index],
            self.version,
            self.env_revision,
        )

    def save(self, path: str | os.PathLike) -> None:
        """Write atomically: an existing file is replaced only once the new one is complete."""
        validate(self, str(path))
        extra = {} if self.env_revision is None else {"env_revision": np.int64(self.env_revision)}
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez(
                tmp,
                **extra,
                frames=self.frames,
                actions=self.actions,
                states=self.states,
                dt=np.float64(self.dt),
                env=np.str_(self.env),
                seed=np.int64(self.seed),
                version=np.int64(self.version),
                demonstration=self.demonstration,
            )


def validate(ep: Episodes, source: str) -> None:
    """Raise :class:`UserError` naming ``source`` and the field if anything is inconsistent."""
    for name, (dtype, ndim) in _FIELDS.items():
        value = np.asarray(getattr(ep, name))
        if value.ndim != ndim:
            raise UserError(f"{source}: field '{name}' should have {ndim} dimensions, has shape {value.shape}")
        if not np.issubdtype(value.dtype, dtype):
            raise UserError(f"{source}: field '{name}' should be {np.dtype(dtype).name}, is {value.dtype}")
    n, t1 = ep.frames.shape[:2]
    if ep.frames.shape[2:] != (ep.frames.shape[2], ep.frames.shape[2], 3) or ep.frames.shape[2] < 16:
        raise UserError(f"{source}: field 'frames' should be (N, T+1, H, H, 3), has shape {ep.frames.shape}")
    if n == 0 or t1 < 2:
        raise UserError(f"{source}: field 'frames' holds no usable episode (shape {ep.frames.shape})")
    if ep.actions.shape[:2] != (n, t1 - 1):
        raise UserError(
            f"{source}: field 'actions' should be ({n}, {t1 - 1}, du) to match frames {ep.frames.shape[:2]}, "
            f"has shape {ep.actions.shape}"
        )
    if ep.states.shape[:2] != (n, t1):
        raise UserError(
            f"{source}: field 'states' should be ({n}, {t1}, ds) to match frames, has shape {ep.states.shape}"
        )
    if np.asarray(ep.demonstration).shape != (n,):
        raise UserError(f"{source}: field 'demonstration' should have shape ({n},)")
    for name in ("actions", "states"):
        if not np.isfinite(getattr(ep, name)).all():
            raise UserError(f"{source}: field '{name}' has non-finite values")
    if not (np.isfinite(ep.dt) and ep.dt > 0):
        raise UserError(f"{source}: field 'dt' should be a positive number, is {ep.dt}")
    if int(ep.version) != FORMAT_VERSION:
        raise UserError(f"{source}: field 'version' is {int(ep.version)}; this release reads version {FORMAT_VERSION}")
    if ep.env_revision is not None:
        r = np.asarray(ep.env_revision)
        if r.ndim != 0 or not np.issubdtype(r.dtype, np.integer) or int(r) < 1:
            raise UserError(f"{source}: field 'env_revision' should be a positive integer, is {ep.env_revision!r}")


def _mapped(path: Path, name: str) -> np.ndarray | None:
    """Member ``name.npy`` of an uncompressed ``.npz`` as a read-only memory map (``None`` when the
    member is compressed): ``np.savez`` stores members contiguously, so the array's bytes sit at a
    fixed offset in the file."""
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(f"{name}.npy")
    if info.compress_type != zipfile.ZIP_STORED:
        return None
    with open(path, "rb") as f:
        f.seek(info.header_offset)
        local = f.read(30)
        if local[:4] != b"PK\x03\x04":
            return None
        name_len, extra_len = int.from_bytes(local[26:28], "little"), int.from_bytes(local[28:30], "little")
        start = info.header_offset + 30 + name_len + extra_len
        f.seek(start)
        version = np.lib.format.read_magic(f)
        read_header = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
        if version not in read_header:
            return None
        shape, fortran, dtype = read_header[version](f)
        offset = f.tell()
    if fortran or dtype.hasobject:
        return None
    # copy-on-write: writable for torch.from_numpy, and nothing is ever written back to the file
    return np.memmap(path, dtype=dtype, mode="c", offset=offset, shape=shape)


def load(path: str | os.PathLike, mmap: bool = False) -> Episodes:
    """Read and validate a data set; never modifies the file. With ``mmap``, the frames are a
    read-only memory map of the file (data sets larger than memory; training reads them in place)."""
    path = Path(path)
    if path.is_dir():
        path = path / "episodes.npz"
    if not path.exists():
        raise UserError(f"{path}: no such data file")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in _FIELDS if k not in z.files]
            if missing:
                raise UserError(f"{path}: missing field '{missing[0]}'")
            raw = {k: z[k] for k in _FIELDS if not (mmap and k == "frames")}
            revision = z["env_revision"] if "env_revision" in z.files else None
        if mmap:
            mapped = _mapped(path, "frames")
            if mapped is None:
                with np.load(path, allow_pickle=False) as z:
                    mapped = z["frames"]
            raw["frames"] = mapped
    except UserError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        # numpy's own message for a non-archive suggests unsafe loading; it is not an episodes file.
        kind = "not a numpy .npz archive" if isinstance(e, ValueError) else type(e).__name__
        raise UserError(f"{path}: not an episodes file ({kind})") from None
    ep = Episodes(
        frames=raw["frames"],
        actions=raw["actions"],
        states=raw["states"],
        dt=raw["dt"][()],
        env=raw["env"][()],
        seed=raw["seed"][()],
        demonstration=raw["demonstration"],
        version=raw["version"][()],
        env_revision=None if revision is None else revision[()],
    )
    validate(ep, str(path))
    ep.dt, ep.env, ep.seed, ep.version = float(ep.dt), str(ep.env), int(ep.seed), int(ep.version)
    if ep.env_revision is not None:
        ep.env_revision = int(ep.env_revision)
    return ep
