"""The package graph runs one way, and the code keeps to the shape the README describes."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Lower first; a package may import only packages of a lower layer (and itself). Above the lower
# layers, the applications: none imports another; above them the report, which reads their records.
LAYERS = [
    ["cli"],
    ["sim"],
    ["data"],
    ["nie_models"],
    ["training"],
    ["collect", "train_nie", "train_seg", "rl"],
    ["report"],
]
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


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def module_graph() -> dict[str, set[str]]:
    """Module -> the modules of its own package it imports, lazy imports included."""
    modules = {module_name(p): p for package in RANK for p in sorted((ROOT / package).rglob("*.py"))}
    graph = {}
    for name, path in modules.items():
        package, targets = name.split(".")[0], set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                targets |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
        graph[name] = {t for t in targets if t in modules and t != name and t.split(".")[0] == package}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The groups of modules that import each other round a circle (Tarjan's strongly connected parts)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while (w := stack.pop()) != v:
                on_stack.discard(w)
                part.append(w)
            on_stack.discard(v)
            if part:
                found.append(sorted([v, *part]))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_circle_of_imports_inside_a_package():
    assert cycles(module_graph()) == []


def test_the_circle_check_sees_a_circle():
    assert cycles({"a.x": {"a.y"}, "a.y": {"a.z"}, "a.z": {"a.x"}, "a.w": {"a.x"}}) == [["a.x", "a.y", "a.z"]]


def test_data_and_the_models_load_no_physics_engine():
    """data/ and nie_models/ take the world's names from sim.vocab and sim.actions: importing every
    one of their modules leaves pybullet unloaded (a dataset or a model needs no simulator)."""
    import subprocess
    import sys

    modules = [module_name(p) for package in ("data", "nie_models") for p in sorted((ROOT / package).glob("*.py"))]
    code = f"import sys\nfor m in {modules!r}:\n    __import__(m)\nprint('pybullet' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "False"


def test_the_env_imports_no_torch_zoo_or_ppo():
    """An env worker process reads its rewards and episodes without the learner's stack."""
    import subprocess
    import sys

    heavy = ("torch", "nie_models.zoo", "rl.ppo", "rl.config")
    code = f"import sys, rl.env; print(sorted(m for m in {heavy} if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
