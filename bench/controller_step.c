/* One exported controller step next to one closed-loop RK4 step of the same model, in one
 * process, alternately (bench/controller_step.py compiles this against an export with harness).
 * CTRL is the export's prefix and CTRL_UPPER its macro prefix (-DCTRL=smic_ctrl_model1
 * -DCTRL_UPPER=SMIC_CTRL_MODEL1). Prints "<ctrl ns> <rk4 ns>" medians
 * of thread CPU time. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
/* harness.c (its headers, parameters and plant call), included so the closed-loop step timed
 * is exactly the harness's */
#define main harness_main
#include "harness.c"
#undef main

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int cmp(const void* a, const void* b) {
  const double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

int main(int argc, char** argv) {
  const int reps = argc > 1 ? atoi(argv[1]) : 15, n = argc > 2 ? atoi(argv[2]) : 2000;
  double x[NX], xs[NX], k1[NX], k2[NX], k3[NX], k4[NX], f_env[CAT(CTRL_UPPER, _DIM_EE)];
  double tc[64], tp[64], z0[CAT(CTRL_UPPER, _NZ)], sink = 0.0;
  int r, i, j;
  CAT(CTRL, _init)(&ctrl, NULL);
  memset(x, 0, sizeof(x));
  memcpy(x, x0, sizeof(x0));
  contact(x, f_env);
  CAT(CTRL, _step)(0.0, x, x + NQ, f_env, &ctrl, hold + 1);
  memcpy(z0, ctrl.z, sizeof(z0));
  hold[0] = 1.0;
  for (r = 0; r < reps && r < 64; ++r) {
    double t0 = now();
    for (j = 0; j < n; ++j) {
      contact(x, f_env);  /* the measurement is part of a deployed step too */
      CAT(CTRL, _step)(0.0, x, x + NQ, f_env, &ctrl, hold + 1);
      sink += hold[1];
      memcpy(ctrl.z, z0, sizeof(z0));  /* every step from the same state: no drift */
    }
    tc[r] = (now() - t0) / n;
    t0 = now();
    for (j = 0; j < n; ++j) {
      const double h = dt;
      rhs(0.0, x, k1);
      for (i = 0; i < NX; ++i) xs[i] = x[i] + (0.5 * h) * k1[i];
      rhs(0.5 * h, xs, k2);
      for (i = 0; i < NX; ++i) xs[i] = x[i] + (0.5 * h) * k2[i];
      rhs(0.5 * h, xs, k3);
      for (i = 0; i < NX; ++i) xs[i] = x[i] + h * k3[i];
      rhs(h, xs, k4);
      for (i = 0; i < NX; ++i) sink += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    tp[r] = (now() - t0) / n;
  }
  if (reps > 64) r = 64;
  qsort(tc, r, sizeof(double), cmp);
  qsort(tp, r, sizeof(double), cmp);
  printf("%.1f %.1f %g\n", 1e9 * tc[r / 2], 1e9 * tp[r / 2], sink == 12345.0);
  return 0;
}
