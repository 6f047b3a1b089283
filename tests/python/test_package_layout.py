"""The package reads like a map of the flow: one subpackage per stage, no import circles."""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"
PACKAGE = SRC / "ceng2mi"
# (package name, its folder): the plugins are installed as ceng2mi_plugins from custom_plugins/
PACKAGES = (("ceng2mi", PACKAGE), ("ceng2mi_plugins", REPO / "custom_plugins"))
MAX_LINES = 400
# Modules over MAX_LINES that are not split yet, at their size then: they may shrink, not grow.
NOT_SPLIT_YET = {"ceng2mi.diagnose.search": 473, "ceng2mi.grade.sandbox": 553}


def module_name(path, package="ceng2mi", root=PACKAGE):
    parts = [package] + list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@pytest.fixture(scope="module")
def modules():
    return {module_name(p, name, root): p for name, root in PACKAGES for p in root.rglob("*.py")}


def imports_of(name, path, known):
    """Every ceng2mi module ``name`` imports, at the top or deferred inside a function.
    ``from pkg import x`` counts as an import of ``pkg.x`` where that is a module."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            for a in node.names:
                sub = f"{base}.{a.name}"
                found.add(sub if sub in known else base)
    return {m for m in found if m in known and m != name}


def test_no_module_imports_one_that_imports_it_back(modules):
    graph = {name: imports_of(name, path, modules) for name, path in modules.items()}
    state = {}  # name -> "open" while on the stack, "done" after

    def visit(name, stack):
        state[name] = "open"
        for nxt in sorted(graph[name]):
            if state.get(nxt) == "open":
                cycle = stack[stack.index(nxt):] + [nxt]
                pytest.fail("import circle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt, stack + [nxt])
        state[name] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])


def test_the_plugins_are_in_the_circle_check(modules):
    assert {"ceng2mi_plugins.integrator", "ceng2mi_plugins.watertight",
            "ceng2mi_plugins.near_edges"} <= set(modules)
    # the edge decisions flow one way: integrator -> watertight -> near_edges -> tables
    graph = {name: imports_of(name, path, modules) for name, path in modules.items()}
    assert "ceng2mi_plugins.watertight" in graph["ceng2mi_plugins.integrator"]
    assert "ceng2mi_plugins.integrator" not in set().union(
        *(graph[m] for m in graph if m.startswith("ceng2mi_plugins.") and m != "ceng2mi_plugins"))


def test_every_module_fits_a_screen_or_two(modules):
    too_long = {}
    for name, path in modules.items():
        lines = len(path.read_text().splitlines())
        if lines > NOT_SPLIT_YET.get(name, MAX_LINES):
            too_long[name] = lines
    assert not too_long, f"over {MAX_LINES} lines: {too_long}"


def test_at_most_six_modules_outside_the_stage_folders():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(top) <= 6, top


def test_every_stage_says_what_it_takes_and_gives():
    stages = [p for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()]
    assert {"scene", "render", "export", "compare", "bench"} <= {p.name for p in stages}
    for stage in stages:
        doc = ast.get_docstring(ast.parse((stage / "__init__.py").read_text()))
        assert doc and " in" in doc and " out" in doc, stage.name


def test_the_names_users_have_keep_working():
    from ceng2mi.render import render_file
    from ceng2mi.scene import procedural

    assert callable(render_file) and callable(procedural.main)
