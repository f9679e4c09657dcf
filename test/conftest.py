"""Fixtures shared by the whole suite."""

from __future__ import annotations

import os
import random

import pytest

# Several engineers' test runs share this machine: a seeded `random` (pytest plugins reseed it)
# would hand them all the same domain.
_DOMAIN_RNG = random.SystemRandom()


@pytest.fixture
def ros_isolation() -> dict[str, str]:
    """Variables that keep a test's ROS 2 traffic to itself: overlay them on any environment.

    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a random ``ROS_DOMAIN_ID`` in 1..100 (one
    per test), so that concurrent test runs on one machine do not see each other's nodes.
    """
    return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'ROS_DOMAIN_ID': str(_DOMAIN_RNG.randint(1, 100))}


@pytest.fixture
def ros_env(ros_isolation: dict[str, str]) -> dict[str, str]:
    """``os.environ`` plus :func:`ros_isolation`, for subprocesses that talk over ROS 2."""
    env = {key: value for key, value in os.environ.items() if key != 'ROS_STATIC_PEERS'}
    env.update(ros_isolation)
    return env
