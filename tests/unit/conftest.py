"""Shared fixtures of the unit tests."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest


@pytest.fixture(scope="session")
def direct_arrays() -> Callable[[Any], Any]:
    """``direct_arrays(scenario)``: the direct runner's ``simulate(scenario)`` (no log), run once per
    pytest process for each distinct scenario (by value) and shared by the tests that run the same one.
    Its arrays are read-only: a test that changed them in place would change them for the others."""
    from ft_bringup.direct_runner import simulate

    cache: dict[Any, Any] = {}  # a Scenario is a frozen dataclass: hashable, equal by value

    def run(scenario: Any) -> Any:
        if scenario not in cache:
            arrays = simulate(scenario)
            for value in vars(arrays).values():
                if isinstance(value, np.ndarray):
                    value.flags.writeable = False
            cache[scenario] = arrays
        return cache[scenario]

    return run
