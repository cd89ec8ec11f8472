"""Lane form of the closed-loop functions: one call evaluates W independent runs.

The emitter walks the CasADi SX instruction list of a function (the very function the scalar C
is generated from, so both see the same instructions in the same order) and writes every work
variable as a GCC/Clang vector of W doubles (``vector_size(8 W)``): one SX operation becomes one
element-wise vector operation, which the compiler maps to SSE2 / AVX2 / AVX-512 instructions.

Bit-for-bit equality with the scalar code is by construction:

* ``+ - * /``, negation, ``sqrt`` and the comparisons are IEEE-exact element-wise, as in the
  scalar C (no FMA contraction: the lane file is compiled with ``-ffp-contract=off``, and the
  scalar code at the default ``-march`` has no FMA to contract to);
* ``sin``, ``cos``, ``fmin``, ``fmax`` and ``fabs`` are :mod:`smic_codegen.vmath`'s vector
  functions, the same operations as the scalar C's (which calls vmath's scalar twins: one
  template for both); ``sqrt`` and ``ceil`` are exact either way; every other libm function
  (``atan2``, ``exp``, ...) is called **per lane** with the scalar libm, the same function the
  scalar code calls;
* the boolean operations return exactly 1.0 / 0.0 and ``if_else_zero`` exactly ``+0.0``, as the
  scalar ``(x<y)`` and ``(c?y:0)`` do.

Layout: input ``i`` is ``arg[i][k * W + l]`` (element ``k`` of lane ``l``, "structure of
arrays"), output ``j`` likewise ``res[j][k * W + l]``.  Unlike CasADi's code, no argument or
result pointer may be NULL (the core always passes all of them), so there are no NULL tests.
The functions keep CasADi's calling convention (``int f(const double** arg, double** res,
int* iw, double* w, int mem)``, returning 0) and need no work vectors: every work variable is
a local the compiler keeps in registers where it can.

Which functions: those flagged ``lanes`` in the function set (``closed_loop.py``: every stage
function and its ``*_aux`` twin); the core finds them by name, ``<name>.lanes<W>``.

Targets: the built-ins (``cmake -DSMIC_LANES=ON``) carry every width of ``WIDTHS``, each
compiled for its instruction set by a ``target`` attribute on the lane functions and on every
vector helper they inline (width 8: AVX-512F, 4: AVX2, 2: the baseline, SSE2 on x86-64), so the
portable build stays portable and the core uses a width only where the CPU has its instruction
set (``lane_widths`` in cpp/src/lanes.cpp).  (``target_clones`` bodies were slower: GCC lowers
the vector helpers for the default target before inlining them into a clone, which scalarised
their comparisons.)  A user model (``smic.compile_model(spec, lanes=True)``) carries one width,
the compiling CPU's (``smic.compile._lane_target``), compiled with that instruction set's flags;
the cache key holds the width, so another CPU builds its own.
"""

from __future__ import annotations

import casadi as ca

from . import vmath

#: lane widths emitted for every stage function (the core picks one per batch)
WIDTHS = (2, 4, 8)

#: the instruction set of each width (x86-64 only; elsewhere the portable code alone)
_TARGETS = {4: "avx2", 8: "avx512f"}

# element-wise vector expressions, exact as the scalar C of CasADi (calculus.hpp `print`),
# a division as the scalar C has it after emit._reciprocal_divisions
_BINARY = {ca.OP_ADD: "({0}+{1})", ca.OP_SUB: "({0}-{1})", ca.OP_MUL: "({0}*{1})",
           ca.OP_DIV: "({0}*(1./{1}))"}
_UNARY = {ca.OP_NEG: "(-{0})", ca.OP_SQ: "({0}*{0})", ca.OP_TWICE: "(2.*{0})",
          ca.OP_INV: "(1./{0})", ca.OP_ASSIGN: "{0}"}
# comparisons and logic: masks (-1 / 0) turned into exactly 1.0 / 0.0 by SMIC_B2D
_MASK = {ca.OP_LT: "({0}<{1})", ca.OP_LE: "({0}<={1})", ca.OP_EQ: "({0}=={1})",
         ca.OP_NE: "({0}!={1})", ca.OP_NOT: "({0}==0.)",
         ca.OP_AND: "(({0}!=0.)&({1}!=0.))", ca.OP_OR: "(({0}!=0.)|({1}!=0.))"}
# vector functions of smic_codegen.vmath (the scalar C calls their scalar twins)
_VEC1 = {ca.OP_SIN: "smic_sin_v{W}", ca.OP_COS: "smic_cos_v{W}", ca.OP_FABS: "smic_fabs_v{W}"}
_VEC2 = {ca.OP_FMIN: "smic_fmin_v{W}", ca.OP_FMAX: "smic_fmax_v{W}"}
# per-lane scalar libm calls (the same function the scalar code calls; sqrt and ceil become
# vector instructions: -fno-math-errno, and both are exact)
_LIBM1 = {ca.OP_SQRT: "sqrt", ca.OP_TAN: "tan",
          ca.OP_ASIN: "asin", ca.OP_ACOS: "acos", ca.OP_ATAN: "atan", ca.OP_EXP: "exp",
          ca.OP_LOG: "log", ca.OP_FLOOR: "floor", ca.OP_CEIL: "ceil",
          ca.OP_SINH: "sinh", ca.OP_COSH: "cosh", ca.OP_TANH: "tanh", ca.OP_ASINH: "asinh",
          ca.OP_ACOSH: "acosh", ca.OP_ATANH: "atanh", ca.OP_ERF: "erf", ca.OP_SIGN: "smic_sign",
          ca.OP_LOG1P: "log1p", ca.OP_EXPM1: "expm1"}
_LIBM2 = {ca.OP_POW: "pow", ca.OP_CONSTPOW: "pow", ca.OP_ATAN2: "atan2", ca.OP_FMOD: "fmod", ca.OP_COPYSIGN: "copysign",
          ca.OP_HYPOT: "hypot"}


class LaneEmitError(ValueError):
    """An SX operation the lane emitter does not know (the message names it)."""


def lane_symbol(symbol: str, width: int) -> str:
    """C symbol of the lane form of generated function ``symbol``."""
    return f"{symbol}_lanes{width}"


def lane_name(name: str, width: int) -> str:
    """Function-table name of the lane form of ``name`` (a dot: never a CasADi name)."""
    return f"{name}.lanes{width}"


def _op_name(op: int) -> str:
    for n in dir(ca):
        if n.startswith("OP_") and getattr(ca, n) == op:
            return n
    return str(op)


def _body(fn: ca.Function, width: int) -> list[str]:
    """Statements of the lane body of SX function ``fn`` (work variables ``w<i>``)."""
    out = []
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        o = fn.instruction_output(k)
        i = fn.instruction_input(k)
        if op == ca.OP_INPUT:
            out.append(f"SMIC_LOAD(w{o[0]}, arg[{i[0]}] + {i[1] * width});")
        elif op == ca.OP_OUTPUT:
            out.append(f"SMIC_STORE(res[{o[0]}] + {o[1] * width}, w{i[0]});")
        elif op == ca.OP_CONST:
            c = float(fn.instruction_constant(k))
            out.append(f"w{o[0]} = SMIC_SPLAT({c.hex()});  /* {c!r} */")
        elif op == ca.OP_PARAMETER:  # pragma: no cover - SX functions here have no free params
            raise LaneEmitError(f"{fn.name()}: free parameter in instruction {k}")
        elif op in _BINARY:
            out.append(f"w{o[0]} = " + _BINARY[op].format(f"w{i[0]}", f"w{i[1]}") + ";")
        elif op in _UNARY:
            out.append(f"w{o[0]} = " + _UNARY[op].format(f"w{i[0]}") + ";")
        elif op in _MASK:
            out.append(f"w{o[0]} = SMIC_B2D(" + _MASK[op].format(*(f"w{j}" for j in i))
                       + ");")
        elif op == ca.OP_IF_ELSE_ZERO:
            # (c ? y : 0): y where c != 0 (NaN counts as true, as in C), +0.0 elsewhere
            out.append(f"w{o[0]} = SMIC_SELECT(w{i[0]} != 0., w{i[1]});")
        elif op in _VEC1:
            out.append(f"w{o[0]} = {_VEC1[op].format(W=width)}(w{i[0]});")
        elif op in _VEC2:
            out.append(f"w{o[0]} = {_VEC2[op].format(W=width)}(w{i[0]}, w{i[1]});")
        elif op in _LIBM1:
            out.append(f"SMIC_MAP1(w{o[0]}, {_LIBM1[op]}, w{i[0]});")
        elif op in _LIBM2:
            out.append(f"SMIC_MAP2(w{o[0]}, {_LIBM2[op]}, w{i[0]}, w{i[1]});")
        else:
            raise LaneEmitError(f"{fn.name()}: SX operation {_op_name(op)} (instruction {k}) "
                                "has no lane form; add it to smic_codegen.lanes")
    return out


_PRELUDE = r"""#include <math.h>
#include <string.h>

#ifndef SMIC_LANES_PRELUDE
#define SMIC_LANES_PRELUDE
/* lanes as GCC/Clang vectors; loads and stores by memcpy (no alignment assumed) */
typedef double smic_v2 __attribute__((vector_size(16)));
typedef double smic_v4 __attribute__((vector_size(32)));
typedef double smic_v8 __attribute__((vector_size(64)));
typedef long long smic_m2 __attribute__((vector_size(16)));
typedef long long smic_m4 __attribute__((vector_size(32)));
typedef long long smic_m8 __attribute__((vector_size(64)));
#define SMIC_LOAD(v, p) memcpy(&(v), (p), sizeof(v))
#define SMIC_STORE(p, v) memcpy((p), &(v), sizeof(v))
/* CasADi's casadi_sign */
static inline double smic_sign(double x) { return x < 0 ? -1 : x > 0 ? 1 : x; }
""" + vmath.vector_constants() + r"""
#endif
"""

_WIDTH_MACROS = r"""
#undef SMIC_V
#undef SMIC_M
#undef SMIC_SPLAT
#undef SMIC_B2D
#undef SMIC_SELECT
#undef SMIC_MAP1
#undef SMIC_MAP2
#define SMIC_V smic_v{W}
#define SMIC_M smic_m{W}
#define SMIC_SPLAT(c) ((SMIC_V){{{splat}}})
/* a comparison mask (-1 / 0 per lane) as exactly 1.0 / 0.0 */
#define SMIC_B2D(mask) ((SMIC_V)((SMIC_M)(mask) & (SMIC_M)SMIC_SPLAT(1.0)))
#define SMIC_SELECT(mask, y) ((SMIC_V)((SMIC_M)(mask) & (SMIC_M)(y)))
#define SMIC_MAP1(o, f, a) do {{ for (int l_ = 0; l_ < {W}; ++l_) (o)[l_] = f((a)[l_]); }} while (0)
#define SMIC_MAP2(o, f, a, b) \
  do {{ for (int l_ = 0; l_ < {W}; ++l_) (o)[l_] = f((a)[l_], (b)[l_]); }} while (0)
"""


def _target(width: int, on: bool) -> str:
    """``SMIC_TARGET``: the width's instruction set as a function attribute (or nothing)."""
    isa = _TARGETS.get(width) if on else None
    if not isa:
        return "#undef SMIC_TARGET\n#define SMIC_TARGET\n"
    return ("#undef SMIC_TARGET\n"
            "#if defined(__x86_64__) && defined(__GNUC__) && !defined(SMIC_NO_CLONES)\n"
            f'#define SMIC_TARGET __attribute__((target("{isa}")))\n'
            "#else\n#define SMIC_TARGET\n#endif\n")


def lane_c(functions: list[ca.Function], prefix_banner: str = "", widths=WIDTHS,
           clones: bool = True) -> tuple[str, str]:
    """C source and header of the lane forms of ``functions`` at each of ``widths``.

    Parameters
    ----------
    functions : list of casadi.Function
        SX functions with their final (symbol) names, exactly as given to CasADi's code
        generator for the scalar C.
    widths : sequence of int
        Lane widths, each one of :data:`WIDTHS`.
    clones : bool
        Each width for its instruction set by a ``target`` attribute (the built-ins: width 8
        AVX-512F, 4 AVX2, 2 the baseline); False: for the flags the file is compiled with
        (``smic.compile.LANE_TARGET_FLAGS``; user models).

    Returns
    -------
    (str, str)
        The C text and the header text.
    """
    c = [prefix_banner, _PRELUDE]
    h = [prefix_banner, "#ifdef __cplusplus\nextern \"C\" {\n#endif"]
    bad = [w for w in widths if w not in WIDTHS]
    if bad or not widths:
        raise ValueError(f"widths = {list(widths)!r}: expected one or more of {list(WIDTHS)}")
    for width in widths:
        c.append(_WIDTH_MACROS.format(W=width, splat=", ".join(["(c)"] * width)))
        c.append(_target(width, clones))
        c.append(vmath.vector_c(width))
        for fn in functions:
            sym = lane_symbol(fn.name(), width)
            nw = fn.sz_w()
            body = _body(fn, width)
            sig = f"int {sym}(const double** arg, double** res, int* iw, double* w, int mem)"
            c += [f"/* lane form ({width} runs per call) of {fn.name()}: {fn.n_instructions()} "
                  "SX instructions */", "SMIC_TARGET " + sig + " {",
                  "  (void)iw; (void)w; (void)mem;"]
            if nw:
                c.append("  SMIC_V " + ", ".join(f"w{j}" for j in range(nw)) + ";")
            c += ["  " + s for s in body] + ["  return 0;", "}", ""]
            c += [f"int {sym}_work(int* sz_arg, int* sz_res, int* sz_iw, int* sz_w) {{",
                  f"  if (sz_arg) *sz_arg = {fn.n_in()};", f"  if (sz_res) *sz_res = {fn.n_out()};",
                  "  if (sz_iw) *sz_iw = 0;", "  if (sz_w) *sz_w = 0;", "  return 0;", "}", ""]
            h += [sig + ";",
                  f"int {sym}_work(int* sz_arg, int* sz_res, int* sz_iw, int* sz_w);"]
    h.append("#ifdef __cplusplus\n}\n#endif\n")
    return "\n".join(c), "\n".join(h)
