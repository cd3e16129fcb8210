import os
import subprocess

import numpy as np
import pytest

SOURCE_DIR = os.environ.get("LWRCTL_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))


def reference(*args, stdin=None):
    """Runs the C++ reference program (reference.cpp) and returns its lines of hex floats as arrays."""
    exe = os.environ["LWRCTL_PY_REFERENCE"]
    out = subprocess.run([exe, *args], input=stdin, capture_output=True, text=True, check=True).stdout
    return [np.array([float.fromhex(t) for t in line.split()]) for line in out.splitlines()]


@pytest.fixture
def rng():
    return np.random.default_rng(21)
