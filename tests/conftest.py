"""Shared fixtures: the benchmark files (the authors' ECTSP instances, TSPLIB) ship in ``scenarios/data``."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from scenarios import datasets

# Hypothesis profiles. "ci" is the default profile with derandomize=True: each property test checks the same
# examples on every run (and uses no example database), so a CI run cannot fail by chance on a newly drawn
# example while a local run keeps exploring. It replaces Hypothesis's built-in "ci" profile (which also drops
# the deadline and the too_slow health check), so CI runs the settings a local run does. Loaded when
# HYPOTHESIS_PROFILE names a profile, else when CI is set (.ci/run exports CI=1; .ci/boundscheck inherits it).
settings.register_profile("ci", settings.get_profile("default"), derandomize=True)
if os.environ.get("HYPOTHESIS_PROFILE"):
    settings.load_profile(os.environ["HYPOTHESIS_PROFILE"])
elif "CI" in os.environ:
    settings.load_profile("ci")


@pytest.fixture
def benchmark_data() -> Path:
    """The bundled data folder: ``ectsp/instance_k/``, ``tsplib/NAME.tsp`` (see :mod:`scenarios.datasets`)."""
    return datasets.DATA
