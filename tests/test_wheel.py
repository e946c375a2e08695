"""What a plain ``pip install .`` gives: the wheel built from the checkout, installed into a fresh
venv, imports every module of the package and runs ``tbz-drake run`` from a directory outside
the checkout. The venv reuses the test environment's installed dependencies (drake, numpy, ...)
as a plain path, not as a site directory, so the checkout's editable install is not seen."""

import os
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest
from conftest import copy_of_the_project

ROOT = Path(__file__).resolve().parents[1]
PROBE = """
import importlib, pkgutil, sys
import tbz_drake
assert "{root}" not in tbz_drake.__file__, tbz_drake.__file__
names = sorted(m.name for m in pkgutil.walk_packages(tbz_drake.__path__, "tbz_drake."))
bad = []
for name in names:
    try:
        importlib.import_module(name)
    except Exception as error:
        bad.append(f"{{name}}: {{error!r}}")
import tbz_drake_models
print(len(names), tbz_drake.__file__)
print("\\n".join(bad))
sys.exit(1 if bad else 0)
"""


@pytest.mark.slow  # builds the wheel and a venv, and runs the default scenario (about 30 s)
def test_a_plain_install_of_the_wheel_imports_every_module_and_runs(tmp_path):
    source = copy_of_the_project(tmp_path / "source")  # no build/ left from another build
    wheels = tmp_path / "wheels"
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                            str(wheels), str(source)], capture_output=True, text=True,
                           timeout=600, check=False)
    assert built.returncode == 0, built.stderr[-2000:]
    wheel = next(wheels.glob("tbz_drake-*.whl"))
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    installed = subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "-q",
                                str(wheel)], capture_output=True, text=True, timeout=600,
                               check=False)
    assert installed.returncode == 0, installed.stderr[-2000:]
    # The dependencies, from this environment: a path, so its .pth files (the editable
    # install of the checkout among them) are not read.
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig."
                                "get_paths()['purelib'])"], capture_output=True, text=True,
                               check=True).stdout.strip())
    (site / "test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    probe = subprocess.run([str(python), "-c", PROBE.format(root=ROOT)], capture_output=True,
                           text=True, cwd=outside, env=env, timeout=600, check=False)
    assert probe.returncode == 0, probe.stdout[-3000:] + probe.stderr[-3000:]
    count, where = probe.stdout.split("\n")[0].split(" ", 1)
    assert int(count) >= 80 and Path(where).is_relative_to(site), probe.stdout
    run = subprocess.run([str(env_dir / "bin" / "tbz-drake"), "run", "--no-replay",
                          "--no-figures", "--out", str(outside / "out")], capture_output=True,
                         text=True, cwd=outside, env=env, timeout=600, check=False)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert (outside / "out" / "results.json").is_file()
    assert "converged                  yes" in run.stdout
