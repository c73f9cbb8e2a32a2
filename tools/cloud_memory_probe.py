"""A node's memory under a stream of ordinary lidar sweeps, then (optionally) one 60 MB cloud.

Starts map_node or costmap_node (its params file; costmap_node with ``pose_source:=kiss``)
on this checkout, sends ``--sweeps`` velodyne-size clouds (57,000 points, 1.25 MB, uniform
in a 100 m cube: no scene, so every sweep brings new voxels to KISS-ICP's local map) about
every 0.1 s and prints the resident memory (all / private / shared, MB) every 150 sweeps;
with ``--big``, then one 60 MB cloud (``tools/bench_hostile.py``'s) and the memory each
second for 15 s.
For ``docs/results/hostile_bench.md``'s steady-state note. Example::

  python tools/cloud_memory_probe.py --node map_node --sweeps 300 --big

Every process runs on loopback (the Makefile's environment) on a claimed ROS_DOMAIN_ID.
"""

import argparse
import json
import pathlib
import sys

import numpy as np

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO / 'tools'), str(REPO)]

import bench_hostile as bh  # noqa: E402, I100

POINTS = 57_000  # a VLP-32 sweep of TartanDrive, about


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--node', choices=('map_node', 'costmap_node'), default='map_node')
    parser.add_argument('--sweeps', type=int, default=300)
    parser.add_argument('--big', action='store_true', help='then one 60 MB cloud')
    args = parser.parse_args()
    bh.claim_domain()
    rng = np.random.default_rng(1)
    logs = pathlib.Path('/tmp/bench_hostile')
    logs.mkdir(parents=True, exist_ok=True)
    extra = ['-p', 'pose_source:=kiss'] if args.node == 'costmap_node' else []
    proc = bh.start(REPO, args.node, ['--params-file', str(REPO / f'params/{args.node}.yaml')]
                    + extra, logs / f'{args.node}_probe.log')
    client = bh.Client()
    readings = {}
    try:
        pub = bh.cloud_publisher(client, args.node)
        readings['sweeps 0'] = bh.memory_mb(proc.pid)
        for k in range(args.sweeps):
            pub.publish(bh.random_cloud(POINTS, 50.0 + 0.1 * k, rng))
            client.spin_for(0.1)
            if (k + 1) % 150 == 0 or k + 1 == args.sweeps:
                readings[f'sweeps {k + 1}'] = bh.memory_mb(proc.pid)
        client.spin_for(3.0)
        readings['3 s after the sweeps'] = bh.memory_mb(proc.pid)
        if args.big:
            pub.publish(bh.big_cloud(100.0))
            for second in range(1, 16):
                client.spin_for(1.0)
                readings[f'{second} s after the 60 MB cloud'] = bh.memory_mb(proc.pid)
        alive = proc.poll() is None
    finally:
        client.close()
        bh.stop(proc)
    for what, r in readings.items():
        print(f'{what}: {r["rss"]:.0f} MB ({r["anon"]:.0f} private / {r["shmem"]:.0f} shared)')
    print(json.dumps({'node': args.node, 'sweeps': args.sweeps, 'alive': alive,
                      'readings': readings}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
