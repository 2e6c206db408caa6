"""Shared test configuration: hypothesis profiles.

``ci`` (the default) fits the CI budget; select ``thorough`` with
``pytest --hypothesis-profile=thorough -m "slow or not slow"`` for long sweeps.
"""

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci", max_examples=40, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)  # fmt: skip
settings.register_profile(
    "thorough", max_examples=2000, deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)  # fmt: skip
settings.register_profile("dev", max_examples=10, deadline=None)
settings.load_profile("ci")
