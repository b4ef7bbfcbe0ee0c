"""The layering of docs/design.md, enforced: imports point down the table, never up."""
import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# folder -> the stridelab layers its modules may import (besides itself)
ALLOWED = {
    "models": set(),
    "estimation": {"models"},
    "mpc": {"models"},
    "wbc": {"models"},
    "control": {"models", "estimation", "mpc", "wbc", "rl"},   # rl imports no layer: its export format
    "envs": {"models", "control", "estimation", "mpc", "wbc"},
    "rl": set(),
    "sdk": {"models", "control", "envs", "estimation", "mpc", "wbc"},
    "studies": {"models", "control", "envs", "estimation", "mpc", "wbc", "rl", "sdk"},
    "stridelab": {"models", "control", "envs", "estimation", "mpc", "wbc", "rl", "sdk", "studies"},
}
LAYERS = set(ALLOWED)


def imported_layers(path: Path, folder: str) -> set[str]:
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: `from .x` stays in the folder; `from ..models` climbs to a layer
                if node.level >= 2 and node.module:
                    names = ["stridelab." + node.module]
                elif node.level >= 2:
                    names = ["stridelab." + a.name for a in node.names]
            elif node.module:
                names = [node.module] + ([f"{node.module}.{a.name}" for a in node.names]
                                         if node.module == "stridelab" else [])
        for name in names:
            parts = name.split(".")
            if parts[0] == "stridelab" and len(parts) > 1 and parts[1] in LAYERS:
                found.add(parts[1])
            elif parts[0] == "stridelab" and len(parts) > 1 and parts[1] == "cli":
                found.add("cli")
    return found - {folder}


def test_imports_follow_the_layer_table():
    problems = []
    for folder, allowed in ALLOWED.items():
        for path in sorted((REPO / folder).rglob("*.py")):
            for layer in imported_layers(path, folder):
                if (layer == "cli" and folder != "stridelab") or (layer != "cli" and layer not in allowed):
                    problems.append(f"{path.relative_to(REPO)} imports stridelab.{layer}")
    assert not problems, "layering broken:\n" + "\n".join(problems)


def test_rl_does_not_import_robots_or_simulators():
    for path in (REPO / "rl").rglob("*.py"):
        text = path.read_text()
        assert "import mujoco" not in text and "import pinocchio" not in text, path
