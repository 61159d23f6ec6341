"""The tree's import rules, read from the source with `ast`: the layout cannot drift unseen.

No service imports another service's package (the CLI may import any service's library to offer
its commands), and no two modules import each other, directly or round a longer loop, at module
level or inside a function.
"""

from __future__ import annotations

import ast
from pathlib import Path

from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("schemas", "fabric", "deploy", "description", "worldmap", "services", "benchmarks")
CLI = "services.control.cli"


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Every project module `name` imports, wherever the import statement stands."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            targets.add(base)
            targets.update(f"{base}.{alias.name}" for alias in node.names)
    return {t for t in targets if t in MODULES and t != name}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _service(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "services" and len(parts) > 1 else None


def test_the_walk_sees_the_imports_it_should() -> None:
    # The rules below are only as good as the walk: check it on modules whose imports we know,
    # a module-level one, a function-level one and an `import x as y`.
    assert "services.harvest.reach.config" in GRAPH["services.harvest.reach.build"]
    assert "services.harvest.reach.cache" in GRAPH["services.control.cli.fleet"]
    assert "services.control.cli.map" in GRAPH["services.control.cli.main"]


def test_no_service_imports_another_services_package() -> None:
    foreign = {name: sorted(t for t in targets if _service(t) not in (None, _service(name)))
               for name, targets in GRAPH.items() if _service(name) and not name.startswith(CLI)}
    assert not {name: targets for name, targets in foreign.items() if targets}


def test_libraries_outside_services_import_no_service() -> None:
    for name in MODULES:
        if name.split(".")[0] in ("schemas", "fabric", "deploy", "description", "worldmap"):
            assert not {t for t in GRAPH[name] if _service(t)}, name


def test_no_import_cycles() -> None:
    # A package imports what its __init__ re-exports, and a submodule import runs the package's
    # __init__ first; neither is a loop between modules, so edges to a module's own ancestors
    # are left out.
    names = sorted(MODULES)
    index = {n: i for i, n in enumerate(names)}
    rows, cols = [], []
    for source, targets in GRAPH.items():
        for target in targets:
            if not source.startswith(target + "."):
                rows.append(index[source])
                cols.append(index[target])
    adjacency = csr_matrix(([1] * len(rows), (rows, cols)), shape=(len(names),) * 2)
    count, labels = connected_components(adjacency, directed=True, connection="strong")
    loops = [[n for n in names if labels[index[n]] == label] for label in range(count)]
    loops = [loop for loop in loops if len(loop) > 1]
    assert not loops, f"modules that import each other: {loops}"
