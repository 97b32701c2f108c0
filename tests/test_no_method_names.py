"""Outside ``naograsp/methods/`` no module compares against a method's name (issue 21: "a method
owns what it knows"; what a method knows is asked through the registry's hooks instead).

Every module's syntax tree is read with ``ast``. A *comparison against a method name* is a
comparison (``==``, ``!=``, ``in``, ``not in``, ``is``, ``is not``) one of whose operands is a
string constant naming a registered method (the ``naograsp.methods`` entry points, built-ins
included) or a built-in's config section (``virtual_thumb``, ``mbt``), or a tuple, list or set
literal holding one; and a ``match`` case on such a string. Choosing a method
(``with_trial(cfg, method="mbt")``, the papers' set-ups) is not a comparison and is allowed.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "naograsp"
COMPARE_OPS = (ast.Eq, ast.NotEq, ast.In, ast.NotIn, ast.Is, ast.IsNot)


def method_names() -> set[str]:
    from naograsp.methods.registry import BUILTIN_SECTIONS, entry_point_methods

    return set(entry_point_methods()) | set(BUILTIN_SECTIONS) | set(BUILTIN_SECTIONS.values())


def _strings(node: ast.AST) -> list[str]:
    """The string constants of an operand: itself, or the elements of a tuple/list/set literal."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return [node.value]
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        return [s for elt in node.elts for s in _strings(elt)]
    return []


def name_comparisons(source: str, names: set[str]) -> list[tuple[int, str]]:
    """(line, name) of every comparison against one of `names` in `source`."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare) and any(isinstance(op, COMPARE_OPS) for op in node.ops):
            for operand in (node.left, *node.comparators):
                found += [(node.lineno, s) for s in _strings(operand) if s in names]
        elif isinstance(node, ast.MatchValue):
            found += [(node.lineno, s) for s in _strings(node.value) if s in names]
    return found


def test_the_checker_finds_comparisons_and_allows_choices():
    names = {"mbt", "virtual-thumb"}
    src = (
        'if method == "mbt":\n    pass\n'
        'ok = "mbt" in methods\n'
        'ok = m != "virtual-thumb"\n'
        'ok = m in ("x", "mbt")\n'
        'match m:\n    case "virtual-thumb":\n        pass\n'
        'cfg = with_trial(cfg, method="mbt")\n'  # a choice: allowed
        'd = {"mbt": 1}\n'  # a key: allowed
        'ok = m == "mbt-like"\n'  # another name: allowed
    )
    assert sorted(name_comparisons(src, names)) == [
        (1, "mbt"),
        (3, "mbt"),
        (4, "virtual-thumb"),
        (5, "mbt"),
        (7, "virtual-thumb"),
    ]


def test_the_registered_names_include_the_builtins():
    assert {"virtual-thumb", "mbt", "virtual_thumb"} <= method_names()


def test_no_module_outside_methods_compares_against_a_method_name():
    names = method_names()
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent)
        if rel.parts[1] == "methods":
            continue
        bad += [
            f"{rel}:{line}: {name!r}" for line, name in name_comparisons(path.read_text(), names)
        ]
    assert not bad, "compares against a method's name (ask the registry instead):\n" + "\n".join(
        bad
    )
