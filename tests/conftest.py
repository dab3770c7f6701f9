"""Shared fixtures: every test that takes ``robot`` runs on every bundled robot."""

import pytest

from amgen.model.description import bundled_robots, load_description


@pytest.fixture(params=bundled_robots())
def robot(request):
    return load_description(request.param)


@pytest.fixture
def paper():
    return load_description("paper")


def require(available: bool, what: str) -> None:
    """Skip a test whose tool or data is missing on a developer's machine; in CI (``CI=true``)
    fail instead: there a missing tool is a broken setup, never a passing check."""
    import os

    if available:
        return
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"{what} is missing in CI (.ci/run installs every tool the tests need)")
    pytest.skip(f"{what} is missing")
