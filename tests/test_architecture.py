"""The package graph runs one way, and the code keeps to the shape the README describes."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Lower first; a package may import only packages of a lower layer (and itself). The top
# layer holds the applications: none imports another.
LAYERS = [["cli"], ["sim"], ["data"], ["nie_models"], ["training"], ["collect", "train_nie", "train_seg", "rl"]]
RANK = {package: rank for rank, layer in enumerate(LAYERS) for package in layer}


def project_imports(path: Path) -> set[tuple[str, int]]:
    """(project package, line) of every import in a module, lazy ones inside functions included."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found |= {(name.split(".")[0], node.lineno) for name in names if name.split(".")[0] in RANK}
    return found


def test_imports_run_down_the_layers_only():
    wrong = []
    for package in RANK:
        for path in sorted((ROOT / package).rglob("*.py")):
            for imported, line in project_imports(path):
                if imported != package and RANK[imported] >= RANK[package]:
                    wrong.append(f"{path.relative_to(ROOT)}:{line} imports {imported}")
    assert not wrong, "imports against the layers " + str(LAYERS) + ":\n" + "\n".join(sorted(wrong))


def test_the_check_would_see_a_backward_import(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from collect.run import collect\n    import rl.train\n")
    assert project_imports(module) == {("collect", 2), ("rl", 3)}


def test_every_package_has_an_init_with_a_docstring():
    for package in RANK:
        init = ROOT / package / "__init__.py"
        assert init.exists(), f"{package}/ has no __init__.py"
        assert ast.get_docstring(ast.parse(init.read_text())), f"{init} has no docstring"
