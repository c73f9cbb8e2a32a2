"""The loopback-only DDS environment of every test process and its children (no ROS import).

Every DDS participant that a test creates, in this process or in a child, runs with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, the loopback-only Fast DDS profile shipped in
config/ and a ROS_DOMAIN_ID that no other test session on this machine holds. conftest.py
sets it for every test, also for the core tests that run where ROS is not installed.
"""

import os
import pathlib
import sys

from piaug_nav.tools.supervisor import claim_domain_id  # one lock-file scheme for all

REPO = pathlib.Path(__file__).resolve().parents[2]


def configure_environment() -> None:
    """Set the loopback-only DDS environment that this process and its children inherit."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(REPO / 'config' / 'fastdds_loopback.xml')
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    # a domain of its own for each pytest-xdist worker (they inherit the controller's)
    key = 'PIAUG_TEST_DOMAIN_ID' + ('_' + os.environ.get('PYTEST_XDIST_WORKER', '')).rstrip('_')
    if key not in os.environ:
        os.environ[key] = str(claim_domain_id())
    os.environ['ROS_DOMAIN_ID'] = os.environ[key]
    os.environ['PYTHONUNBUFFERED'] = '1'
    os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
