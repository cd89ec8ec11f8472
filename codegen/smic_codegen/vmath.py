"""One implementation of the closed loop's math functions for the scalar C and the lane forms.

The lane forms (:mod:`smic_codegen.lanes`) evaluate W runs per call with vector instructions.
``+ - * / sqrt`` are IEEE-exact element-wise, but ``sin`` and ``cos`` have no vector form in
libm that equals the scalar libm bit for bit, and calling the scalar libm per lane costs a
function call per lane and the spill of every live vector register around it.  So both the
scalar generated C (every file :func:`smic_codegen.emit._generate_c` writes: the hot and the
terms files, the exported controller and its plant) and the lane forms call the functions
written here, from ONE template (:data:`_TRIG`) instantiated for ``double`` and for each lane
vector type: the same IEEE operations in the same order, so the same bits.  Only the selects
(quadrant, out-of-range fallback) are spelled per type, and they select, never compute.

``smic_sin`` / ``smic_cos``: the argument reduction ``r = x - n pi/2`` as a double-double,
FreeBSD's ``e_rem_pio2.c`` way: one step with ``pi/2`` in two pieces (86 bits) where ``r``
keeps 16 bits of ``x``'s magnitude (every argument of a robot's joint angles but those next to
a multiple of pi/2), else ``pi/2`` in four pieces (the three products with the 33-bit pieces
exact for ``|n| < 2^20``; TwoSum of each subtraction); the choice depends on ``x`` alone, so
scalar and lanes take the same (the short step shortens every stage function's critical
path).  Then the polynomial kernels of FreeBSD's
``k_sin.c`` / ``k_cos.c`` (fdlibm, Sun Microsystems, freely redistributable) on ``[-pi/4,
pi/4]`` with the tail.  For ``|x| > SMIC_TRIG_MAX`` (2^16 rad) and NaN the scalar libm is
called (per lane in the lane forms): there is one rule for both.  Accuracy against a
correctly rounded reference, checked by ``tests/codegen/test_vmath.py``: < 1 ulp over
``|x| <= 2^16`` (measured maximum in ``docs/reference/conventions.md``).

``smic_fmin`` / ``smic_fmax``: C99 ``fmin`` / ``fmax`` spelled out — the other argument if one
is NaN, else ``x < y ? x : y`` (on a tie, also of ``-0.0`` and ``+0.0``, ``y``), which is what
glibc's x86-64 ``fmin`` returns; written here so that the rule does not depend on the libm.

No FMA contraction: the lane file and the stage units' instruction-set tiers
(:data:`smic_codegen.sources.ISA_FLAGS`) are compiled with ``-ffp-contract=off``; the baseline
scalar files have no FMA to contract to (a build that contracted would differ from the others:
``tests/test_isa.py`` shows it).
"""

from __future__ import annotations

import re

#: |x| above which sin / cos call the libm (the exact reduction needs |x 2/pi| < 2^20)
TRIG_MAX = 65536.0

_CONSTANTS = r"""
/* vectors never cross a call: every vector function inlines into its caller, and carries the
   caller's instruction set (SMIC_TARGET, smic_codegen.lanes): else GCC would lower its vector
   operations for the default target before inlining them */
#define SMIC_VINLINE static inline __attribute__((always_inline))
#define SMIC_TRIG_MAX 0x1p16
#define SMIC_INVPIO2 0x1.45f306dc9c883p-1
#define SMIC_TOINT 0x1.8p52
#define SMIC_PIO2_1 0x1.921fb54400000p+0
#define SMIC_PIO2_1T 0x1.0b4611a626331p-34
#define SMIC_PIO2_2 0x1.0b4611a600000p-34
#define SMIC_PIO2_3 0x1.3198a2e000000p-69
#define SMIC_PIO2_3T 0x1.b839a252049c1p-104
#define SMIC_S1 -0x1.5555555555549p-3
#define SMIC_S2 0x1.111111110f8a6p-7
#define SMIC_S3 -0x1.a01a019c161d5p-13
#define SMIC_S4 0x1.71de357b1fe7dp-19
#define SMIC_S5 -0x1.ae5e68a2b9cebp-26
#define SMIC_S6 0x1.5d93a5acfd57cp-33
#define SMIC_C1 0x1.555555555554cp-5
#define SMIC_C2 -0x1.6c16c16c15177p-10
#define SMIC_C3 0x1.a01a019cb1590p-16
#define SMIC_C4 -0x1.27e4f809c52adp-22
#define SMIC_C5 0x1.1ee9ebdb4b1c4p-29
#define SMIC_C6 -0x1.8fae9be8838d4p-37
"""

# THE arithmetic of sin and cos, for any type T (double or a lane vector of doubles); {S} is
# the name suffix, {T} the type, {QUAD} sets `q` (the quadrant n mod 4 of `big`, per type).
_TRIG = r"""
/* the long reduction, valid for every |n| < 2^20: r = x - n pi/2 as y0 + y1 with pi/2 in four
   pieces (the products with the 33-bit pieces exact, TwoSum of each subtraction) */
{INLINE} void smic_reduce_long{S}({T} x, {T} fn, {T}* r0, {T}* r1) {{
  const {T} a = x - fn * SMIC_PIO2_1;              /* exact (Sterbenz) */
  const {T} b = fn * SMIC_PIO2_2;                  /* exact */
  const {T} s1 = a - b;                            /* TwoSum(a, -b) */
  const {T} b1 = s1 - a;
  const {T} e1 = (a - (s1 - b1)) - (b + b1);
  const {T} c = fn * SMIC_PIO2_3;                  /* exact */
  const {T} s2 = s1 - c;                           /* TwoSum(s1, -c) */
  const {T} c1 = s2 - s1;
  const {T} e2 = (s1 - (s2 - c1)) - (c + c1);
  const {T} tail = (e1 + e2) - fn * SMIC_PIO2_3T;
  *r0 = s2 + tail;                                 /* Fast2Sum(s2, tail) */
  *r1 = tail - (*r0 - s2);
}}
/* r = x - n pi/2 (n = rint(x 2/pi)) as y0 + y1, then ks ~ sin r, kc ~ cos r.  The reduction
   is FreeBSD's e_rem_pio2.c: one step with pi/2 = PIO2_1 + PIO2_1T (86 bits; error about
   |n| 2^-86) where r keeps at least 16 bits of x's magnitude, else the long one.  Which one
   depends on x alone, so every type takes the same for the same x: the same bits. */
{INLINE} {T} smic_trig_k{S}({T} x, {T}* kc, {Q}* q) {{
  const {T} big = x * SMIC_INVPIO2 + SMIC_TOINT;  /* n in the low mantissa bits */
  const {T} fn = big - SMIC_TOINT;
  {QUAD}
  const {T} a = x - fn * SMIC_PIO2_1;              /* exact (Sterbenz) */
  const {T} t1 = fn * SMIC_PIO2_1T;
  {T} y0 = a - t1;
  {T} y1 = (a - y0) - t1;
  {LONG}
  /* FreeBSD k_sin.c (iy = 1) and k_cos.c */
  const {T} z = y0 * y0;
  const {T} w = z * z;
  const {T} rs = SMIC_S2 + z * (SMIC_S3 + z * SMIC_S4) + z * w * (SMIC_S5 + z * SMIC_S6);
  const {T} v = z * y0;
  const {T} ks = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * SMIC_S1);
  const {T} rc = z * (SMIC_C1 + z * (SMIC_C2 + z * SMIC_C3)) +
                 w * w * (SMIC_C4 + z * (SMIC_C5 + z * SMIC_C6));
  const {T} hz = 0.5 * z;
  const {T} wc = 1.0 - hz;
  *kc = wc + (((1.0 - wc) - hz) + (z * rc - y0 * y1));
  return ks;
}}
"""

_SCALAR = r"""
#ifndef SMIC_VMATH_SCALAR
#define SMIC_VMATH_SCALAR
/* smic_codegen.vmath: sin, cos, fmin, fmax, the same operations as the lane forms' */
#include <string.h>
/* always inlined: sin and cos of one angle then share one reduction (CSE), and no call
   clobbers the caller's vector registers in the middle of a stage function */
#if defined(__GNUC__)
#define SMIC_SINLINE static inline __attribute__((always_inline))
#else
#define SMIC_SINLINE static inline
#endif
""" + _CONSTANTS + _TRIG.format(
    S="", T="double", Q="int", INLINE="SMIC_SINLINE",
    QUAD="{ long long bits_; memcpy(&bits_, &big, sizeof bits_); *q = (int)(bits_ & 3); }",
    LONG="if (!(fabs(y0) >= fabs(x) * 0x1p-16)) smic_reduce_long(x, fn, &y0, &y1);") + r"""
SMIC_SINLINE double smic_sin(double x) {
  double kc;
  int q;
  const double ks = smic_trig_k(x, &kc, &q);
  const double s = (q & 1) ? kc : ks;
  if (!(fabs(x) <= SMIC_TRIG_MAX)) return sin(x);
  if (x == 0.0) return x;  /* sin(-0) = -0 (the reduction's sum gives +0) */
  return (q & 2) ? -s : s;
}
SMIC_SINLINE double smic_cos(double x) {
  double kc;
  int q;
  const double ks = smic_trig_k(x, &kc, &q);
  const double c = (q & 1) ? ks : kc;
  if (!(fabs(x) <= SMIC_TRIG_MAX)) return cos(x);
  return ((q + 1) & 2) ? -c : c;
}
static inline double smic_fmin(double x, double y) { return y != y ? x : (x < y ? x : y); }
static inline double smic_fmax(double x, double y) { return y != y ? x : (x > y ? x : y); }
#endif
"""

_VECTOR = r"""
/* lane width {W}: smic_codegen.vmath's template on smic_v{W} */
SMIC_VINLINE SMIC_TARGET smic_v{W} smic_sel{W}(smic_m{W} m, smic_v{W} a, smic_v{W} b) {{
  return (smic_v{W})(((smic_m{W})a & m) | ((smic_m{W})b & ~m));
}}
SMIC_VINLINE SMIC_TARGET int smic_any{W}(smic_m{W} m) {{
  long long acc = 0;
  for (int l = 0; l < {W}; ++l) acc |= m[l];
  return acc != 0;
}}
/* the libm for the lanes out of range (arrays, not vectors: no vector ABI between a lane
   function's instruction set and this one's) */
__attribute__((noinline, cold)) static void smic_libm{W}(const double* x, double* y,
                                                        int cosine) {{
  for (int l = 0; l < {W}; ++l)
    if (!(fabs(x[l]) <= SMIC_TRIG_MAX)) y[l] = cosine ? cos(x[l]) : sin(x[l]);
}}
SMIC_VINLINE SMIC_TARGET smic_v{W} smic_fix{W}(smic_v{W} x, smic_v{W} y, int cosine) {{
  double xa[{W}], ya[{W}];
  memcpy(xa, &x, sizeof xa);
  memcpy(ya, &y, sizeof ya);
  smic_libm{W}(xa, ya, cosine);
  memcpy(&y, ya, sizeof ya);
  return y;
}}
{TRIG}
SMIC_VINLINE SMIC_TARGET smic_v{W} smic_sin_v{W}(smic_v{W} x) {{
  smic_v{W} kc;
  smic_m{W} q;
  const smic_v{W} ks = smic_trig_k_v{W}(x, &kc, &q);
  const smic_v{W} s = smic_sel{W}((q & 1) != 0, kc, ks);
  smic_v{W} y = smic_sel{W}(x == 0.0, x, smic_sel{W}((q & 2) != 0, -s, s));
  const smic_m{W} bad = ~(smic_fabs_v{W}(x) <= SMIC_TRIG_MAX);
  if (__builtin_expect(smic_any{W}(bad), 0)) y = smic_fix{W}(x, y, 0);
  return y;
}}
SMIC_VINLINE SMIC_TARGET smic_v{W} smic_cos_v{W}(smic_v{W} x) {{
  smic_v{W} kc;
  smic_m{W} q;
  const smic_v{W} ks = smic_trig_k_v{W}(x, &kc, &q);
  const smic_v{W} c = smic_sel{W}((q & 1) != 0, ks, kc);
  smic_v{W} y = smic_sel{W}(((q + 1) & 2) != 0, -c, c);
  const smic_m{W} bad = ~(smic_fabs_v{W}(x) <= SMIC_TRIG_MAX);
  if (__builtin_expect(smic_any{W}(bad), 0)) y = smic_fix{W}(x, y, 1);
  return y;
}}
SMIC_VINLINE SMIC_TARGET smic_v{W} smic_fmin_v{W}(smic_v{W} x, smic_v{W} y) {{
  return smic_sel{W}((x < y) | (y != y), x, y);
}}
SMIC_VINLINE SMIC_TARGET smic_v{W} smic_fmax_v{W}(smic_v{W} x, smic_v{W} y) {{
  return smic_sel{W}((x > y) | (y != y), x, y);
}}
"""

_FABS = r"""
SMIC_VINLINE SMIC_TARGET smic_v{W} smic_fabs_v{W}(smic_v{W} x) {{
  return (smic_v{W})((smic_m{W})x & ~(smic_m{W})((smic_v{W}){{{zeros}}}));
}}
"""


def scalar_c() -> str:
    """The C99 text of ``smic_sin``, ``smic_cos``, ``smic_fmin``, ``smic_fmax`` (after
    ``<math.h>``; static inline, so every generated file carries its own copy)."""
    return _SCALAR


def vector_c(width: int) -> str:
    """The lane forms' ``smic_{sin,cos,fmin,fmax,fabs}_v<width>`` (GCC/Clang vectors
    ``smic_v<width>`` / ``smic_m<width>`` of the lane prelude; ``SMIC_TARGET`` defined)."""
    trig = _TRIG.format(S=f"_v{width}", T=f"smic_v{width}", Q=f"smic_m{width}",
                        INLINE="SMIC_VINLINE SMIC_TARGET",
                        QUAD=f"*q = (smic_m{width})big & 3;",
                        LONG=(f"const smic_m{width} far_ = ~(smic_fabs_v{width}(y0) >= "
                              f"smic_fabs_v{width}(x) * 0x1p-16);\n"
                              f"  if (smic_any{width}(far_)) {{\n"
                              f"    smic_v{width} l0_, l1_;\n"
                              f"    smic_reduce_long_v{width}(x, fn, &l0_, &l1_);\n"
                              f"    y0 = smic_sel{width}(far_, l0_, y0);\n"
                              f"    y1 = smic_sel{width}(far_, l1_, y1);\n"
                              f"  }}"))
    fabs = _FABS.format(W=width, zeros=", ".join(["-0.0"] * width))
    return fabs + _VECTOR.format(W=width, TRIG=trig)


def vector_constants() -> str:
    """The constants :func:`vector_c` uses (once per lane file)."""
    return _CONSTANTS


# CasADi's scalar C: `sin(` / `cos(` calls in the function bodies and the C99 branch of its
# casadi_fmin / casadi_fmax helpers
_CALL = re.compile(r"(?<![A-Za-z0-9_.])(sin|cos)\(")
_HELPERS = ("return fmin(x, y);", "return fmax(x, y);")


def use_in_scalar_c(c_text: str) -> str:
    """CasADi's generated C with ``sin``, ``cos``, ``fmin``, ``fmax`` replaced by this module's
    (its text inserted after ``#include <math.h>``).

    Raises
    ------
    ValueError
        If the C has no ``#include <math.h>`` to insert after (a CasADi version that writes
        its C differently: the lanes would no longer equal the scalar code).
    """
    include = "#include <math.h>\n"
    if include not in c_text:
        raise ValueError("CasADi's C has no '#include <math.h>': smic_codegen.vmath cannot "
                         "insert its math functions (update vmath.use_in_scalar_c)")
    head, body = c_text.split(include, 1)
    body = _CALL.sub(lambda m: f"smic_{m.group(1)}(", body)
    for h in _HELPERS:
        body = body.replace(h, h.replace("return f", "return smic_f"))
    return head + include + _SCALAR + body
