r"""Run one of the package's launch files with the real ``launch`` and ``launch_ros`` code.

The development machines have no launch system (no wheels; ROS_ENV.md), so the tests run
the launch files against stand-ins. This script is the manual check against the real thing:
the sources of ros2/launch and ros2/launch_ros (a checkout or a snapshot of each) on
sys.path, their pure-Python dependencies (osrf_pycommon, lark: ``pip install --target``),
and the colcon install of this repository sourced, so that ``get_package_share_directory``
and the installed executables are what ``ros2 launch`` uses. ``composition_interfaces``
(composable nodes only; no wheel) is replaced by an empty stand-in. After ``--seconds`` the
script sends SIGINT to its process group, as Ctrl-C would (run it as a job of its own).
Example (results: ``docs/results/launch_real_2026-12-24.md``)::

  colcon build --base-paths . piaug_msgs --install-base /tmp/colcon/install
  pip install --target /tmp/launch_deps osrf-pycommon lark
  source /tmp/colcon/install/setup.bash
  python tools/launch_real.py sim.launch.py model_path:=models/kbm.pt \
      --launch-src /tmp/launch/launch --launch-ros-src /tmp/launch_ros/launch_ros \
      --deps /tmp/launch_deps --seconds 60

Every process runs on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the shipped
profile, set here when absent).
"""

import argparse
import os
import pathlib
import signal
import sys
import threading
import types

REPO = pathlib.Path(__file__).resolve().parent.parent


def _stand_in_composition_interfaces() -> None:
    package = types.ModuleType('composition_interfaces')
    srv = types.ModuleType('composition_interfaces.srv')
    for name in ('LoadNode', 'UnloadNode', 'ListNodes'):
        setattr(srv, name, type(name, (), {'Request': type('Request', (), {})}))
    package.srv = srv
    sys.modules.update({'composition_interfaces': package, 'composition_interfaces.srv': srv})


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('launch_file', help='a file in the share launch/, e.g. sim.launch.py')
    parser.add_argument('arguments', nargs='*', help='launch arguments name:=value')
    parser.add_argument('--launch-src', required=True, type=pathlib.Path,
                        help="ros2/launch's launch/ folder (holding the launch package)")
    parser.add_argument('--launch-ros-src', required=True, type=pathlib.Path,
                        help="ros2/launch_ros's launch_ros/ folder")
    parser.add_argument('--deps', required=True, type=pathlib.Path,
                        help='folder with osrf_pycommon and lark')
    parser.add_argument('--seconds', type=float, default=60.0, help='then SIGINT')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE',
                          str(REPO / 'config' / 'fastdds_loopback.xml'))
    sys.path[:0] = [str(args.launch_src), str(args.launch_ros_src), str(args.deps)]
    _stand_in_composition_interfaces()
    import launch
    from launch.actions import IncludeLaunchDescription
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    from ament_index_python.packages import get_package_share_directory
    share = pathlib.Path(get_package_share_directory('piaug_nav'))
    pairs = [tuple(a.split(':=', 1)) for a in args.arguments]
    if any(len(p) != 2 for p in pairs):
        parser.error('launch arguments are name:=value')
    service = launch.LaunchService(argv=args.arguments)
    service.include_launch_description(launch.LaunchDescription([IncludeLaunchDescription(
        PythonLaunchDescriptionSource(str(share / 'launch' / args.launch_file)),
        launch_arguments=pairs)]))
    # to the process group, as Ctrl-C in a terminal: launch then leaves the SIGINT to the
    # nodes and sends SIGTERM only to those still running 5 s later
    timer = threading.Timer(args.seconds, os.killpg, (os.getpgid(0), signal.SIGINT))
    timer.daemon = True  # a graph that ends by itself ends the script at once
    timer.start()
    return service.run()


if __name__ == '__main__':
    sys.exit(main())
