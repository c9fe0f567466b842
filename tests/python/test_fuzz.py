"""A short, seeded run of every fuzz target (tests/python/fuzz_targets.py): each entry point that
takes arrays or files either works or raises a Python exception with a message, whatever it is
given. ``scripts/fuzz.py`` runs the long campaign."""

from __future__ import annotations

import pytest

hypothesis = pytest.importorskip("hypothesis", reason="the fuzz targets need Hypothesis: pip install hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

import fuzz_targets  # noqa: E402

EXAMPLES = 60


@pytest.mark.parametrize("name", sorted(fuzz_targets.TARGETS))
def test_fuzz_target(name):
    target = fuzz_targets.TARGETS[name]
    outcomes = []

    @settings(max_examples=EXAMPLES, derandomize=True, deadline=10_000, database=None,
              suppress_health_check=list(HealthCheck))
    @given(st.data())
    def run(data):
        outcomes.append(target(data))

    run()
    assert len(outcomes) >= EXAMPLES // 2  # the property held on every one of them (see rejected_properly)
