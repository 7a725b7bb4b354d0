"""Rewrite build-machine paths (/opt/python/cpXY-cpXY/...) in the ROS wheels' CMake exports.

The PyPI ROS wheels were built in manylinux images; their exported CMake files name that
image's Python include dir and numpy include dir, which makes CMake's generate step fail
when aslam_msgs is built here.
"""

import pathlib
import re
import sys
import sysconfig

import numpy


def main(venv):
    """Patch every *.cmake file under the venv prefix in place; print how many changed."""
    py_include = sysconfig.get_paths()['include']
    np_include = numpy.get_include()
    pattern_np = re.compile(r'/opt/python/cp\d+-cp\d+/lib/python[\d.]+/site-packages/numpy/'
                            r'(?:_core|core)/include')
    pattern_py = re.compile(r'/opt/python/cp\d+-cp\d+/include/python[\d.]+')
    changed = 0
    for path in pathlib.Path(venv).rglob('*.cmake'):
        text = path.read_text(errors='surrogateescape')
        if '/opt/python/' not in text:
            continue
        new = pattern_py.sub(py_include, pattern_np.sub(np_include, text))
        if new != text:
            path.write_text(new, errors='surrogateescape')
            changed += 1
    print(f'[setup] fixed build-machine paths in {changed} CMake files')


if __name__ == '__main__':
    main(sys.argv[1])
