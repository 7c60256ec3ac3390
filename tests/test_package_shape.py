"""The package stays readable: no function in rlbook/ over 60 lines of code."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "rlbook"
MAX_LINES = 60


def code_lines(source: str, node: ast.AST) -> int:
    """Lines of ``node`` that hold code: not blank, not comments, not its
    docstring (the signature counts)."""
    skip: set[int] = set()
    body = getattr(node, "body", [])
    if (
        body
        and isinstance(body[0], ast.Expr)
        and isinstance(body[0].value, ast.Constant)
        and isinstance(body[0].value.value, str)
    ):
        skip = set(range(body[0].lineno, body[0].end_lineno + 1))
    lines = source.splitlines()
    return sum(
        1
        for i in range(node.lineno, node.end_lineno + 1)
        if i not in skip
        and lines[i - 1].strip()
        and not lines[i - 1].strip().startswith("#")
    )


def long_functions(max_lines: int = MAX_LINES) -> list[str]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        source = path.read_text(encoding="utf-8")
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = code_lines(source, node)
                if n > max_lines:
                    rel = path.relative_to(PACKAGE.parent)
                    found.append(f"{rel}::{node.name} ({n} lines)")
    return found


def test_the_counter_counts_code_not_docstrings_or_comments():
    source = (
        'def f(x):\n    """Doc.\n\n    More.\n    """\n    # note\n\n    return x\n'
    )
    assert code_lines(source, ast.parse(source).body[0]) == 2


def test_no_function_is_over_60_lines_of_code():
    assert long_functions(MAX_LINES) == []
    assert long_functions(20), "the counter finds nothing: it is broken"
