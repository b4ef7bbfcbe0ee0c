"""The README is a user guide whose every command works.

Each command line in a README code block (fenced or indented) that starts with `stridelab `,
`pip install` or `python -m pytest` (parts joined with `&&` count one by one) is either run here,
shortened by an explicit rule in RULES below, or, for the set-up commands, checked to be present
verbatim. A README command without a rule fails the test and says to add one, so the README
cannot drift away from what the program does. The README's wording and links are checked too.
"""
from __future__ import annotations

import csv
import json
import os
import random
import re
import shlex
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))

SETUP_COMMANDS = [
    "pip install -U pip && pip install -e . && stridelab walk --robot littledog --gait trot --seconds 10 "
    "--video littledog_trot.mp4",
    'pip install -e ".[test]" && python -m pytest -q',
]
# Set-up parts that are not rerun here: the package is already installed (this test imports it),
# and the test suite is not run from inside itself (CI runs it: .ci/run).
NOT_RERUN = {"pip install -U pip", "pip install -e .", 'pip install -e ".[test]"', "python -m pytest -q"}
COMMAND_STARTS = ("stridelab ", "pip install", "python -m pytest")
TIMEOUT_S = 240


# ---------------------------------------------------------------------------------------------
# reading the README


OUTPUT_FENCES = {"text", "output", "json", "toml"}     # fenced blocks that show output or files, not commands


def code_lines(text: str) -> list[str]:
    """Lines inside code blocks: fenced (``` or ~~~) or indented by four spaces / a tab. Fenced
    blocks tagged as output (```text, ...) are left out: a program's output may start with its
    own name ("stridelab train: writing to ...") without being a command."""
    out, fence, indented_ok, showing_output = [], None, True, False
    for line in text.splitlines():
        stripped = line.strip()
        if fence is not None:
            if stripped.startswith(fence):
                fence = None
            elif not showing_output:
                out.append(stripped)
            continue
        if stripped.startswith(("```", "~~~")):
            fence = stripped[:3]
            showing_output = stripped[3:].strip().lower() in OUTPUT_FENCES
            continue
        if line.startswith(("    ", "\t")) and indented_ok and stripped:
            out.append(stripped)      # an indented block: starts after a blank line
            continue
        indented_ok = not stripped
    return out


def readme_commands(text: str) -> list[str]:
    cmds = []
    for line in code_lines(text):
        for part in line.split("&&"):
            part = part.strip()
            if part.startswith(COMMAND_STARTS):
                cmds.append(part)
    return cmds


# ---------------------------------------------------------------------------------------------
# how each README command is shortened and what it must print


@dataclass
class Rule:
    flags: set[str]                                          # flags this rule knows how to run
    rewrite: dict[str, str] = field(default_factory=dict)     # flag -> shortened value (set or added)
    check: Callable[[list[str], subprocess.CompletedProcess, Path], None] | None = None


def flag(argv: list[str], name: str, default: str | None = None) -> str | None:
    return argv[argv.index(name) + 1] if name in argv else default


def stdout_json(proc: subprocess.CompletedProcess) -> dict:
    start = proc.stdout.find("{")
    assert start >= 0, f"no JSON on stdout:\n{proc.stdout}\n{proc.stderr[-2000:]}"
    return json.loads(proc.stdout[start:])


def expect_rc(proc, rc=0):
    assert proc.returncode == rc, (f"{' '.join(proc.args[2:])} exited {proc.returncode}, not {rc}\n"
                                   f"stdout:\n{proc.stdout[-3000:]}\nstderr:\n{proc.stderr[-3000:]}")


def check_walk(argv, proc, cwd):
    expect_rc(proc)
    assert re.search(r"^\s*fell\s+false\s*$", proc.stdout, re.M), proc.stdout
    assert re.search(r"^\s*distance_m\s+[\d.]+ m\s*$", proc.stdout, re.M), proc.stdout
    for name in ("--video", "--plot", "--json"):
        if name in argv:
            assert (cwd / flag(argv, name)).stat().st_size > 0, f"{name} wrote nothing"


def check_train(argv, proc, cwd):
    expect_rc(proc)
    summary = stdout_json(proc)
    out = cwd / flag(argv, "--out")
    assert summary["env_steps"] >= int(flag(argv, "--steps"))
    for name in ("checkpoint.pt", "resume.pt", "scalars.csv"):
        assert (out / name).is_file(), f"train wrote no {name} in {out}"


def check_eval(argv, proc, cwd):
    # A briefly trained policy may fall: eval then exits 1 and says why in its JSON. Either way
    # the exit code and the JSON must agree and the metrics must be there.
    result = stdout_json(proc)
    assert proc.returncode in (0, 1), proc.stderr[-3000:]
    assert result["exit_code"] == proc.returncode
    assert (proc.returncode == 1) == (result["exit_reason"] is not None)
    for key in ("fall_rate", "return_mean", "velocity_rmse", "fell"):
        assert key in result


def check_export(argv, proc, cwd):
    expect_rc(proc)
    ckpt = cwd / flag(argv, "--checkpoint")
    out = cwd / flag(argv, "--out", str((ckpt if ckpt.is_dir() else ckpt.parent) / "policy.pt2"))
    assert out.is_file() and out.stat().st_size > 0, f"export wrote no {out}"
    assert "exported" in proc.stdout


def check_robots(argv, proc, cwd):
    expect_rc(proc)
    for name in ("littledog", "jidog4", "jidog8", "t1", "t1_manip", "retracted", "rested"):
        assert re.search(rf"\b{name}\b", proc.stdout), f"{name} missing:\n{proc.stdout}"


def check_show(argv, proc, cwd):
    expect_rc(proc)
    png = cwd / flag(argv, "--out")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{png} is not a PNG"


def check_study(argv, proc, cwd):
    expect_rc(proc)
    action, target = argv[1], argv[2]
    if action == "run":
        out = cwd / flag(argv, "--out")
        with open(out / "results.csv") as f:
            rows = list(csv.DictReader(f))
        assert rows and all(r["error"] == "" for r in rows), [r["error"] for r in rows if r["error"]]
        summary = json.loads((out / "summary.json").read_text())
        assert summary["cells"] and summary["paired_differences"]
    else:
        page = (cwd / target / "report.html").read_text()
        assert "<table>" in page and "data:image/png;base64," in page


def check_deploy(argv, proc, cwd):
    expect_rc(proc)
    summary = stdout_json(proc)
    assert summary["safety_trips"] == [], summary["safety_trips"]
    assert summary["fell"] is False
    assert summary["mode"] == "damping"


# Shortened runs: the whole file has to stay around a minute and a half on a 2-core machine.
RULES: dict[str, Rule] = {
    "walk": Rule({"--robot", "--variant", "--gait", "--vx", "--vy", "--yaw-rate", "--seconds",
                  "--terrain", "--video", "--plot", "--json"},
                 rewrite={"--seconds": "3"},           # 2 s settle + 1 s scored
                 check=check_walk),
    "train": Rule({"--robot", "--variant", "--mode", "--algo", "--steps", "--envs", "--out", "--seed"},
                  rewrite={"--steps": "200"},
                  check=check_train),
    "eval": Rule({"--checkpoint", "--episodes", "--seconds", "--seed", "--json"},
                 rewrite={"--episodes": "1", "--seconds": "3"},
                 check=check_eval),
    "export": Rule({"--checkpoint", "--out"}, check=check_export),
    "robots": Rule({"--json"}, check=check_robots),
    "study": Rule({"--out", "--workers", "--resume"}, check=check_study),
    "show": Rule({"--robot", "--variant", "--terrain", "--out", "--width", "--height"}, check=check_show),
    # bridge + deploy run together (see test_readme_command); the bridge must outlast the deploy
    # (started a few seconds after it), both on a DDS domain of their own
    "bridge": Rule({"--robot", "--variant", "--transport", "--domain", "--seconds"},
                   rewrite={"--seconds": "14"}),
    "deploy": Rule({"--config", "--transport", "--domain", "--vx", "--vy", "--yaw-rate", "--seconds",
                    "--sim", "--json"},
                   rewrite={"--seconds": "4"},         # the 1 s prepare ramp, then 3 s of trot
                   check=check_deploy),
}
BOOLEAN_FLAGS = {"--json": {"robots"}, "--sim": {"deploy"}}


def parse(cmd: str) -> tuple[str, list[str]]:
    argv = shlex.split(cmd)[1:]           # drop "stridelab"
    return (argv[0] if argv else ""), argv


def unknown_flags(sub: str, argv: list[str]) -> list[str]:
    return [a for a in argv[1:] if a.startswith("--") and a not in RULES[sub].flags]


def shortened(sub: str, argv: list[str], domain: int) -> list[str]:
    argv = list(argv)
    rewrite = dict(RULES[sub].rewrite)
    if "--transport" in argv and flag(argv, "--transport") == "dds":
        rewrite["--domain"] = str(domain)
    for name, value in rewrite.items():
        if name in argv:
            argv[argv.index(name) + 1] = value
        else:
            argv += [name, value]
    return argv


def steps() -> list[tuple[str, list[str]]]:
    """README commands to run, in README order; a bridge and the deploy after it are one step."""
    out, pending_bridge, seen = [], None, set()
    for cmd in readme_commands(README.read_text()):
        if cmd in NOT_RERUN or cmd in seen:    # the set-up walk is also Try it's first command
            continue
        seen.add(cmd)
        if not cmd.startswith("stridelab "):
            out.append((cmd, [cmd]))            # fails: no rule
            continue
        sub, _ = parse(cmd)
        if sub == "bridge":
            pending_bridge = cmd
            continue
        if sub == "deploy" and pending_bridge is not None:
            out.append(("bridge+deploy", [pending_bridge, cmd]))
            pending_bridge = None
            continue
        out.append((sub or cmd, [cmd]))
    if pending_bridge is not None:
        out.append(("bridge", [pending_bridge]))  # fails: a bridge needs the deploy after it
    return out


# ---------------------------------------------------------------------------------------------
# running them


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """One folder for every README command, so eval and export find what train wrote. The example
    study files are copied in (README paths are relative to a clone), their runs cut to 3 s."""
    work = tmp_path_factory.mktemp("readme")
    for src in (ROOT / "studies" / "examples").glob("*.toml"):
        dst = work / "studies" / "examples" / src.name
        dst.parent.mkdir(parents=True, exist_ok=True)
        text, n = re.subn(r"(?m)^seconds = [\d.]+$", "seconds = 3.0", src.read_text())
        assert n, f"{src} has no seconds line to shorten"
        dst.write_text(text)
    return work


@pytest.fixture(scope="module")
def child_env():
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    # Where the environment forbids bytecode files (PYTHONDONTWRITEBYTECODE), every child would
    # recompile the Python of torch, numpy, mujoco, ... at each start (~20 s for torch on a 2-core
    # machine). A bytecode cache of this test's own, outside the source tree, keeps that to the
    # first run (Python checks each cached file against its source).
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPYCACHEPREFIX"] = str(Path(tempfile.gettempdir()) / "stridelab-readme-test-pycache")
    return env


def stridelab(argv: list[str]) -> list[str]:
    return [sys.executable, "-m", "stridelab", *argv]


def run(argv, cwd, env) -> subprocess.CompletedProcess:
    return subprocess.run(stridelab(argv), cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=TIMEOUT_S)


def no_rule(cmd: str) -> str:
    return (f"README command {cmd!r} has no rule in tests/test_readme.py: add one to RULES (how to "
            f"shorten it and what it must print), or remove the command from the README")


def run_bridge_and_deploy(bridge_cmd, deploy_cmd, cwd, env):
    domain = random.randint(100, 230)
    _, b_argv = parse(bridge_cmd)
    _, d_argv = parse(deploy_cmd)
    b_argv, d_argv = shortened("bridge", b_argv, domain), shortened("deploy", d_argv, domain)
    bridge = subprocess.Popen(stridelab(b_argv), cwd=cwd, env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    ready = threading.Event()

    def read_output():
        for line in bridge.stdout:
            lines.append(line)
            if "LowState every" in line:      # its first line: the channels are open
                ready.set()
        ready.set()

    reader = threading.Thread(target=read_output, daemon=True)
    reader.start()
    try:
        assert ready.wait(120), "the bridge did not start"
        assert bridge.poll() is None, "the bridge ended before the deploy:\n" + "".join(lines)
        deploy = run(d_argv, cwd, env)
        bridge.wait(timeout=TIMEOUT_S)
    finally:
        if bridge.poll() is None:
            bridge.kill()
            bridge.wait()
    reader.join(10)
    output = "".join(lines)
    check_deploy(d_argv, deploy, cwd)
    assert bridge.returncode == 0, f"bridge exited {bridge.returncode}:\n{output[-3000:]}"
    truth = re.search(r"^bridge: ground truth (\{.*\})$", output, re.M)
    assert truth, f"the bridge reported no ground truth:\n{output[-3000:]}"
    truth = json.loads(truth.group(1))
    assert truth["fell"] is False and truth["custom_window_s"], truth


@pytest.mark.parametrize("name,cmds", steps(), ids=[s[0] for s in steps()])
def test_readme_command(name, cmds, workdir, child_env):
    for cmd in cmds:
        sub, argv = parse(cmd) if cmd.startswith("stridelab ") else ("", [])
        if sub not in RULES:
            pytest.fail(no_rule(cmd))
        bad = unknown_flags(sub, argv)
        if bad:
            pytest.fail(no_rule(cmd) + f" (flags {bad} are not in the {sub!r} rule)")
    if name == "bridge+deploy":
        run_bridge_and_deploy(cmds[0], cmds[1], workdir, child_env)
        return
    (cmd,) = cmds
    sub, argv = parse(cmd)
    if sub == "bridge":
        pytest.fail(f"README command {cmd!r}: a bridge must be followed by the deploy that drives it")
    if sub == "deploy" and "--sim" not in argv:
        pytest.fail(f"README command {cmd!r}: a deploy over a transport needs a bridge command before it")
    argv = shortened(sub, argv, random.randint(100, 230))
    RULES[sub].check(argv, run(argv, workdir, child_env), workdir)


# ---------------------------------------------------------------------------------------------
# the README itself


def test_readme_has_the_setup_commands_verbatim():
    lines = code_lines(README.read_text())
    for cmd in SETUP_COMMANDS:
        assert cmd in lines, f"the README's Set up must show, verbatim, in a code block: {cmd}"
    ci = (ROOT / ".ci" / "run").read_text()
    assert SETUP_COMMANDS[1] in ci, ".ci/run must run the README's test command"


def test_readme_commands_are_found():
    names = [s[0] for s in steps()]
    for name in ("walk", "train", "eval", "export", "bridge+deploy", "robots", "show"):
        assert name in names, f"the README shows no {name} command (found {names})"


def test_readme_is_short():
    n = len(README.read_text().splitlines())
    assert n <= 300, f"README.md has {n} lines; keep it a user guide of at most 300 (depth goes to docs/)"


# work rounds, not "ground", "around", "round trip"
ROUNDS = re.compile(r"\b(?:this|last|next|that|previous|earlier)\s+rounds?\b|\brounds?\b(?![\s-]trips?\b)",
                    re.I)
ISSUES = re.compile(r"\bissues?\s*#?\d+|(?<![\w&])#\d+\b", re.I)


@pytest.mark.parametrize("path", [README, *DOCS, ROOT / "CHANGELOG.md"], ids=lambda p: p.name)
def test_wording(path):
    text = path.read_text()
    lines = text.splitlines()
    problems = []
    for what, pattern in (("work-round wording", ROUNDS), ("an issue number", ISSUES),
                          ("../shared, outside the repository", re.compile(re.escape("../shared")))):
        for m in pattern.finditer(text):           # the whole text: "round" may end a line
            i = text.count("\n", 0, m.start())
            problems.append(f"{path.name}:{i + 1}: {what}: {lines[i].strip()}")
    assert not problems, "\n".join(problems)


def test_wording_checks_catch_what_they_should():
    for bad in ("this round", "Last round's run", "two rounds ago", "work goes in rounds", "round 3"):
        assert ROUNDS.search(bad), bad
    for fine in ("the ground", "around the hip", "round trip", "round-trip p99", "rounding"):
        assert not ROUNDS.search(fine), fine
    assert ISSUES.search("issue 5 asks") and ISSUES.search("see #12")
    assert not ISSUES.search("an issue with numbers") and not ISSUES.search("[a](#results)")


LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


@pytest.mark.parametrize("path", [README, *DOCS], ids=lambda p: p.name)
def test_relative_links_exist(path):
    missing = []
    for target in LINK.findall(path.read_text()):
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue
        file = target.split("#", 1)[0]
        if not (path.parent / file).exists():
            missing.append(target)
    assert not missing, f"{path.name} links to files that do not exist: {missing}"
