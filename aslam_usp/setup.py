"""Install aslam_usp as an ament_python package (colcon build)."""

from setuptools import find_packages, setup

package_name = 'aslam_usp'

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
    description='SICK LD-OEM 1000 USP protocol: codec, services, profiles, angles, limits.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={'console_scripts': []},
)
