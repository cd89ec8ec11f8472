"""The expression grammar (``smic_codegen/expressions.py``): names, rejections, evaluation."""

from __future__ import annotations

import numpy as np
import pytest

import codegen_helpers  # noqa: F401  (the code generator on the path)
from smic_codegen.errors import SpecError
from smic_codegen.expressions import evaluate, expression_names, parse_expression


@pytest.mark.parametrize("text,names", [
    ("L1", {"L1"}), ("L1/2", {"L1"}), ("-b", {"b"}), ("0.5*L2 + 0.1", {"L2"}),
    ("sqrt(I1)", {"I1"}), ("+a ** 2 - (b - c) / 3e-2", {"a", "b", "c"}),
    ("abs(sin(x) * cos(y)) + tan(exp(z))", {"x", "y", "z"}), ("  2.5 ", set()),
])
def test_expression_names(text, names):
    assert expression_names(text) == names


@pytest.mark.parametrize("text,fragment", [
    ("L1 +", "not an expression"), ("", "not an expression"), ("a < b", "not allowed"),
    ("a[0]", "not allowed"), ("'a'", "not a number"), ("lambda: 1", "not allowed"),
    ("__import__('os')", "unknown function '__import__'"), ("sinh(a)", "did you mean 'sin'"),
    ("sin(a, b)", "exactly one argument"), ("sqrt(x=1)", "exactly one argument"),
    ("a.b", "not allowed"), ("ee.x", "not allowed"), ("a // b", "not allowed"),
    ("True", "not a number"), ("1e999", "not finite"), ("a if b else c", "not allowed"),
])
def test_expression_rejects(text, fragment):
    with pytest.raises(SpecError, match=None) as exc:
        parse_expression(text)
    assert fragment in str(exc.value)


def test_task_expressions_may_use_the_end_effector():
    assert parse_expression("ee.x + theta1", allow_ee=True)[1] == {"ee.x", "theta1"}
    with pytest.raises(SpecError, match="ee.x, ee.y, ee.z"):
        parse_expression("ee.w", allow_ee=True)


def test_expression_evaluator_matches_python():
    ca = pytest.importorskip("casadi")
    env = {"a": 0.7, "b": -1.3, "c": 2.0}
    for text in ("a + b * c", "-(a - b) / c ** 2", "sqrt(c) + abs(b) - exp(a) * sin(b)",
                 "cos(a) / tan(c)", "+a"):
        got = evaluate(text, env)
        want = eval(text, {"sqrt": np.sqrt, "abs": abs, "exp": np.exp, "sin": np.sin,  # noqa: S307
                           "cos": np.cos, "tan": np.tan}, env)
        assert got == pytest.approx(want, rel=1e-15)
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [evaluate("sqrt(x) * abs(-x) + 2", {"x": x})])
    assert float(f(4.0)) == pytest.approx(2 * 4 + 2)


def _balanced(depth: int) -> str:
    """A sum of 2**depth names nested only ``depth`` levels deep."""
    return "a" if depth == 0 else f"({_balanced(depth - 1)})+({_balanced(depth - 1)})"


@pytest.mark.parametrize("text,fragment", [
    ("9**9**9", "not a finite number"),  # hung for > 120 s (exact integer power)
    ("10.0**400", "not a finite number"), ("1e308 * 10", "not a finite number"),
    ("1/0", "division by zero"), ("0**-1", "0 to a negative power"),
    ("sqrt(-1.0)", "sqrt((-1.0)) is not defined"), ("exp(1000)", "exp(1000) is not a finite"),
    ("(-8)**(1/3)", "negative base to a fractional power"),
    ("m1/0", "divides by zero"), ("m1/(2 - 2)", "the divisor '2 - 2' is 0"),
    ("m1 + sqrt(-2)", "not defined"),
    ("(" * 250 + "1" + ")" * 250, "not an expression"),  # the parser's own limit
    ("-" * 1500 + "1", "nested too deeply"), ("+".join(["a"] * 150), "nested too deeply"),
    ("+".join(["a"] * 20000), "too long"), ("-" * 50000 + "1", "too long"),
    (_balanced(8), "too large"),
])
def test_expression_errors_are_spec_errors(text, fragment):
    # ZeroDivisionError, OverflowError, ValueError, TypeError (complex) or RecursionError before
    with pytest.raises(SpecError) as exc:
        parse_expression(text)
    assert fragment in str(exc.value)


def test_constant_parts_keep_their_values():
    # the exact integer arithmetic of the cases that worked stays (constants of the generated
    # code are bit-for-bit the same), the rest is float arithmetic
    assert evaluate("2**10", {}) == 1024 and isinstance(evaluate("2**10", {}), int)
    assert evaluate("3**40", {}) == 3 ** 40 and evaluate("-0", {}) == 0
    assert evaluate("2**0.5", {}) == 2 ** 0.5 and evaluate("10**-3", {}) == 10 ** -3
    assert evaluate("sqrt(2)/3", {}) == np.sqrt(2) / 3
