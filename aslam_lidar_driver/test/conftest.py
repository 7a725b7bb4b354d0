"""Make this package's tests import the installed packages, not pytest's stand-ins.

With --import-mode=importlib pytest registers the folder above test/ (a plain directory
named like the package) as a namespace module before importing a test file, which hides the
real aslam_lidar_driver. Dropping the stand-in lets the normal import find the package.
"""

import importlib
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # fuzz_streams, emulators

for _name in ('aslam_lidar_driver', 'aslam_sim'):
    if _name in sys.modules and getattr(sys.modules[_name], '__file__', None) is None:
        del sys.modules[_name]
    importlib.import_module(_name)
