"""Package parameter YAMLs and README tables are what scripts/gen_params.py makes of the code."""

import subprocess
import sys

from aslam_testing import ROOT


def test_generated_parameter_files_are_current():
    run = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'gen_params.py'), '--check'],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
