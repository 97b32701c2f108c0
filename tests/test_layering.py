"""The package layering: no import cycle, the layers in one order, the campaign engine on its own.

Every module's imports are read with ``ast``, at module level and inside functions alike. An
import is an edge to the module it names: ``import a.b`` and ``from a.b import name`` to ``a.b``,
``from a import b`` to ``a.b`` when ``b`` is a module; relative imports are resolved. Imports
under ``if TYPE_CHECKING:`` never run, but they count for the layer order and for the cycles
too: no module names a type of a module that imports it (the run-time graph is also checked on
its own). A module's
*unit* is its package under ``naograsp`` (``naograsp.control.gains`` -> ``control``); the modules
directly under ``naograsp`` are units of their own (``paths``, ``paper_reference``, ``commands``)
and the root ``naograsp/__init__.py`` is ``naograsp`` (it sets the rendering back-end and holds
the version).

Layers, lowest first; a unit imports only from lower layers (derived from the import graph; the
README's "Layout" says the same):

 0. ``naograsp``, ``paths``, ``paper_reference``, ``jit`` — the version, the shipped files, the
    papers' figures, numba's ``njit(cache=True)`` for the compiled kernels;
 1. ``control`` — gain laws, features, control law (numpy, and its small algebra compiled);
 2. ``kinematics`` — Pinocchio, from scenes/nao.xml;
 3. ``perception`` — camera model, blob, table plane (uses the kinematics), edge tracker;
 4. ``robot`` — the robot interface (returns perception's camera intrinsics), realism, postures,
    the published facts;
 5. ``methods``, ``sim``, ``modelgen`` — the controllers, the simulator, the nao.xml generator:
    none imports another;
 6. ``campaign`` — the engine: it imports nothing of naograsp but the root's version;
 7. ``experiment`` — trials, config, studies;
 8. ``reports`` — figures, tables, the report;
 9. ``commands``, ``bench`` — the commands' library API, the benchmarks;
10. ``cli``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "naograsp"

LAYERS: list[tuple[str, ...]] = [
    ("naograsp", "paths", "paper_reference", "jit"),
    ("control",),
    ("kinematics",),
    ("perception",),
    ("robot",),
    ("methods", "sim", "modelgen"),
    ("campaign",),
    ("experiment",),
    ("reports",),
    ("commands", "bench"),
    ("cli",),
]
LAYER = {unit: i for i, units in enumerate(LAYERS) for unit in units}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def _is_type_checking(node: ast.AST) -> bool:
    """``if TYPE_CHECKING:`` / ``if typing.TYPE_CHECKING:``."""
    t = node.test if isinstance(node, ast.If) else None
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _nodes(tree: ast.AST, type_checking: bool):
    """Every node of `tree`, without the bodies of ``if TYPE_CHECKING:`` unless `type_checking`."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        if not type_checking and _is_type_checking(node):
            todo += node.orelse
        else:
            todo += ast.iter_child_nodes(node)


def imports_of(
    name: str, path: Path, modules: dict[str, Path] = MODULES, type_checking: bool = False
) -> set[str]:
    """The naograsp modules that module `name` imports (anywhere in its code; with
    `type_checking`, also under ``if TYPE_CHECKING:``)."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    named: set[str] = set()
    for node in _nodes(ast.parse(path.read_text()), type_checking):
        if isinstance(node, ast.Import):
            named |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package[: len(package) - (node.level - 1)]
                base = ".".join(up + ([node.module] if node.module else []))
            named |= {
                f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names
            }
    out = set()
    for m in named:
        if m != "naograsp" and not m.startswith("naograsp."):
            continue
        while m not in modules and "." in m:  # `import naograsp.x.y` of a name in a module
            m = m.rsplit(".", 1)[0]
        if m in modules and m != name:
            out.add(m)
    return out


def unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


GRAPH = {name: imports_of(name, path) for name, path in MODULES.items()}  # at run time
TYPED_GRAPH = {name: imports_of(name, path, type_checking=True) for name, path in MODULES.items()}


def unit_graph() -> dict[str, set[str]]:
    g: dict[str, set[str]] = {}
    for a, targets in GRAPH.items():
        g.setdefault(unit(a), set()).update(unit(b) for b in targets if unit(b) != unit(a))
    return g


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of `graph` as [a, b, ..., a], or None (depth-first search)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(v: str) -> list[str] | None:
        state[v] = 1
        path.append(v)
        for w in sorted(graph.get(v, ())):
            if state.get(w) == 1:
                return path[path.index(w) :] + [w]
            if w not in state and (c := visit(w)):
                return c
        path.pop()
        state[v] = 2
        return None

    for v in sorted(graph):
        if v not in state and (c := visit(v)):
            return c
    return None


def test_the_import_parser_sees_module_function_level_and_relative_imports():
    """Edges the code has, so that the checks below cannot pass on an empty graph."""
    assert "naograsp.sim.world" in GRAPH["naograsp.experiment.trial"]  # module level
    assert "naograsp" in GRAPH["naograsp.campaign.manifest"]  # inside a function
    assert "naograsp.campaign.store" in GRAPH["naograsp.campaign.runner"]  # from . import store
    assert "naograsp.reports.table2" in GRAPH["naograsp.commands"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_no_import_cycle_between_modules():
    assert find_cycle(GRAPH) is None


def test_no_import_cycle_even_through_type_checking_imports():
    """Inside packages too (issue 21: a method's parts are passed to one another, not
    inherited, so none needs to name the module that builds it, not even for a type)."""
    assert find_cycle(TYPED_GRAPH) is None


def test_type_checking_imports_are_read_apart():
    """An import under ``if TYPE_CHECKING:`` is in the typed graph only."""
    tree = ast.parse(
        "from typing import TYPE_CHECKING\nimport naograsp.paths\n"
        "if TYPE_CHECKING:\n    import naograsp.commands\nelse:\n    import naograsp.cli\n"
    )
    runtime = {a.name for n in _nodes(tree, False) if isinstance(n, ast.Import) for a in n.names}
    typed = {a.name for n in _nodes(tree, True) if isinstance(n, ast.Import) for a in n.names}
    assert runtime == {"naograsp.paths", "naograsp.cli"}
    assert typed == {"naograsp.paths", "naograsp.cli", "naograsp.commands"}


def test_no_import_cycle_between_packages():
    assert find_cycle(unit_graph()) is None


def test_every_package_has_a_layer():
    assert sorted(set(map(unit, MODULES)) - set(LAYER)) == []


@pytest.mark.parametrize("importer", sorted({unit(m) for m in MODULES}))
def test_no_package_imports_from_its_own_or_a_higher_layer(importer):
    """The layer order: every import between packages goes down (none within a layer)."""
    bad = sorted(
        f"{a} -> {b}"
        for a, targets in TYPED_GRAPH.items()
        if unit(a) == importer
        for b in targets
        if unit(b) != importer and LAYER[unit(b)] >= LAYER[importer]
    )
    assert bad == []


def test_the_campaign_engine_imports_nothing_else_of_naograsp():
    """naograsp.campaign stands alone: only its own modules, and the root for the version."""
    outside = sorted(
        f"{a} -> {b}"
        for a, targets in TYPED_GRAPH.items()
        if unit(a) == "campaign"
        for b in targets
        if unit(b) != "campaign" and b != "naograsp"
    )
    assert outside == []
    assert (PKG / "__init__.py").exists() and GRAPH["naograsp"] == set()
