"""The expression grammar of model descriptions: parsing, allowed functions, evaluation.

Every value of a description that may depend on the model's parameters is a number or an
*expression string* such as ``"L1/2"``, ``"-b"``, ``"0.5*L2 + 0.1"``, ``"sqrt(I1)"`` or, in a task
row, ``"ee.x - x"``.  Strings are parsed with :mod:`ast` (never ``eval``) and checked against the
grammar: numbers, names, ``+ - * / **``, unary ``-``/``+``, parentheses and one-argument calls of
:data:`FUNCTIONS`.  :func:`evaluate` turns an expression into a Python float (no names) or a
CasADi expression (names bound to SX symbols); CasADi is imported only there, so reading and
validating a description does not need it.

Parsing is bounded (:data:`MAX_LENGTH` characters, :data:`MAX_NODES` nodes, :data:`MAX_DEPTH`
levels of nesting) and every sub-expression without names is evaluated once, in floats, when
the expression is parsed: a division by zero, an overflow (``"9**9**9"``, ``"10.0**400"``) or
a domain error (``"sqrt(-1)"``) is a :class:`SpecError` then, also inside an expression with
names (``"m1/0"`` divides by zero for every parameter value).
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


#: at most this many characters, syntax nodes and levels of nesting in one expression (the
#: evaluation recurses; the longest expressions the URDF import writes have ~200 characters)
MAX_LENGTH = 2000
MAX_NODES = 1000
MAX_DEPTH = 100
#: an exact integer power ``a**b`` is kept below this many bits (larger ones are floats)
_MAX_INT_BITS = 1100

_GRAMMAR = ("numbers, parameter names, + - * / **, unary -/+, parentheses and calls of "
            + " ".join(FUNCTIONS))


@functools.lru_cache(maxsize=4096)
def _parse_cached(text: str) -> ast.AST:
    if len(text) > MAX_LENGTH:
        raise SpecError(f"too long: {len(text)} characters (at most {MAX_LENGTH})")
    try:
        node = ast.parse(text, mode="eval").body
    except (RecursionError, MemoryError):  # the parser's own nesting limit
        raise SpecError(f"nested too deeply (at most {MAX_DEPTH} levels)") from None
    _check_size(node)
    return node


def _check_size(root) -> None:
    """At most MAX_NODES nodes and MAX_DEPTH levels (iterative: the tree may be deep)."""
    stack, count = [(root, 1)], 0
    while stack:
        node, depth = stack.pop()
        count += 1
        if depth > MAX_DEPTH:
            raise SpecError(f"nested too deeply (at most {MAX_DEPTH} levels)")
        if count > MAX_NODES:
            raise SpecError(f"too large (more than {MAX_NODES} terms)")
        stack.extend((c, depth + 1) for c in ast.iter_child_nodes(node))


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
        Syntax error or a construct outside the grammar (the message says what is allowed);
        longer or deeper than :data:`MAX_LENGTH`, :data:`MAX_NODES`, :data:`MAX_DEPTH`; a
        sub-expression without names that divides by zero, overflows or leaves the domain of a
        function (``"1/0"``, ``"10.0**400"``, ``"sqrt(-1)"``, ``"m1/0"``).
    """
    if not isinstance(text, str):
        raise SpecError(f"expected an expression string, got {text!r}")
    return _parse_checked(text.strip(), allow_ee)


@functools.lru_cache(maxsize=4096)
def _parse_checked(text: str, allow_ee: bool) -> tuple[ast.AST, frozenset]:
    try:
        node = _parse_cached(text)
    except (SyntaxError, ValueError) as exc:  # ValueError: a null byte (Python < 3.11.4)
        msg = getattr(exc, "msg", None) or str(exc)
        raise SpecError(f"not an expression ({msg}); expressions use {_GRAMMAR}") from None
    names: set = set()
    _walk_names(node, text, allow_ee, names)
    _constant_value(node)  # raises for 1/0, 9**9**9, sqrt(-1), ... anywhere in the tree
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
        if is_number(a) and is_number(b):
            return _number_op(op, a, b)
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
        if is_number(x):
            return _number_call(node.func.id, x)
        return _casadi_functions()[node.func.id](x)
    raise SpecError(f"cannot evaluate {ast.unparse(node)!r}")  # pragma: no cover


def _constant_value(node):
    """The value of ``node`` if it has no names (else None), every constant part checked."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, (ast.Name, ast.Attribute)):
        return None
    if isinstance(node, ast.UnaryOp):
        v = _constant_value(node.operand)
        return None if v is None else (-v if isinstance(node.op, ast.USub) else v)
    if isinstance(node, ast.BinOp):
        a, b = _constant_value(node.left), _constant_value(node.right)
        if a is not None and b is not None:
            return _number_op(type(node.op), a, b)
        if isinstance(node.op, ast.Div) and b == 0:
            raise SpecError(f"divides by zero (the divisor {ast.unparse(node.right)!r} is 0) "
                            "for every parameter value")
        if isinstance(node.op, ast.Pow) and a == 0 and b is not None and b < 0:
            raise SpecError(f"0 to a negative power ({ast.unparse(node.right)!r}) for every "
                            "parameter value")
        return None
    if isinstance(node, ast.Call):
        x = _constant_value(node.args[0])
        return None if x is None else _number_call(node.func.id, x)
    return None  # outside the grammar: _walk_names reports it


def _number_op(op, a, b):
    """``a <op> b`` of two numbers: exact for small integers (as Python computes them), else
    in floats; a non-finite, complex or undefined result is a SpecError."""
    sym = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}[op]
    what = f"{_short(a)} {sym} {_short(b)}"
    if op is ast.Div and b == 0:
        raise SpecError(f"division by zero ({what})")
    if op is ast.Pow:
        if a == 0 and b < 0:
            raise SpecError(f"division by zero ({what}: 0 to a negative power)")
        if a < 0 and not float(b).is_integer():
            raise SpecError(f"not a real number ({what}: a negative base to a fractional "
                            "power)")
        exact = (isinstance(a, int) and isinstance(b, int) and b >= 0
                 and b * max(abs(a), 1).bit_length() <= _MAX_INT_BITS)
        if not exact:  # in floats: bounded time, whatever the exponent
            a, b = float(a), float(b)
    try:
        v = {ast.Add: lambda: a + b, ast.Sub: lambda: a - b, ast.Mult: lambda: a * b,
             ast.Div: lambda: a / b, ast.Pow: lambda: a ** b}[op]()
        finite = math.isfinite(v)
    except OverflowError:  # float ** float, or an int too large for a float
        finite = False
    if not finite:
        raise SpecError(f"not a finite number ({what} overflows)")
    return v


def _short(v) -> str:
    """A number for a message: parenthesised if negative, at most ~30 characters."""
    text = repr(v) if len(str(v)) <= 30 else f"{float(v) if abs(v) < 1e308 else v:.3e}"
    if len(text) > 30:  # an integer beyond the float range
        text = f"<an integer of {len(str(abs(v)))} digits>"
    return f"({text})" if v < 0 else text


def _number_call(fname: str, x):
    """``fname(x)`` of a number; a domain or range error is a SpecError."""
    try:
        v = _FLOAT_FUNCTIONS[fname](x)
    except ValueError:
        raise SpecError(f"{fname}({_short(x)}) is not defined (math domain error)") from None
    except OverflowError:
        v = math.inf
    if not math.isfinite(v):
        raise SpecError(f"{fname}({_short(x)}) is not a finite number (overflow)")
    return v
