"""Install aslam_tools as an ament_python package (colcon build, ros2 run)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'aslam_tools'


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
        share('docs'),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='aslam developers',
    maintainer_email='dev@aslam.invalid',
    description='MCAP bag record/play, Foxglove bridge, map saver and run reports for aslam.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'record = aslam_tools.record:main',
            'play = aslam_tools.play:main',
            'foxglove_bridge = aslam_tools.foxglove_bridge:main',
            'report = aslam_tools.report:main',
            'map_saver = aslam_tools.map_saver:main',
            'reindex = aslam_tools.reindex:main',
        ],
    },
)
