/* ctrl_test.c -- standalone test of an export against vectors from the Python reference.
 *
 *     make -C codegen/ctest EXPORT=<export dir> PREFIX=<prefix>      (see Makefile)
 *     ctrl_test <vectors file>
 *
 * Replays codegen/vectors.py's script (init, reset, parameter changes, steps) through
 * the public API and checks every return code and rotor speed (on a rejected step
 * exactly: the safe output, the last accepted omega_min); also checks NULL arguments
 * and that the safe output is written on every error.  Exits 0 if all
 * checks pass, 1 on a mismatch, 2 on an unreadable file.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include QS_HEADER

#define QS_CAT2(a, b) a##b
#define QS_CAT(a, b) QS_CAT2(a, b)
#define QS(name) QS_CAT(QS_PREFIX, name)
#define QSU(name) QS_CAT(QS_PREFIX_UPPER, name)

typedef QS(_real) qs_real;

static int failures = 0;

static void fail(long line, const char *what, int i, double got, double want) {
  if (failures < 20)
    fprintf(stderr, "line %ld: %s[%d] = %.17g, expected %.17g\n", line, what, i, got, want);
  failures++;
}

static int set_param(QS(_ctrl_t) *c, const char *name, double v) {
#define QS_SET(n) if (strcmp(name, #n) == 0) { c->params.n = (qs_real)v; return 1; }
  QSU(_CTRL_PARAMS)(QS_SET)
#undef QS_SET
  return 0;
}

static int check_null_arguments(QS(_ctrl_t) *c) {
  qs_real x[QSU(_CTRL_NX)] = {0}, r[QSU(_CTRL_NREF)] = {0}, w[QSU(_CTRL_NU)];
  int bad = 0, i;
  x[6] = (qs_real)1;
  for (i = 0; i < QSU(_CTRL_NU); ++i) w[i] = (qs_real)-1;
  bad |= QS(_ctrl_step)(NULL, x, r, w) != QSU(_CTRL_ERR_NULL);
  for (i = 0; i < QSU(_CTRL_NU); ++i) bad |= w[i] != (qs_real)0;
  bad |= QS(_ctrl_step)(c, NULL, r, w) != QSU(_CTRL_ERR_NULL);
  bad |= QS(_ctrl_step)(c, x, NULL, w) != QSU(_CTRL_ERR_NULL);
  bad |= QS(_ctrl_step)(c, x, r, NULL) != QSU(_CTRL_ERR_NULL);
  if (bad) fprintf(stderr, "NULL-argument checks failed\n");
  return bad;
}

int main(int argc, char **argv) {
  static char line[8192];
  QS(_ctrl_t) c;
  double tol = 0.0;
  long lineno = 0, nsteps = 0, nerr = 0;
  FILE *fh;
  if (argc != 2) {
    fprintf(stderr, "usage: %s VECTORS\n", argv[0]);
    return 2;
  }
  fh = fopen(argv[1], "r");
  if (fh == NULL) {
    fprintf(stderr, "cannot open %s\n", argv[1]);
    return 2;
  }
  QS(_ctrl_init)(&c);
  while (fgets(line, sizeof line, fh) != NULL) {
    char *tok = strtok(line, " \n"), *end;
    ++lineno;
    if (tok == NULL || tok[0] == '#') continue;
    if (strcmp(tok, "precision") == 0) {
      tok = strtok(NULL, " \n");
      if (tok == NULL || (strcmp(tok, "float") == 0) != (sizeof(qs_real) == sizeof(float))) {
        fprintf(stderr, "line %ld: vectors are for another precision\n", lineno);
        return 2;
      }
    } else if (strcmp(tok, "tolerance") == 0) {
      tol = strtod(strtok(NULL, " \n"), NULL);
    } else if (strcmp(tok, "init") == 0) {
      QS(_ctrl_init)(&c);
    } else if (strcmp(tok, "reset") == 0) {
      QS(_ctrl_reset)(&c);
    } else if (strcmp(tok, "param") == 0) {
      char *name = strtok(NULL, " \n");
      double v = strtod(strtok(NULL, " \n"), NULL);
      if (name == NULL || !set_param(&c, name, v)) {
        fprintf(stderr, "line %ld: unknown parameter\n", lineno);
        return 2;
      }
    } else if (strcmp(tok, "step") == 0) {
      qs_real x[QSU(_CTRL_NX)], r[QSU(_CTRL_NREF)], w[QSU(_CTRL_NU)];
      double want[QSU(_CTRL_NU)];
      int i, rc, want_rc = (int)strtol(strtok(NULL, " \n"), &end, 10);
      for (i = 0; i < QSU(_CTRL_NX); ++i) x[i] = (qs_real)strtod(strtok(NULL, " \n"), NULL);
      for (i = 0; i < QSU(_CTRL_NREF); ++i) r[i] = (qs_real)strtod(strtok(NULL, " \n"), NULL);
      for (i = 0; i < QSU(_CTRL_NU); ++i) {
        want[i] = strtod(strtok(NULL, " \n"), NULL);
        w[i] = (qs_real)NAN;
      }
      rc = QS(_ctrl_step)(&c, x, r, w);
      ++nsteps;
      if (rc != 0) ++nerr;
      if (rc != want_rc) fail(lineno, "return code", 0, (double)rc, (double)want_rc);
      if (c.last_status != rc) fail(lineno, "last_status", 0, (double)c.last_status, (double)rc);
      for (i = 0; i < QSU(_CTRL_NU); ++i) {
        double got = (double)w[i], wmax = (double)c.params.omega_max;
        if (want_rc != 0) {
          /* the safe output is a copy of the last accepted omega_min: exact */
          if (!(got == want[i])) fail(lineno, "safe rotor_speed", i, got, want[i]);
        } else if (!isfinite(got) || !(fabs(got * got - want[i] * want[i]) <= tol * wmax * wmax)) {
          /* |w^2 - w_expected^2| <= tol omega_max^2: thrust error / full thrust */
          fail(lineno, "rotor_speed", i, got, want[i]);
        }
        if (rc == 0 && !(got >= (double)c.params.omega_min && got <= (double)c.params.omega_max))
          fail(lineno, "rotor_speed outside [omega_min, omega_max]", i, got, want[i]);
      }
    } else {
      fprintf(stderr, "line %ld: unknown record %s\n", lineno, tok);
      return 2;
    }
  }
  fclose(fh);
  QS(_ctrl_init)(&c);
  failures += check_null_arguments(&c);
  printf("%s: %ld steps (%ld rejected as bad input, as expected), %d failures\n",
         argv[1], nsteps, nerr, failures);
  return failures == 0 ? 0 : 1;
}
