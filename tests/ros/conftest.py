"""Fixtures of the ROS tests: the workspace paths and the environment that the
nodes of a test are started with."""
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
WS = REPO / 'ros2_ws'
NODES = Path(__file__).resolve().parent / 'nodes'

sys.path.insert(0, str(Path(__file__).resolve().parent))
from processes import check_ros_environment, node_environment  # noqa: E402


@pytest.fixture(scope='session', autouse=True)
def _ros_environment_sourced():
    check_ros_environment()


@pytest.fixture(scope='session')
def ws():
    return WS


@pytest.fixture
def node_env(ros_domain_id):
    """Environment for a node process: this run's domain, localhost discovery, Fast DDS."""
    return node_environment(ros_domain_id)


@pytest.fixture
def node_script():
    def path(name):
        return str(NODES / name)
    return path
