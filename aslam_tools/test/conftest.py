"""Undo pytest's importlib-mode shadowing of installed workspace packages.

With ``--import-mode=importlib`` pytest names this folder's modules ``aslam_tools.test.*`` and
imports their parents by path, which registers the *source folder* ``<repo>/aslam_tools`` (no
``__init__.py``) as a namespace package ``aslam_tools`` and hides the installed package
(``aslam_tools.core`` then fails to import). Replace any such namespace shadow of an aslam
package by the real package found on sys.path.
"""

import importlib
import sys


def _unshadow():
    for name, module in list(sys.modules.items()):
        if '.' in name or not name.startswith('aslam_'):
            continue
        if getattr(module, '__file__', None) is None and hasattr(module, '__path__'):
            del sys.modules[name]
            try:
                real = importlib.import_module(name)
            except ImportError:
                sys.modules[name] = module
                continue
            if getattr(real, '__file__', None) is None:
                sys.modules[name] = module


_unshadow()
