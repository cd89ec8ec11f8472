"""smic_codegen.vmath: the sin / cos of the scalar generated C and the lane forms.

Accuracy: < 1 ulp against a reference with 11 more bits (NumPy's long double ``sinl`` /
``cosl``) over |x| <= 2^16 (uniform on several scales, near the multiples of pi/2, tiny and
subnormal arguments); beyond, and for inf / NaN, the libm itself.  fmin / fmax: C99's rule with
glibc's tie (``y``).  A mutated kernel constant is shown to fail the accuracy check.  The lane
forms equal these scalar functions bit for bit (tests/test_lanes.py, every width).
"""

from __future__ import annotations

import ctypes
import subprocess

import numpy as np
import pytest

from smic_codegen import vmath

_WRAP = r"""
#include <math.h>
%s
void v_sin(const double* x, double* y, int n) { for (int i = 0; i < n; ++i) y[i] = smic_sin(x[i]); }
void v_cos(const double* x, double* y, int n) { for (int i = 0; i < n; ++i) y[i] = smic_cos(x[i]); }
void v_fmin(const double* x, const double* y, double* z, int n) {
  for (int i = 0; i < n; ++i) z[i] = smic_fmin(x[i], y[i]);
}
void v_fmax(const double* x, const double* y, double* z, int n) {
  for (int i = 0; i < n; ++i) z[i] = smic_fmax(x[i], y[i]);
}
"""


def _lib(tmp_path, text):
    from smic.compile import C_FLAGS

    src = tmp_path / f"vm{len(list(tmp_path.glob('*.c')))}.c"
    src.write_text(_WRAP % text)
    so = src.with_suffix(".so")
    subprocess.run(["cc", *C_FLAGS, "-fPIC", "-shared", str(src), "-o", str(so), "-lm"],
                   check=True)
    return ctypes.CDLL(str(so))


def _call(lib, name, *arrays):
    dp = ctypes.POINTER(ctypes.c_double)
    arrays = [np.ascontiguousarray(a, dtype=float) for a in arrays]
    out = np.empty_like(arrays[0])
    getattr(lib, name)(*[a.ctypes.data_as(dp) for a in arrays], out.ctypes.data_as(dp),
                       ctypes.c_int(out.size))
    return out


def _arguments():
    rng = np.random.default_rng(11)
    k = np.arange(-2000, 2001)
    near = np.concatenate([np.nextafter(k * (np.pi / 2), np.inf), k * (np.pi / 2),
                           np.nextafter(k * (np.pi / 2), -np.inf)])
    return np.concatenate([rng.uniform(-np.pi / 4, np.pi / 4, 200_000),
                           rng.uniform(-10, 10, 200_000), rng.uniform(-1e3, 1e3, 100_000),
                           rng.uniform(-vmath.TRIG_MAX, vmath.TRIG_MAX, 100_000), near,
                           [0.0, -0.0, 1e-300, -5e-324, 1e-9, vmath.TRIG_MAX, -vmath.TRIG_MAX]])


def _ulps(y, ref):
    """|y - ref| in ulps of the double nearest ref (ref in long double)."""
    r = ref.astype(float)
    ulp = np.spacing(np.abs(r))
    return np.abs((y.astype(np.longdouble) - ref) / ulp.astype(np.longdouble)).astype(float)


def _max_ulps(lib):
    x = _arguments()
    xl = x.astype(np.longdouble)
    return max(float(np.max(_ulps(_call(lib, "v_sin", x), np.sin(xl)))),
               float(np.max(_ulps(_call(lib, "v_cos", x), np.cos(xl)))))


@pytest.mark.skipif(np.finfo(np.longdouble).nmant < 63,
                    reason="needs an 80-bit long double reference (x86)")
def test_sin_cos_within_one_ulp_and_a_wrong_constant_fails(tmp_path):
    lib = _lib(tmp_path, vmath.scalar_c())
    worst = _max_ulps(lib)
    print(f"smic_sin / smic_cos: max error {worst:.3f} ulp")
    assert worst < 1.0, worst
    # signs of zero, the libm beyond the reduction's range, inf and NaN
    x = np.array([0.0, -0.0, 1e6, -3e9, np.inf, -np.inf, np.nan])
    s, c = _call(lib, "v_sin", x), _call(lib, "v_cos", x)
    np.testing.assert_array_equal(np.signbit(s[:2]), [False, True])
    np.testing.assert_array_equal(c[:2], [1.0, 1.0])
    np.testing.assert_array_equal(s[2:4], np.sin(x[2:4]))
    np.testing.assert_array_equal(c[2:4], np.cos(x[2:4]))
    assert np.all(np.isnan(s[4:])) and np.all(np.isnan(c[4:]))
    # the check can fail: one kernel coefficient off in its last digits
    bad = vmath.scalar_c().replace("#define SMIC_S3 -0x1.a01a019c161d5p-13",
                                   "#define SMIC_S3 -0x1.a01a019000000p-13")
    assert bad != vmath.scalar_c()
    assert _max_ulps(_lib(tmp_path, bad)) > 1.0
    # ... and the long reduction is needed: the short one alone fails next to multiples of pi/2
    short = vmath.scalar_c().replace("fabs(y0) >= fabs(x) * 0x1p-16", "1")
    assert short != vmath.scalar_c()
    assert _max_ulps(_lib(tmp_path, short)) > 1.0


def test_fmin_fmax_follow_c99_with_the_tie_to_y(tmp_path):
    lib = _lib(tmp_path, vmath.scalar_c())
    v = np.array([0.0, -0.0, np.nan, 1.0, -np.inf])
    x, y = np.repeat(v, v.size), np.tile(v, v.size)
    for name, pick in (("v_fmin", np.less), ("v_fmax", np.greater)):
        got = _call(lib, name, x, y)
        want = np.where(np.isnan(y), x, np.where(pick(x, y), x, y))
        np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))


def test_the_scalar_c_calls_them():
    text = ("#include <math.h>\ncasadi_real casadi_fmin(casadi_real x, casadi_real y) {\n"
            "  return fmin(x, y);\n}\nvoid f(void) { a1=sin(a0); a2=cos(a0); a3=asin(a0); "
            "a4=casadi_fmin(a1,a2); }\n")
    out = vmath.use_in_scalar_c(text)
    body = out.split("#endif\n")[-1]
    assert "a1=smic_sin(a0); a2=smic_cos(a0); a3=asin(a0);" in body
    assert "return smic_fmin(x, y);" in body
    with pytest.raises(ValueError, match="math.h"):
        vmath.use_in_scalar_c("int f(void);")
