"""Each test process, and each pytest-xdist worker, has a ROS_DOMAIN_ID of its own."""

import os
import pathlib
import subprocess
import sys

TEST = pathlib.Path(__file__).resolve().parent
SCRIPT = ('import sys; sys.path.insert(0, sys.argv[1]); from helpers import dds_env; '
          'dds_env.configure_environment(); import os; '
          'print(os.environ["ROS_DOMAIN_ID"], os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"])')


def _domain_of(**env) -> list:
    base = {k: v for k, v in os.environ.items()
            if k != 'PYTEST_XDIST_WORKER' and not k.startswith('PIAUG_TEST_DOMAIN_ID')}
    result = subprocess.run([sys.executable, '-c', SCRIPT, str(TEST)], env={**base, **env},
                            capture_output=True, text=True, timeout=60, check=True)
    return result.stdout.split()


def test_a_worker_claims_its_own_domain_instead_of_the_inherited_one():
    ours = os.environ['ROS_DOMAIN_ID']  # claimed, and locked, by this process
    # the session's domain is inherited by a child that is not a worker (a node, a tool)...
    assert _domain_of(PIAUG_TEST_DOMAIN_ID=ours) == [ours, 'LOCALHOST']
    # ...but an xdist worker, which inherits the controller's, takes a free one of its own
    domain, scope = _domain_of(PIAUG_TEST_DOMAIN_ID=ours, PYTEST_XDIST_WORKER='gw1')
    assert scope == 'LOCALHOST' and 1 <= int(domain) <= 100 and domain != ours
