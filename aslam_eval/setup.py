"""Install aslam_eval as an ament_python package (colcon build, ros2 run)."""

from setuptools import find_packages, setup

package_name = 'aslam_eval'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='aslam developers',
    maintainer_email='dev@aslam.invalid',
    description='Headless lockstep explorations, generated buildings, oracle tours and sweeps.',
    license='Apache-2.0',
    extras_require={'test': ['pytest'], 'ray': ['ray']},
    entry_points={
        'console_scripts': [
            'explore_batch = aslam_eval.explore_batch:main',
            'make_world = aslam_eval.make_world:main',
            'oracle_tour = aslam_eval.oracle_tour:main',
            'sweep = aslam_eval.sweep:main',
        ],
    },
)
