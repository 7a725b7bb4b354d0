"""Make the installed aslam packages importable under pytest's importlib import mode.

Importing ``aslam_frontier.test.test_x`` by path registers the source folder
``<repo>/aslam_frontier`` (no ``__init__.py``) as a namespace package that hides the installed
one; drop such namespace entries so the next import finds the real package on sys.path.
"""

import sys

for _name in [n for n in sys.modules if n.startswith('aslam_') and '.' not in n]:
    if getattr(sys.modules[_name], '__file__', None) is None:
        del sys.modules[_name]
