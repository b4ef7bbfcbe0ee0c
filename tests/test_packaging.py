"""Packaging can't silently break: build a wheel, install it in a fresh venv, import everything.

The venv sees this machine's installed dependencies (--system-site-packages) so the test installs
only stridelab itself; it then checks that the imported code and the shipped model files come
from the wheel, not from this source tree.
"""
import subprocess
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_wheel_installs_and_every_subpackage_imports(tmp_path):
    packages = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    # every top-level folder with an __init__.py is listed
    folders = {p.parent.name for p in REPO.glob("*/__init__.py")} - {"tests", "benchmarks"}
    mapping = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    assert folders == set(mapping.values())
    assert set(packages) == set(mapping)

    wheel_dir = tmp_path / "wheel"
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation",
                    "-w", str(wheel_dir), "-q"], check=True, timeout=600)
    wheel = next(wheel_dir.glob("stridelab-*.whl"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True, timeout=300)
    py = venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "-q", str(wheel)], check=True, timeout=600)
    code = (
        "import importlib, stridelab\n"
        f"for name in {packages!r}:\n"
        "    mod = importlib.import_module(name)\n"
        f"    assert '{venv}' in mod.__file__, (name, mod.__file__)\n"
        "from stridelab.models import load_robot, list_robots\n"
        "for name, variant in list_robots():\n"
        "    r = load_robot(name, variant)\n"
        f"    assert '{venv}' in str(r.spec.mjcf_path), r.spec.mjcf_path\n"
        "from stridelab.wbc import native\n"     # the compiled core's source ships with the wheel
        f"assert native.SOURCE.is_file() and '{venv}' in str(native.SOURCE), native.SOURCE\n"
        "assert all(h.is_file() for h in native.HEADERS), native.HEADERS\n"
        "from stridelab.mpc import native as mpc_native\n"
        f"assert mpc_native.SOURCE.is_file() and '{venv}' in str(mpc_native.SOURCE), mpc_native.SOURCE\n"
        "from stridelab.envs import servo_batch\n"
        f"assert servo_batch.SOURCE.is_file() and '{venv}' in str(servo_batch.SOURCE), servo_batch.SOURCE\n"
        "print('ok', len(list_robots()))\n"
    )
    out = subprocess.run([str(py), "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")
    cli = subprocess.run([str(venv / "bin" / "stridelab"), "robots", "--json"], capture_output=True, text=True,
                         cwd=tmp_path, timeout=300)
    assert cli.returncode == 0, cli.stderr
