"""Shared fixtures. The default disk's map is computed once per test session."""

from __future__ import annotations

import os

import pytest

# ROS hygiene for any test that starts rclpy (set before anything imports it).
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


@pytest.fixture(scope="session")
def default_model():
    from disk_flutter_ros.solver.diskfile import load_disk

    return load_disk()


@pytest.fixture(scope="session")
def default_map(default_model):
    from disk_flutter_ros.solver.analysis import compute_map

    return compute_map(default_model)


@pytest.fixture(scope="session")
def system(default_model):
    """The default disk's assembled system (matrices of the Ritz model)."""
    from disk_flutter_ros.solver.system import assemble

    return assemble(default_model)


@pytest.fixture(scope="session")
def zone(default_map):
    """The default disk's lowest flutter zone."""
    return min(default_map.flutter_zones, key=lambda z: z.start_rpm)
