/* fuzz.c -- the exported controller under hostile parameter and memory writes.
 *
 * Not part of the export.  Built and run by quadsym_codegen.fuzz (python -m
 * quadsym_codegen.fuzz), under AddressSanitizer and UndefinedBehaviorSanitizer:
 *     cc -DQS_PREFIX=quadsym -DQS_PREFIX_UPPER=QUADSYM -DQS_HEADER='"quadsym_ctrl.h"'
 *        -fsanitize=address,undefined,float-divide-by-zero -I<export> fuzz.c <export>/<prefix>_ctrl*.c
 *     fuzz STEPS SEED
 *
 * Every step either writes hostile values into the parameters (random bit patterns,
 * +-1e+-300, NaN, +-Inf, subnormals, -0, 0, a good value scaled by 1e+-k; one to three
 * fields at once), or into the memory (a stray write), or the state, or restores the
 * good parameters, and then calls the step with a good or a bad state.  It checks the
 * header's promises after every call:
 *   - every rotor_speed[i] is finite, >= 0, not -0, and <= omega_max of the parameters
 *     the controller has accepted (params_accepted, valid since the first acceptance);
 *   - after good parameters and a good state return, at most one step is rejected
 *     (no latch): the run's longest such streak is reported and must be <= 1.
 * Prints one line of counts, "key=value ..."; exits 0 when every check held, 1 if not.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include QS_HEADER

#define QS_CAT2(a, b) a##b
#define QS_CAT(a, b) QS_CAT2(a, b)
#define QS(name) QS_CAT(QS_PREFIX, name)
#define QSU(name) QS_CAT(QS_PREFIX_UPPER, name)

typedef QS(_real) qs_real;
typedef QS(_ctrl_params_t) qs_params;

#define NPARAM ((int)(sizeof(qs_params) / sizeof(qs_real)))

static uint64_t rng_state;

static uint64_t next_u64(void) {          /* xorshift64* */
  rng_state ^= rng_state >> 12;
  rng_state ^= rng_state << 25;
  rng_state ^= rng_state >> 27;
  return rng_state * UINT64_C(2685821657736338717);
}

static double uniform(void) { return (double)(next_u64() >> 11) * (1.0 / 9007199254740992.0); }

static qs_real hostile(qs_real good) {
  uint64_t bits;
  double d;
  float f;
  switch (next_u64() % 12u) {
    case 0: return (qs_real)NAN;
    case 1: return (qs_real)INFINITY;
    case 2: return (qs_real)-INFINITY;
    case 3: return (qs_real)-0.0;
    case 4: return (qs_real)0.0;
    case 5: return (qs_real)((next_u64() & 1u) ? 1e300 : -1e300);
    case 6: return (qs_real)((next_u64() & 1u) ? 4.9e-324 : 1e-310);   /* subnormal (0 in float) */
    case 7: return (qs_real)(good * pow(10.0, (double)(next_u64() % 600u) - 300.0));
    case 8: return (qs_real)(-good);
    case 9: return (qs_real)(good * (1.0 + 0.01 * (uniform() - 0.5)));
    case 10:
      if (sizeof(qs_real) == sizeof(double)) { bits = next_u64(); memcpy(&d, &bits, sizeof d); return (qs_real)d; }
      bits = next_u64(); { uint32_t b32 = (uint32_t)bits; memcpy(&f, &b32, sizeof f); } return (qs_real)f;
    default: return (qs_real)(good * (double)(next_u64() % 1000u) / 10.0);
  }
}

/* A good state: near the reference, moderate speed, any attitude, moderate rates. */
static void good_state(qs_real x[QSU(_CTRL_NX)], qs_real r[QSU(_CTRL_NREF)]) {
  double q[4], n = 0.0;
  int i;
  for (i = 0; i < 3; ++i) x[i] = (qs_real)(4.0 * (uniform() - 0.5));
  for (i = 3; i < 6; ++i) x[i] = (qs_real)(2.0 * (uniform() - 0.5));
  for (i = 0; i < 4; ++i) { q[i] = uniform() - 0.5; n += q[i] * q[i]; }
  n = sqrt(n);
  for (i = 0; i < 4; ++i) x[6 + i] = (qs_real)(q[i] / n);
  for (i = 10; i < 13; ++i) x[i] = (qs_real)(6.0 * (uniform() - 0.5));
  for (i = 0; i < 3; ++i) r[i] = (qs_real)(4.0 * (uniform() - 0.5));
}

int main(int argc, char **argv) {
  QS(_ctrl_t) c;
  qs_params good;
  qs_real x[QSU(_CTRL_NX)], r[QSU(_CTRL_NREF)], w[QSU(_CTRL_NU)];
  long steps, k, n_rc[8] = {0}, violations = 0, n_param_writes = 0, n_mem_writes = 0;
  long n_state_bad = 0, streak = 0, worst_streak = 0, good_steps = 0;
  int params_good = 1, ever_accepted = 0, i, rc;
  if (argc != 3) { fprintf(stderr, "usage: fuzz STEPS SEED\n"); return 2; }
  steps = strtol(argv[1], NULL, 10);
  rng_state = (uint64_t)strtoull(argv[2], NULL, 10) * UINT64_C(0x9E3779B97F4A7C15) + 1u;
  QS(_ctrl_init)(&c);
  good = c.params;
  for (k = 0; k < steps; ++k) {
    double u = uniform();
    int state_ok = 1;
    qs_real *p = (qs_real *)(void *)&c.params;
    if (u < 0.02) {                         /* one to three hostile parameter writes */
      int n = 1 + (int)(next_u64() % 3u);
      for (i = 0; i < n; ++i) {
        int j = (int)(next_u64() % (uint64_t)NPARAM);
        p[j] = hostile(((qs_real *)(void *)&good)[j]);
      }
      params_good = 0;
      n_param_writes++;
    } else if (u < 0.03) {                  /* good parameters return */
      c.params = good;
      params_good = 1;
    } else if (u < 0.035) {                 /* a stray write into the memory */
      int j = (int)(next_u64() % (uint64_t)QSU(_CTRL_NMEM));
      c.mem[j] = hostile(c.mem[j] != (qs_real)0 ? c.mem[j] : (qs_real)1);
      n_mem_writes++;
    }
    good_state(x, r);
    if (uniform() < 0.01) {                 /* a bad state */
      x[(int)(next_u64() % (uint64_t)QSU(_CTRL_NX))] = hostile((qs_real)1);
      state_ok = 0;
      n_state_bad++;
    }
    for (i = 0; i < QSU(_CTRL_NU); ++i) w[i] = (qs_real)-12345;
    rc = QS(_ctrl_step)(&c, x, r, w);
    if (rc >= 0 && rc < 8) n_rc[rc]++;
    if (rc == QSU(_CTRL_OK)) ever_accepted = 1;
    for (i = 0; i < QSU(_CTRL_NU); ++i) {
      /* the output bound: the accepted omega_max (the safe output is the accepted
         omega_min, below it); before any acceptance the safe output is 0 */
      qs_real top = ever_accepted ? c.params_accepted.omega_max : (qs_real)0;
      if (!(w[i] >= (qs_real)0 && w[i] <= top) || signbit(w[i])) {
        if (violations < 10)
          fprintf(stderr, "step %ld: rc %d rotor_speed[%d] = %.17g (accepted omega_max %.17g)\n",
                  k, rc, i, (double)w[i], (double)top);
        violations++;
      }
    }
    if (params_good && state_ok) {
      good_steps++;
      streak = rc == QSU(_CTRL_OK) ? 0 : streak + 1;
      if (streak > worst_streak) worst_streak = streak;
      if (streak > 1 && violations < 10) {
        fprintf(stderr, "step %ld: rc %d with good parameters and state (%ld in a row)\n",
                k, rc, streak);
        violations++;
      }
    } else {
      streak = 0;
    }
  }
  printf("steps=%ld good_steps=%ld param_writes=%ld mem_writes=%ld bad_states=%ld "
         "worst_latch=%ld mem_resets=%lu violations=%ld",
         steps, good_steps, n_param_writes, n_mem_writes, n_state_bad, worst_streak,
         (unsigned long)c.n_mem_resets, violations);
  for (i = 0; i < 8; ++i) printf(" rc%d=%ld", i, n_rc[i]);
  printf("\n");
  return violations == 0 && worst_streak <= 1 ? 0 : 1;
}
