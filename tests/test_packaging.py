"""Packaging can't silently break: build a wheel, install it in a fresh venv, import everything.

The venv installs only stridelab itself and borrows its dependencies from the environment that
runs the tests: a .pth file in the new venv adds that environment's site-packages after the
venv's own. (--system-site-packages would give the base interpreter's packages instead, which
inside a virtualenv are not the ones installed.) The test then checks that the imported code
and the shipped model files come from the wheel, not from this source tree.
"""
import site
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
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=300)
    py = venv / "bin" / "python"
    venv_site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                                    capture_output=True, text=True, check=True).stdout.strip())
    ours = [d for d in [*site.getsitepackages(), site.getusersitepackages()] if Path(d).is_dir()]
    # addsitedir (not a bare path line) so the .pth files there run too: the cmeel wheels
    # (Pinocchio, Eigen) put their packages on sys.path through one
    (venv_site / "zz_test_environment.pth").write_text(
        "import site; " + "; ".join(f"site.addsitedir({d!r})" for d in ours) + "\n")
    # the venv has no pip of its own (--without-pip is faster); this environment's pip installs into it
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q", str(wheel)],
                   check=True, timeout=600)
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


def test_ci_runs_the_readmes_test_command_verbatim_in_a_fresh_virtualenv():
    readme = (REPO / "README.md").read_text()
    command = 'pip install -e ".[test]" && python -m pytest -q'
    assert command in readme
    lines = [ln.strip() for ln in (REPO / ".ci" / "run").read_text().splitlines()
             if ln.strip() and not ln.strip().startswith("#")]
    assert lines[-1] == command
    venv_line = next(i for i, ln in enumerate(lines) if ln.startswith("python3 -m venv "))
    activate = next(i for i, ln in enumerate(lines) if ln.startswith("source ") and "activate" in ln)
    assert venv_line < activate < len(lines) - 1
    assert "mktemp" in " ".join(lines[:venv_line])       # outside the repo, new each run
