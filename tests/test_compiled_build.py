"""How the compiled cores get built (models/compiled.py): in parallel with progress lines when a
process waits for them, by one detached builder when it does not, and never half-written.

A stand-in compiler (a shell script that sleeps, then writes its output file) keeps these tests
fast; the real cores are built by the tests that use them.
"""
from __future__ import annotations

import os
import stat
import sys
import time
from pathlib import Path

import pytest

from stridelab.models import compiled
from stridelab.models.compiled import CompiledCore


def _fake_compiler(tmp_path: Path, seconds: float, fail: bool = False) -> Path:
    script = tmp_path / "fake-cxx"
    body = "exit 3" if fail else 'out=""; while [ $# -gt 0 ]; do [ "$1" = "-o" ] && out="$2"; shift; done; echo x > "$out"'
    script.write_text(f"#!/bin/sh\nsleep {seconds}\n{'echo broken >&2; ' if fail else ''}{body}\n")
    script.chmod(script.stat().st_mode | stat.S_IEXEC)
    return script


@pytest.fixture
def cores(tmp_path, monkeypatch):
    """Two cores of their own (the real ones stay out of it) in a cache of their own."""
    monkeypatch.setenv("STRIDELAB_NATIVE_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(compiled, "_REGISTRY", {})
    monkeypatch.setattr(compiled, "CORE_MODULES", ())
    made = []
    for name in ("_core_a", "_core_b"):
        src = tmp_path / f"{name}.cpp"
        src.write_text(f"// {name}\n")
        made.append(CompiledCore(name, "stridelab.tests_only", src, [], what=f"core {name[-1]}", fallback="-"))
    return made


def test_waiting_builds_run_in_parallel_with_progress_and_a_done_line(cores, tmp_path, monkeypatch):
    monkeypatch.setenv("CXX", str(_fake_compiler(tmp_path, 1.5)))
    monkeypatch.setattr(compiled, "PROGRESS_EVERY_S", 0.4)
    lines = []
    t0 = time.monotonic()
    results = compiled.build_missing(jobs=2, say=lines.append)
    wall = time.monotonic() - t0
    assert results == {c.module_name: (True, "") for c in cores}
    assert all(c.target().is_file() for c in cores)
    assert wall < 2.8, wall                               # two 1.5 s builds side by side, not 3 s in a row
    progress = [line for line in lines if line.startswith("building core")]
    assert len(progress) >= 2 and "core a (" in progress[-1] and "core b (" in progress[-1]
    assert any(line.startswith("built core a in") for line in lines)
    assert lines[-1].startswith("compiled cores done in") and "2 of 2 ready" in lines[-1]
    assert compiled.missing_cores() == []
    assert not list((tmp_path / "cache").glob("*.tmp"))


def test_a_failing_compiler_leaves_no_file_and_says_why(cores, tmp_path, monkeypatch):
    monkeypatch.setenv("CXX", str(_fake_compiler(tmp_path, 0.1, fail=True)))
    lines = []
    results = compiled.build_missing(jobs=2, say=lines.append)
    assert all(not ok and "exit 3" in why and "broken" in why for ok, why in results.values())
    assert not any(c.target().exists() for c in cores)
    assert not list((tmp_path / "cache").glob("*.tmp"))
    assert any("failed" in line for line in lines)


def test_without_waiting_a_missing_core_starts_one_background_builder(cores, tmp_path, monkeypatch, capsys):
    """The asking run gets None (its Python path) at once; one detached builder is started for
    all missing cores, and a second core asking meanwhile starts no second builder."""
    monkeypatch.setenv("STRIDELAB_NATIVE_BUILD", "background")
    monkeypatch.setattr(compiled, "_announced", False)
    started = []

    class FakePopen:
        def __init__(self, cmd, **kwargs):
            started.append((cmd, kwargs))
            self.pid = os.getpid()          # alive: builder_running() sees it
    monkeypatch.setattr(compiled.subprocess, "Popen", FakePopen)
    t0 = time.monotonic()
    assert cores[0].load() is None and cores[1].load() is None
    assert time.monotonic() - t0 < 1.0
    assert len(started) == 1
    cmd, kwargs = started[0]
    assert cmd[:3] == [sys.executable, "-m", "stridelab.models.compiled"] and kwargs["start_new_session"]
    assert "background" in cores[0].why_unavailable()
    err = capsys.readouterr().err
    assert err.count("building them in the background") == 1 and "build.log" in err


def test_an_unknown_build_mode_is_refused_by_name(cores, monkeypatch, caplog):
    monkeypatch.setenv("STRIDELAB_NATIVE_BUILD", "later")
    assert cores[0].load() is None
    assert "STRIDELAB_NATIVE_BUILD='later'" in cores[0].why_unavailable()


def test_the_real_cores_are_all_registered():
    names = {c.module_name for c in compiled.all_cores()}
    assert {"stridelab.wbc._wbc_core", "stridelab.mpc._mpc_core", "stridelab.envs._servo_core"} <= names


def test_stridelab_build_compiles_what_is_missing_and_then_says_all_are_built(cores, tmp_path, monkeypatch, capsys):
    from stridelab.cli import main

    monkeypatch.setenv("CXX", str(_fake_compiler(tmp_path, 0.1)))
    assert main(["build"]) == 0
    err = capsys.readouterr().err
    assert "built core a" in err and "built core b" in err and "compiled cores done" in err
    assert all(c.target().exists() for c in cores)
    assert main(["build"]) == 0
    assert "every compiled core is built" in capsys.readouterr().err


def test_stridelab_build_says_when_a_core_does_not_build(cores, tmp_path, monkeypatch, capsys):
    from stridelab.cli import main

    monkeypatch.setenv("CXX", str(_fake_compiler(tmp_path, 0.0, fail=True)))
    assert main(["build"]) == 1
    err = capsys.readouterr().err
    assert "core a failed" in err and "a core did not build" in err
