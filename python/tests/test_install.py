"""`cmake --install` into a temporary prefix: `import lwrctl` works from there (outside the
build and source trees, without the build tree on PYTHONPATH)."""
import os
import re
import subprocess
import sys

import pytest


def test_import_from_installed_prefix(tmp_path):
    build = os.environ["LWRCTL_BUILD_DIR"]
    prefix = tmp_path / "prefix"
    subprocess.run(["cmake", "--install", build, "--prefix", str(prefix), "--component", "python"], check=True,
                   capture_output=True)
    site = prefix / "lib" / "python3" / "dist-packages"
    assert (site / "lwrctl" / "__init__.py").exists()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    code = ("import lwrctl, numpy as np; from lwrctl.controller import CaseII; "
            "m = lwrctl.model.Model(); print(lwrctl.__file__, lwrctl.__version__); "
            "c = CaseII(); c.configure(CaseII.Config()); q = CaseII.Config().null_space.q_d; c.start(q); "
            "print(c.step(q, np.zeros(7)).mode)")
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=str(tmp_path), capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[0].startswith(str(site))
    with open(os.path.join(os.environ["LWRCTL_SOURCE_DIR"], "CMakeLists.txt")) as f:
        version = re.search(r"project\(lwrctl VERSION ([0-9.]+)", f.read()).group(1)
    assert out[1] == version
    assert out[2] == "kTasks"
