"""`pip install ./python` works: the package is installed with this interpreter's pip into a
temporary directory (no network: --no-build-isolation uses the installed setuptools; nothing
of the system's changes) from a copy of python/ (a build writes build/ and *.egg-info beside
its sources), and imported from there alone."""

import os
import shutil
import subprocess
import sys
import tempfile
import unittest

PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Install(unittest.TestCase):
    def test_pip_installs_a_package_that_imports(self):
        with tempfile.TemporaryDirectory() as scratch:
            source, target = os.path.join(scratch, "src"), os.path.join(scratch, "site")
            shutil.copytree(PACKAGE_DIR, source, ignore=shutil.ignore_patterns(
                "__pycache__", "build", "*.egg-info"))
            pip = subprocess.run(
                [sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
                 "--no-cache-dir", "--disable-pip-version-check", "--no-index", "--target",
                 target, source], capture_output=True, text=True, timeout=300, cwd=scratch)
            self.assertEqual(pip.returncode, 0, pip.stdout + pip.stderr)
            env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
            env["PYTHONPATH"] = target
            check = subprocess.run(
                [sys.executable, "-c",
                 "import grainsweep, os; print(os.path.dirname(grainsweep.__file__)); "
                 "print(grainsweep.__version__); print(grainsweep.Client.__name__)"],
                capture_output=True, text=True, timeout=60, env=env, cwd=scratch)
            self.assertEqual(check.returncode, 0, check.stderr)
            where, version, name = check.stdout.split()
            self.assertEqual(where, os.path.join(target, "grainsweep"))
            self.assertEqual((version, name), ("0.1.0", "Client"))
            self.assertFalse(os.path.exists(os.path.join(target, "tests")))


if __name__ == "__main__":
    unittest.main()
