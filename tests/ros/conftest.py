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


@pytest.fixture(scope='session', autouse=True)
def _ros_environment_sourced():
    """Fail early, with the fix, when pytest was started without the ROS environment."""
    try:
        import rclpy  # noqa: F401
        import exo_msgs.msg  # noqa: F401
    except ImportError as e:
        pytest.fail(f'ROS environment not available ({e}): run the tests through '
                    f'`make test` or `scripts/run.sh pytest ...`', pytrace=False)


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
