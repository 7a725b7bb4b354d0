"""Install aslam_base_lora as an ament_python package (colcon build, ros2 run)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'aslam_base_lora'


def share(folder, pattern='*'):
    """Return a data_files entry installing folder/pattern under share/<package>/folder."""
    return ('share/' + package_name + '/' + folder,
            [f for f in glob(folder + '/' + pattern) if not f.endswith('~')])


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        share('launch'),
        share('config'),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='aslam developers',
    maintainer_email='dev@aslam.invalid',
    description='Authenticated LoRa serial link to a mecanum base: paths down, odometry up.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'base_driver = aslam_base_lora.base_driver_node:main',
        ],
    },
)
