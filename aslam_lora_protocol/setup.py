"""Install aslam_lora_protocol as an ament_python package (colcon build)."""

from setuptools import find_packages, setup

package_name = 'aslam_lora_protocol'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/docs', ['docs/lora_protocol.md']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='aslam developers',
    maintainer_email='dev@aslam.invalid',
    description='LoRa base link protocol: frames, session, messages, path chunks, airtime.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={'console_scripts': []},
)
