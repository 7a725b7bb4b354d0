"""Undo pytest's importlib-mode shadowing of the installed aslam_bringup package.

With ``--import-mode=importlib`` pytest names this folder's modules ``aslam_bringup.test.*`` and
registers the source folder ``<repo>/aslam_bringup`` (no ``__init__.py``) as a namespace
package, which hides the installed package. Put the real one back before the tests import it.
"""

import importlib
import sys

shadow = sys.modules.get('aslam_bringup')
if shadow is not None and getattr(shadow, '__file__', None) is None:
    del sys.modules['aslam_bringup']
    try:
        importlib.import_module('aslam_bringup')
    except ImportError:
        sys.modules['aslam_bringup'] = shadow
