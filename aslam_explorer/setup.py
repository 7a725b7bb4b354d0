"""Install aslam_explorer as an ament_python package (colcon build, ros2 run)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'aslam_explorer'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='aslam developers',
    maintainer_email='dev@aslam.invalid',
    description='The active-SLAM exploration loop (Explore action): goal, path, follow, home.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'explorer = aslam_explorer.node:main',
        ],
    },
)
