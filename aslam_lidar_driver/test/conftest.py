"""Put this folder on sys.path for the tests' shared helper modules (fuzz_streams)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # fuzz_streams, emulators
