from glob import glob

from setuptools import find_packages, setup

package_name = 'uav_priority_planner'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/rviz', glob('rviz/*.rviz')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='uav-priority-planner maintainers',
    maintainer_email='maintainers@uav-priority-planner.org',
    description='Priority-aware LoS mission planning for an emergency-response UAV.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'uav-planner = uav_priority_planner.cli:console_main',
            'map_server = uav_priority_planner.ros.map_server:main',
            'user_registry = uav_priority_planner.ros.user_registry:main',
            'planner = uav_priority_planner.ros.planner:main',
            'mavlink_bridge = uav_priority_planner.ros.mavlink_bridge:main',
            'bringup = uav_priority_planner.ros.bringup:main',
        ],
    },
)
