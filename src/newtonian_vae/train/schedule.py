"""KL annealing (Appendix B): weight ``low`` until ``start``, then linear to ``high`` by ``end``."""

from __future__ import annotations


def kl_weight(epoch: float, start: float, end: float, low: float = 0.001, high: float = 1.0) -> float:
    if epoch <= start:
        return low
    if epoch >= end:
        return high
    return low + (high - low) * (epoch - start) / (end - start)
