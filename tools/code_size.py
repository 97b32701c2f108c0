"""File and function sizes of the package (issue 12's figures): files over 400 lines and
functions over 60 lines, with the total counts.

    python tools/code_size.py [--all]
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "naograsp"
FILE_LIMIT, FUNC_LIMIT = 400, 60


def sizes() -> tuple[list[tuple[str, int]], list[tuple[str, int]]]:
    files, funcs = [], []
    for f in sorted(PKG.rglob("*.py")):
        rel = str(f.relative_to(PKG.parent))
        text = f.read_text()
        files.append((rel, len(text.splitlines())))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                n = node.end_lineno - node.lineno + 1
                kind = "class " if isinstance(node, ast.ClassDef) else ""
                funcs.append((f"{rel}:{node.lineno} {kind}{node.name}", n))
    return files, funcs


if __name__ == "__main__":
    files, funcs = sizes()
    show_all = "--all" in sys.argv
    big_files = [x for x in files if x[1] > FILE_LIMIT]
    big_funcs = [x for x in funcs if x[1] > FUNC_LIMIT and " class " not in x[0]]
    print(
        f"{len(files)} files, {sum(n for _, n in files)} lines; "
        f"{len(big_files)} files over {FILE_LIMIT} lines; "
        f"{len(big_funcs)} functions over {FUNC_LIMIT} lines"
    )
    for name, n in sorted(big_files if not show_all else files, key=lambda x: -x[1]):
        print(f"  {n:5d}  {name}")
    print("functions:")
    for name, n in sorted(big_funcs, key=lambda x: -x[1]):
        print(f"  {n:5d}  {name}")
