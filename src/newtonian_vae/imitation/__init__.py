"""Imitation from demonstrations in a P-controllable latent space (paper, section 5.1, Table 1).

Data flows: demonstrations on disk -> ``demos`` (encoded into latent space) -> ``mdn`` (a
mixture of P-controllers: goals and segmentation) -> ``fsm`` (the goals' order and termination
conditions) -> ``policies`` -> ``rollout`` (closed loop from pixels, scored in the true state).
``lstm`` and ``gail`` are the paper's baselines; ``table`` composes Table 1.
"""
