"""The expression grammar of model descriptions: parsing, allowed functions, evaluation.

Every value of a description that may depend on the model's parameters is a number or an
*expression string* such as ``"L1/2"``, ``"-b"``, ``"0.5*L2 + 0.1"``, ``"sqrt(I1)"`` or, in a task
row, ``"ee.x - x"``.  Strings are parsed with :mod:`ast` (never ``eval``) and checked against the
grammar: numbers, names, ``+ - * / **``, unary ``-``/``+``, parentheses and one-argument calls of
:data:`FUNCTIONS`.  :func:`evaluate` turns an expression into a Python float (no names) or a
CasADi expression (names bound to SX symbols); CasADi is imported only there, so reading and
validating a description does not need it.
"""

from __future__ import annotations

import ast
import functools
import math

from .errors import SpecError, suggest

__all__ = ["FUNCTIONS", "WORLD_AXES", "EE_NAMES", "parse_expression", "expression_names", "numeric_value",
           "evaluate", "is_number", "is_expr"]

#: functions an expression may call, with their float implementations
_FLOAT_FUNCTIONS = {"sin": math.sin, "cos": math.cos, "tan": math.tan, "sqrt": math.sqrt,
                    "exp": math.exp, "abs": abs}
FUNCTIONS = tuple(_FLOAT_FUNCTIONS)
#: world axes an end-effector component ``ee.<axis>`` may name
WORLD_AXES = ("x", "y", "z")
#: every end-effector quantity a task row may name: position components, then the orientation
#: of the end-effector frame (roll, pitch, yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``)
EE_NAMES = WORLD_AXES + ("roll", "pitch", "yaw")


_GRAMMAR = ("numbers, parameter names, + - * / **, unary -/+, parentheses and calls of "
            + " ".join(FUNCTIONS))


@functools.lru_cache(maxsize=4096)
def _parse_cached(text: str) -> ast.AST:
    return ast.parse(text, mode="eval").body


def _walk_names(node, text: str, allow_ee: bool, out: set):
    """Check the node against the grammar and collect the names it uses (``ee.x`` as one)."""
    if isinstance(node, ast.Constant):
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise SpecError(f"{v!r} is not a number")
        if not math.isfinite(v):
            raise SpecError(f"{v!r} is not finite")
        return
    if isinstance(node, ast.Name):
        out.add(node.id)
        return
    if isinstance(node, ast.Attribute):
        if (allow_ee and isinstance(node.value, ast.Name) and node.value.id == "ee"
                and node.attr in EE_NAMES):
            out.add("ee." + node.attr)
            return
        where = ", ".join("ee." + a for a in EE_NAMES) if allow_ee else "no attributes"
        raise SpecError(f"attribute {ast.unparse(node)!r} is not allowed (allowed: {where})")
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        _walk_names(node.operand, text, allow_ee, out)
        return
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult,
                                                           ast.Div, ast.Pow)):
        _walk_names(node.left, text, allow_ee, out)
        _walk_names(node.right, text, allow_ee, out)
        return
    if isinstance(node, ast.Call):
        fname = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
        if fname not in FUNCTIONS:
            raise SpecError(f"unknown function {fname!r}{suggest(fname, FUNCTIONS)}; "
                            f"allowed: {', '.join(FUNCTIONS)}")
        if len(node.args) != 1 or node.keywords:
            raise SpecError(f"{fname}() takes exactly one argument")
        _walk_names(node.args[0], text, allow_ee, out)
        return
    raise SpecError(f"{ast.unparse(node)!r} is not allowed; expressions use {_GRAMMAR}")


def parse_expression(text: str, *, allow_ee: bool = False) -> tuple[ast.AST, frozenset]:
    """Parse an expression string with :mod:`ast` (never ``eval``) and check its grammar.

    Parameters
    ----------
    text : str
        For example ``"L1/2"``, ``"-b"``, ``"0.5*L2 + 0.1"``, ``"sqrt(I1)"``.
    allow_ee : bool
        Allow ``ee.x``, ``ee.y``, ``ee.z``, ``ee.roll``, ``ee.pitch``, ``ee.yaw`` (task-row
        expressions).

    Returns
    -------
    node : ast.AST
        The expression's root node (shared, do not mutate).
    names : frozenset of str
        Every name it uses (``"ee.x"`` for the end-effector components).

    Raises
    ------
    SpecError
        Syntax error or a construct outside the grammar (the message says what is allowed).
    """
    if not isinstance(text, str):
        raise SpecError(f"expected an expression string, got {text!r}")
    try:
        node = _parse_cached(text.strip())
    except SyntaxError as exc:
        raise SpecError(f"not an expression ({exc.msg}); expressions use {_GRAMMAR}") from None
    names: set = set()
    _walk_names(node, text, allow_ee, names)
    return node, frozenset(names)


def expression_names(value, *, allow_ee: bool = False) -> frozenset:
    """Names an expression (a number or an expression string) uses; empty for numbers."""
    if is_number(value):
        return frozenset()
    return parse_expression(value, allow_ee=allow_ee)[1]


def is_number(v) -> bool:
    """A real number (bool excluded), i.e. a constant expression."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def is_expr(v) -> bool:
    """A number or an expression string (not yet checked against the grammar)."""
    return is_number(v) or isinstance(v, str)


def numeric_value(value) -> float | None:
    """The value of an expression without names (``"0.5*2"``, ``-1``), else None."""
    if is_number(value):
        return float(value)
    node, names = parse_expression(value)
    if names:
        return None
    return float(_evaluate_node(node, {}))


@functools.lru_cache(maxsize=1)
def _casadi_functions() -> dict:
    import casadi as ca  # only where an expression becomes CasADi

    return {"sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "sqrt": ca.sqrt, "exp": ca.exp,
            "abs": ca.fabs}


def evaluate(value, env):
    """Evaluate an expression (number or string) with names from ``env``.

    Parameters
    ----------
    value : int, float or str
        A validated expression (see :func:`parse_expression`).
    env : mapping
        Name -> SX or number; ``"ee.x"`` etc. for the end-effector components.

    Returns
    -------
    SX or number
        Numbers stay Python numbers (constants of the generated code).
    """
    if is_number(value):
        return value
    node, _ = parse_expression(value, allow_ee=True)
    return _evaluate_node(node, env)


def _evaluate_node(node, env):
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        return env[node.id]
    if isinstance(node, ast.Attribute):
        return env["ee." + node.attr]
    if isinstance(node, ast.UnaryOp):
        v = _evaluate_node(node.operand, env)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.BinOp):
        a, b = _evaluate_node(node.left, env), _evaluate_node(node.right, env)
        op = type(node.op)
        if op is ast.Add:
            return a + b
        if op is ast.Sub:
            return a - b
        if op is ast.Mult:
            return a * b
        if op is ast.Div:
            return a / b
        return a ** b
    if isinstance(node, ast.Call):
        x = _evaluate_node(node.args[0], env)
        # numbers stay floats (constants), symbols become CasADi calls
        fn = _FLOAT_FUNCTIONS if is_number(x) else _casadi_functions()
        return fn[node.func.id](x)
    raise SpecError(f"cannot evaluate {ast.unparse(node)!r}")  # pragma: no cover
