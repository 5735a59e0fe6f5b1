"""Frames that the exported policy and the Python API must refuse, each with its message."""

import numpy as np
import pytest

#: ``@BAD_FRAMES`` parametrizes a test with ``frame`` and the start of the ``message`` it gets.
BAD_FRAMES = pytest.mark.parametrize(
    "frame, message",
    [
        (np.full((64, 64, 3), 0.5, np.float32), "frame of dtype float32: expected uint8 RGB (H, W, 3)"),
        (np.full((64, 64, 3), 128.0), "frame of dtype float64: expected uint8 RGB (H, W, 3)"),
        (np.full((64, 64, 3), 128), "frame of dtype int64: expected uint8 RGB (H, W, 3)"),
        (np.zeros((64, 64, 4), np.uint8), "frame of shape (64, 64, 4): expected uint8 RGB (H, W, 3)"),
        (np.zeros((64, 64), np.uint8), "frame of shape (64, 64): expected uint8 RGB (H, W, 3)"),
        (np.zeros((0, 64, 3), np.uint8), "frame of shape (0, 64, 3): expected uint8 RGB (H, W, 3)"),
    ],
    ids=["float [0,1]", "float [0,255]", "int64", "RGBA", "grey", "empty"],
)
