"""autopilot/ never imports sitl: the two processes share only MAVLink."""

import ast
from pathlib import Path

AUTOPILOT = Path(__file__).resolve().parents[1] / "autopilot"


def _imports(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0 and node.module:
                yield node.lineno, node.module
        elif isinstance(node, ast.Call) and getattr(node.func, "id", None) == "__import__":
            if node.args and isinstance(node.args[0], ast.Constant):
                yield node.lineno, str(node.args[0].value)


def test_autopilot_never_imports_sitl():
    files = sorted(AUTOPILOT.rglob("*.py"))
    assert len(files) >= 10  # the package is really there
    offenders = [f"{p.relative_to(AUTOPILOT.parent)}:{line}: {name}"
                 for p in files for line, name in _imports(p)
                 if name == "sitl" or name.startswith("sitl.")]
    assert offenders == []


def test_checker_detects_a_sitl_import(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("import os\nfrom sitl.dynamics import evaluate\nimport sitl\n")
    assert [n for _, n in _imports(probe) if n.split(".")[0] == "sitl"] == ["sitl.dynamics", "sitl"]
