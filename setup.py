"""ament_python package setup for twolink_ros."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'twolink_ros'

# One console script per node: `ros2 run twolink_ros <name>`.
NODES = {
    'plant': 'twolink_ros.ros.plant_node:main',
    'trajectory': 'twolink_ros.ros.trajectory_node:main',
    'disturbance': 'twolink_ros.ros.disturbance_node:main',
    'controller': 'twolink_ros.ros.controller_node:main',
    'recorder': 'twolink_ros.ros.recorder_node:main',
    'player': 'twolink_ros.ros.player_node:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
        (f'share/{PACKAGE}/urdf', glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='twolink_ros maintainers',
    maintainer_email='twolink-ros@example.com',
    description='ABSMC trajectory tracking of a two-link arm as a ROS 2 node graph.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in NODES.items()]
        + ['twolink = twolink_ros.cli.main:main'],
    },
)
