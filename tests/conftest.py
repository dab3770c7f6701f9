"""Shared fixtures: every test that takes ``robot`` runs on every bundled robot."""

import pytest

from amgen.description import bundled_robots, load_description


@pytest.fixture(params=bundled_robots())
def robot(request):
    return load_description(request.param)


@pytest.fixture
def paper():
    return load_description("paper")
