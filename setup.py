"""ament_python package piaug_nav (ros2/examples layout)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'piaug_nav'

NODES = [
    'waypoint_publisher',
    'costmap_node',
    'map_node',
    'mppi_node',
    'bag_replay_node',
    'sim_node',
    'monitor_node',
    'recorder_node',
]

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['piaug_nav', 'piaug_nav.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        ('share/' + package_name + '/params', glob('params/*.yaml')),
        ('share/' + package_name + '/params/waypoints', glob('params/waypoints/*.yaml')),
        ('share/' + package_name + '/config', glob('config/*.xml') + glob('config/*.json')),
        ('share/' + package_name + '/models', glob('models/*.pt') + glob('models/*.md')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='piaug_nav developers',
    maintainer_email='piaug@example.com',
    description='PIAug navigation stack for an off-road ATV (ROS 2 Jazzy).',
    license='Apache-2.0',
    entry_points={
        # piaug_nav/ros/entry.py imports the node module inside a Ctrl-C guard
        'console_scripts': [f'{n} = piaug_nav.ros.entry:{n}' for n in NODES] + [
            'piaug = piaug_nav.tools.cli:main',
        ],
    },
)
