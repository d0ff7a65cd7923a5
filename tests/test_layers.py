"""Imports run downward only: every import in the four packages, also those inside functions, read with
``ast``, checked against the layer table below; and no two modules import each other, directly or round
a loop."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fmus", "classifiers", "fatigue", "orchestrator")

#: Layer of each package prefix (the longest matching prefix wins): a module may import its own layer's
#: modules and lower layers'. Prefixes on the same layer are siblings and may not import each other.
LAYERS = {
    "fmus": 0,  # the FMUs, their physics and the vocabulary every package shares (errors, signals, cache root)
    "classifiers": 1,
    "fatigue": 1,
    "orchestrator": 2,  # the package docstring only
    "orchestrator.cosim": 2,  # FMU loading and extraction, the master, CS/ME slaves, isolation
    "orchestrator.system": 3,  # the system spec, SSP, units, vendor replacement, container FMU
    "orchestrator.experiments": 4,  # scenarios, truth, runs, datasets, emulator, monolithic reference
    "orchestrator.calibration": 5,  # model updating: sensitivity, posterior, the calibration's files
    "orchestrator.twin": 6,  # the twin and its report
    "orchestrator.cli": 7,  # the drilltwin command
}



def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The package modules ``name`` imports, anywhere in its body."""
    is_package = path.name == "__init__.py"
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[:len(base) - node.level + (1 if is_package else 0)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            targets = [f"{module}.{alias.name}" if f"{module}.{alias.name}" in MODULES else module
                       for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in MODULES:  # `import a.b.c` with c a name in a.b
                target = target.rpartition(".")[0]
            if target and target != name:
                out.add(target)
    return out


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(module: str) -> tuple[str, int]:
    prefix = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return prefix, LAYERS[prefix]


def test_the_layer_table_covers_every_module():
    assert len(MODULES) > 80
    for module in MODULES:
        _layer(module)


def test_imports_run_downward():
    upward = []
    for module, targets in GRAPH.items():
        group, rank = _layer(module)
        for target in targets:
            target_group, target_rank = _layer(target)
            if target_rank > rank or (target_rank == rank and target_group != group):
                upward.append(f"{module} imports {target}")
    assert upward == []


def _cycles() -> set[tuple[str, ...]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), set()

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.add(tuple(sorted(component)))

    for v in GRAPH:
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles():
    assert _cycles() == set()


def test_no_private_names_imported_across_modules():
    private = []
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                private += [f"{module}: {node.module or '.'}.{a.name}" for a in node.names
                            if a.name.startswith("_") and not a.name.startswith("__")]
    assert private == []


def test_no_private_module_is_imported_from_another_package():
    """A module whose name starts with ``_`` serves its own package only (``fmus.physics._x`` may be
    imported by ``fmus.physics.*``, not by ``orchestrator``)."""
    private = []
    for module, targets in GRAPH.items():
        for target in targets:
            parts = target.split(".")
            for i, part in enumerate(parts):
                if part.startswith("_") and not part.startswith("__"):
                    owner = ".".join(parts[:i])
                    if not (module == owner or module.startswith(owner + ".")):
                        private.append(f"{module} imports {target}")
    assert private == []


@pytest.mark.parametrize("source, expected", [
    ("from ..cosim.master import Slave\n", {"orchestrator.cosim.master"}),
    ("def f():\n    from orchestrator.experiments import scenarios\n", {"orchestrator.experiments.scenarios"}),
    ("import fmus.physics.ports as p\n", {"fmus.physics.ports"}),
])
def test_imports_are_read_inside_functions_and_relative(tmp_path, source, expected):
    path = tmp_path / "probe.py"
    path.write_text(source)
    assert _imports("orchestrator.system.probe", path) == expected
