"""Fixtures of the ROS tests: the workspace paths and the environment that the
nodes of a test are started with."""
import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
WS = REPO / 'ros2_ws'
NODES = Path(__file__).resolve().parent / 'nodes'

sys.path.insert(0, str(Path(__file__).resolve().parent))
from processes import check_ros_environment  # noqa: E402


@pytest.fixture(scope='session', autouse=True)
def _ros_environment_sourced():
    check_ros_environment()


@pytest.fixture(scope='session')
def ws():
    return WS


@pytest.fixture
def node_env(ros_domain_id):
    """Environment for a node process: this run's domain, localhost discovery, Fast DDS."""
    env = os.environ.copy()
    env.update(ROS_DOMAIN_ID=str(ros_domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               RMW_IMPLEMENTATION='rmw_fastrtps_cpp',
               PYTHONUNBUFFERED='1')
    return env


@pytest.fixture
def node_script():
    def path(name):
        return str(NODES / name)
    return path
