"""Hypothesis profiles for the property-based tests: "default" (each target's own bounded number
of examples, set with :func:`examples`) and "long" (``NVAE_FUZZ=long``: 2000 examples a target,
a nightly-style run). tests/conftest.py loads the one ``NVAE_FUZZ`` names."""

import os

from hypothesis import settings

settings.register_profile("default", deadline=None)
settings.register_profile("long", max_examples=2000, deadline=None)
PROFILE = os.environ.get("NVAE_FUZZ", "default")


def examples(n: int):
    """A target's settings: ``n`` examples in the default profile, the loaded profile's count otherwise."""
    if PROFILE == "default":
        return settings(max_examples=n)
    return lambda test: test
