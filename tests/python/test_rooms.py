"""The Python layer's rooms (issue 32): no module over 500 lines, no class over 300, no function
over 80; no import cycle at import time; no private name of one module used from another (the
extension modules ``_core`` / ``_learn`` aside), in the package and in the tools around it."""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "python" / "armada"
TOOLS = [ROOT / d for d in ("bench", "research", "scripts")]
EXTENSIONS = {"_core", "_learn"}


def sources(*roots):
    return sorted(p for r in roots for p in r.rglob("*.py"))


def private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__") and name not in EXTENSIONS


@pytest.mark.parametrize("path", sources(PACKAGE), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_module_class_and_function_fits_its_room(path):
    text = path.read_text()
    assert len(text.splitlines()) <= 500, f"{path.name}: {len(text.splitlines())} lines (at most 500)"
    for node in ast.walk(ast.parse(text)):
        size = getattr(node, "end_lineno", 0) - getattr(node, "lineno", 0) + 1
        if isinstance(node, ast.ClassDef):
            assert size <= 300, f"{path.name}: class {node.name} has {size} lines (at most 300)"
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            assert size <= 80, f"{path.name}: {node.name} has {size} lines (at most 80)"


def cross_module_private_uses(path):
    """(line, name) of every private name ``path`` takes from another module: ``from M import _x``
    and ``obj._x`` on anything but self / cls."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            for alias in node.names:
                if private(alias.name):
                    yield node.lineno, f"{node.module}.{alias.name}"
        elif isinstance(node, ast.Attribute) and private(node.attr):
            if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                yield node.lineno, ast.unparse(node)


@pytest.mark.parametrize("path", sources(PACKAGE, *TOOLS), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_private_name_crosses_a_module(path):
    uses = list(cross_module_private_uses(path))
    assert not uses, f"{path.relative_to(ROOT)} uses private names of other modules: {uses}"


def test_the_checks_see_what_they_look_for(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from armada.cli import _plan\nx = other._hidden\ny = self._mine\nz = _core.thing\n")
    assert [name for _, name in cross_module_private_uses(bad)] == ["armada.cli._plan", "other._hidden"]


def module_name(path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def top_level_imports(path) -> set:
    """The package's modules that ``path`` imports when it is imported (module-level imports;
    those inside functions run later and cannot form a cycle at import time)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            continue
        out.update(t for t in targets if t.startswith("armada"))
    return out


def test_no_import_cycle_among_the_modules():
    modules = {module_name(p): p for p in sources(PACKAGE)}
    graph = {m: {t for t in top_level_imports(p) if t in modules and t != m} for m, p in modules.items()}
    # A package's own __init__ imports its submodules; the submodules' imports of the package
    # itself (armada, armada.envs) are of what the __init__ has already bound.
    graph = {m: {t for t in deps if not m.startswith(t + ".")} for m, deps in graph.items()}
    state = {}

    def visit(m, trail):
        state[m] = "open"
        for t in sorted(graph[m]):
            assert state.get(t) != "open", f"import cycle: {' -> '.join(trail + [m, t])}"
            if t not in state:
                visit(t, trail + [m])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    assert "armada.train" in graph and graph["armada.train"], "the graph holds the package's imports"


def binding_functions(path):
    """(name, lines) of every function defined at file scope in a C++ binding file (its signature
    from the first column to the closing brace there)."""
    lines = path.read_text().splitlines()
    start = None
    for k, line in enumerate(lines):
        head = line[:1]
        if start is None and head.isalpha() and not line.startswith(("namespace", "using", "struct", "class",
                                                                      "template", "static_assert")):
            start = k
        elif start is not None and line.startswith("}"):
            yield lines[start].split("(")[0], k - start + 1
            start = None
        elif start is not None and line.endswith(";") and k == start:
            start = None  # a declaration or a file-scope variable, not a definition


@pytest.mark.parametrize("path", sorted((ROOT / "bindings").glob("*.cpp")), ids=lambda p: p.name)
def test_every_binding_function_fits_its_room(path):
    found = list(binding_functions(path))
    assert found, f"{path.name}: no function found (the scan is broken)"
    long = [(name, n) for name, n in found if n > 80]
    assert not long, f"{path.name}: functions over 80 lines: {long}"
