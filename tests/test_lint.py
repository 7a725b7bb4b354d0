"""Lint the whole workspace with ruff (ament style: 99 columns, single quotes, pep257)."""

import shutil
import subprocess

from aslam_testing import ROOT


def test_ruff_clean():
    ruff = shutil.which('ruff')
    assert ruff, 'ruff not installed: run make setup'
    result = subprocess.run([ruff, 'check', '--no-cache', '.'], cwd=ROOT, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
