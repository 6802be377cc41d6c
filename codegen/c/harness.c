/* harness.c -- drives <prefix>_ctrl_step over arrays, for the Python tests and the benchmark.
 *
 * Not part of the export.  Compiled together with an export:
 *     cc -DQS_PREFIX=quadsym -DQS_HEADER='"quadsym_ctrl.h"' -I<export> harness.c ...
 * Every step goes through the public API exactly as firmware would call it.
 */
#define _POSIX_C_SOURCE 199309L
#include <stddef.h>
#include <time.h>

#include QS_HEADER
#include QS_CASADI_HEADER

#define QS_CAT2(a, b) a##b
#define QS_CAT(a, b) QS_CAT2(a, b)
#define QS(name) QS_CAT(QS_PREFIX, name)

typedef QS(_real) qs_real;
typedef QS(_ctrl_t) qs_ctrl;

/* Size of the struct, so Python can check its mirror of the layout. */
size_t qs_harness_sizeof_ctrl(void) { return sizeof(qs_ctrl); }
size_t qs_harness_offsetof_mem(void) { return offsetof(qs_ctrl, mem); }
size_t qs_harness_offsetof_aux(void) { return offsetof(qs_ctrl, aux); }
size_t qs_harness_offsetof_status(void) { return offsetof(qs_ctrl, last_status); }
size_t qs_harness_offsetof_derived(void) { return offsetof(qs_ctrl, derived); }
size_t qs_harness_offsetof_omega_stop(void) { return offsetof(qs_ctrl, omega_stop); }

/* n steps with the memory carried in c: states (n x NX), refs (n x NREF) row-major;
 * writes rotor speeds (n x NU), memory after each step (n x NMEM, may be NULL),
 * diagnostics (n x NAUX, may be NULL) and return codes (n). */
void qs_harness_run(qs_ctrl *c, const qs_real *states, const qs_real *refs, long n,
                    qs_real *w, qs_real *mem, qs_real *aux, int *rc) {
  long k;
  int i;
  for (k = 0; k < n; ++k) {
    rc[k] = QS(_ctrl_step)(c, states + k * QS_CAT(QS_PREFIX_UPPER, _CTRL_NX),
                           refs + k * QS_CAT(QS_PREFIX_UPPER, _CTRL_NREF),
                           w + k * QS_CAT(QS_PREFIX_UPPER, _CTRL_NU));
    if (mem != NULL)
      for (i = 0; i < QS_CAT(QS_PREFIX_UPPER, _CTRL_NMEM); ++i)
        mem[k * QS_CAT(QS_PREFIX_UPPER, _CTRL_NMEM) + i] = c->mem[i];
    if (aux != NULL)
      for (i = 0; i < QS_CAT(QS_PREFIX_UPPER, _CTRL_NAUX); ++i)
        aux[k * QS_CAT(QS_PREFIX_UPPER, _CTRL_NAUX) + i] = c->aux[i];
  }
}

/* Benchmark: n_steps calls cycling over n_inputs inputs (memory carried); returns
 * nanoseconds per step (CLOCK_MONOTONIC) and leaves the last rotor speeds in w_out. */
double qs_harness_bench(qs_ctrl *c, const qs_real *states, const qs_real *refs, long n_inputs,
                        long n_steps, qs_real *w_out) {
  struct timespec t0, t1;
  long k, j = 0;
  volatile int sink = 0;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (k = 0; k < n_steps; ++k) {
    sink += QS(_ctrl_step)(c, states + j * QS_CAT(QS_PREFIX_UPPER, _CTRL_NX),
                           refs + j * QS_CAT(QS_PREFIX_UPPER, _CTRL_NREF), w_out);
    if (++j == n_inputs) j = 0;
  }
  clock_gettime(CLOCK_MONOTONIC, &t1);
  (void)sink;
  return ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec))
         / (double)n_steps;
}

/* The generated CasADi step alone (no input checks, no copies), on the same inputs with
 * the parameter-only terms computed once from theta beforehand: the cost of the
 * mathematics of one sample. */
double qs_harness_bench_raw(const qs_real *theta, const qs_real *states, const qs_real *refs,
                            long n_inputs, long n_steps, qs_real *w_out) {
  struct timespec t0, t1;
  long k, j = 0;
  qs_real mem[QS_CAT(QS_PREFIX_UPPER, _CTRL_NMEM)] = {0}, aux[QS_CAT(QS_PREFIX_UPPER, _CTRL_NAUX)];
  qs_real mem_next[QS_CAT(QS_PREFIX_UPPER, _CTRL_NMEM)];
  qs_real derived[QS_CAT(QS_PREFIX_UPPER, _CTRL_NDERIVED)];
  qs_real pw[QS_CAT(QS_PREFIX, _ctrl_casadi_params_SZ_W) + 1];
  casadi_int piw[QS_CAT(QS_PREFIX, _ctrl_casadi_params_SZ_IW) + 1];
  qs_real sw[QS_CAT(QS_PREFIX, _ctrl_casadi_SZ_W) + 1];
  casadi_int siw[QS_CAT(QS_PREFIX, _ctrl_casadi_SZ_IW) + 1];
  int i;
  const qs_real *arg[4];
  qs_real *res[3];
  volatile int sink = 0;
  arg[0] = theta;
  res[0] = derived;
  if (QS(_ctrl_casadi_params)(arg, res, piw, pw, 0) != 0) return -1.0;
  arg[2] = mem;
  arg[3] = derived;
  res[0] = w_out;
  res[1] = mem_next;
  res[2] = aux;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (k = 0; k < n_steps; ++k) {
    arg[0] = states + j * QS_CAT(QS_PREFIX_UPPER, _CTRL_NX);
    arg[1] = refs + j * QS_CAT(QS_PREFIX_UPPER, _CTRL_NREF);
    sink += QS(_ctrl_casadi)(arg, res, siw, sw, 0);
    for (i = 0; i < QS_CAT(QS_PREFIX_UPPER, _CTRL_NMEM); ++i) mem[i] = mem_next[i];
    if (++j == n_inputs) j = 0;
  }
  clock_gettime(CLOCK_MONOTONIC, &t1);
  (void)sink;
  return ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec))
         / (double)n_steps;
}
