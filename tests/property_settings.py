"""The settings every property test (hypothesis) runs with: derandomised, so that a run is
reproducible and CI never meets a new example; no example database in the checkout; no
deadline (CI machines are slow), and each test's ``max_examples`` on top."""

from __future__ import annotations

from hypothesis import HealthCheck, settings

PROPERTY_SETTINGS = settings(
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.function_scoped_fixture,
    ],
)
