"""Session-wide settings of the cross-package tests.

ROS isolation: every test run gets its own ROS_DOMAIN_ID (random in 1..100, or
EXO_TEST_ROS_DOMAIN_ID if set) and localhost-only discovery, set here before
any test imports rclpy, so this process and the nodes it starts stay off the
ROS graph of anything else on the machine.
"""
import os
import random

import pytest

_domain = os.environ.get('EXO_TEST_ROS_DOMAIN_ID')
DOMAIN_ID = int(_domain) if _domain else random.SystemRandom().randint(1, 100)

os.environ['ROS_DOMAIN_ID'] = str(DOMAIN_ID)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
for _var in ('ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY', 'ROS_DISCOVERY_SERVER'):
    os.environ.pop(_var, None)


def pytest_report_header(config):
    return (f"ROS: ROS_DOMAIN_ID={DOMAIN_ID} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST "
            f"RMW_IMPLEMENTATION={os.environ['RMW_IMPLEMENTATION']}")


@pytest.fixture(scope='session')
def ros_domain_id():
    return DOMAIN_ID
