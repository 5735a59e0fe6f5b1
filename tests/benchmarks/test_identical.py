"""The refactor check (benchmarks/identical.py): its digest sees every bit of a tensor and no clock."""

import hashlib
import importlib.util
from pathlib import Path

import torch

_spec = importlib.util.spec_from_file_location("identical", Path(__file__).parents[2] / "benchmarks" / "identical.py")
ident = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ident)


def _hash(value) -> str:
    h = hashlib.sha256()
    ident._feed(h, value)
    return h.hexdigest()


def test_the_digest_sees_one_ulp_a_dtype_and_a_shape_but_not_the_clock():
    w = torch.linspace(-1, 1, 12)
    base = _hash({"w": w, "rows": [{"loss": 1.5, "seconds": 3.0}]})
    assert _hash({"w": w.clone(), "rows": [{"loss": 1.5, "seconds": 9.0}]}) == base
    assert _hash({"w": torch.nextafter(w, w + 1), "rows": [{"loss": 1.5, "seconds": 3.0}]}) != base
    assert _hash({"w": w.double(), "rows": [{"loss": 1.5, "seconds": 3.0}]}) != base
    assert _hash({"w": w.reshape(3, 4), "rows": [{"loss": 1.5, "seconds": 3.0}]}) != base
    assert _hash({"w": w, "rows": [{"loss": 1.25, "seconds": 3.0}]}) != base
    assert _hash({"w": torch.tensor(2.0)}) != _hash({"w": torch.tensor(3.0)})  # 0-d tensors too
