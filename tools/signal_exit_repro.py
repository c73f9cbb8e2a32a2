"""Try to reproduce mppi_node not exiting after a stop signal (CI of 3748755, SIGHUP).

Starts mppi_node (KBM, ``test/params/mppi_test.yaml``) with the fuzz tests' valid feed
(``test/fuzz_env.py``) ``--tries`` times; in each, once it drives, waits a random 0-300 ms
and sends the signal to its process group, then waits ``--wait`` s for it to exit. A node
still running is reported with its threads' stacks (py-spy) and the last of its log, and
the script stops there. ``--code-root DIR`` runs the node from another checkout's
``piaug_nav`` (e.g. ``git worktree add /tmp/old 3748755``). Example::

  python tools/signal_exit_repro.py --signal SIGHUP --tries 150 --code-root /tmp/old

Every process runs on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the shipped
profile, set here when absent) and on one ROS_DOMAIN_ID claimed for the script.
"""

import argparse
import os
import pathlib
import random
import signal
import subprocess
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / 'test')]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = ['SIGINT', 'SIGTERM', 'SIGHUP', 'SIGQUIT', 'SIGUSR1', 'SIGUSR2']
    parser.add_argument('--signal', default='SIGHUP', choices=names)
    parser.add_argument('--tries', type=int, default=40)
    parser.add_argument('--wait', type=float, default=15.0, help='s for the node to exit')
    parser.add_argument('--code-root', default='', help="another checkout's root")
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE',
                          str(REPO / 'config/fastdds_loopback.xml'))
    if args.code_root:  # inherited by the node process
        os.environ['PYTHONPATH'] = os.pathsep.join(
            p for p in (str(pathlib.Path(args.code_root).resolve()),
                        os.environ.get('PYTHONPATH')) if p)
    from piaug_nav.tools.supervisor import claim_domain_id
    os.environ.setdefault('ROS_DOMAIN_ID', str(claim_domain_id()))
    from fuzz_env import MppiEnv
    import ros_harness
    rng, sig = random.Random(args.seed), getattr(signal, args.signal)
    codes = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.tries):
            log_dir = pathlib.Path(tmp) / f'try{k}'
            log_dir.mkdir()
            with MppiEnv(log_dir) as env:
                env.wait_ok()
                env.client.spin_until(
                    lambda: env.cmds and env.cmds[-1].twist.linear.x > 0, 20)
                env.client.spin_for(rng.random() * 0.3)
                os.killpg(env.node.popen.pid, sig)
                try:
                    codes.append(env.node.popen.wait(args.wait))
                except subprocess.TimeoutExpired:
                    print(f'try {k}: still running {args.wait:g} s after {args.signal}')
                    print(ros_harness.stacks(env.node.popen.pid))
                    print(env.node.output()[-3000:])
                    return 1
            print(f'try {k}: exit code {codes[-1]}', flush=True)
    print(f'{args.signal}: {len(codes)} of {args.tries} tries exited '
          f'(codes {sorted(set(codes))}), none still running after {args.wait:g} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
