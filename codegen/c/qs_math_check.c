/* qs_math_check.c -- accuracy, special-value and speed check of qs_math.h.
 *
 *   cc -std=c99 -pedantic -Wall -Wextra -Werror -Wdouble-promotion -Wfloat-conversion \
 *      -Wconversion -O2 qs_math_check.c -o qs_math_check -lm
 *   ./qs_math_check [--quick] [--no-bench] [--exhaustive]
 *
 *   --quick       1/8 of the random samples (for extra build variants)
 *   --no-bench    skip the timing section
 *   --exhaustive  also test qs_logf on every positive float and qs_expf on every float in
 *                 [-104, 89] (takes a minute or so)
 *
 * Accuracy is measured on random inputs (and special inputs):
 *   double: true ulp error against long double expl/logl (when long double has >= 64 bits),
 *           and the integer ulp distance from glibc's exp/log;
 *   float:  ulp error against the double exp/log of the same input.
 * Prints "MAXULP double <e>" and "MAXULP float <e>" (the true-error maxima; for double the
 * glibc distance if long double is not wider than double), then "RESULT PASS" or
 * "RESULT FAIL"; exit status 0 only on PASS (all special values right, double error
 * <= 1 ulp, float error <= 1 ulp, subnormal exp results within 1 subnormal ulp and
 * monotone).
 */
#define _POSIX_C_SOURCE 199309L
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "qs_math.h"

#if LDBL_MANT_DIG >= 64
#define HAVE_WIDE_LD 1
#else
#define HAVE_WIDE_LD 0
#endif

static long n_fail = 0;

/* ---- helpers ------------------------------------------------------------------------- */

static uint64_t rng_state = UINT64_C(0x9e3779b97f4a7c15);
static uint64_t rng_u64(void) /* splitmix64 */
{
    uint64_t z = (rng_state += UINT64_C(0x9e3779b97f4a7c15));
    z = (z ^ (z >> 30)) * UINT64_C(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94d049bb133111eb);
    return z ^ (z >> 31);
}
static double rng_unit(void) { return (double)(rng_u64() >> 11) * (1.0 / 9007199254740992.0); }
static double rng_uniform(double a, double b) { return a + (b - a) * rng_unit(); }
static double rng_loguniform(double a, double b) { return a * exp(log(b / a) * rng_unit()); }

static uint64_t d2u(double x) { uint64_t u; memcpy(&u, &x, sizeof u); return u; }
static uint32_t f2u(float x) { uint32_t u; memcpy(&u, &x, sizeof u); return u; }
static double u2d(uint64_t u) { double x; memcpy(&x, &u, sizeof x); return x; }
static float u2f(uint32_t u) { float x; memcpy(&x, &u, sizeof x); return x; }

/* ulp of the double binade that contains the (exact) value v */
static long double ulp_d(long double v)
{
    int e;
    v = fabsl(v);
    if (v < (long double)DBL_MIN)
        return ldexpl(1.0L, -1074);
    (void)frexpl(v, &e); /* v = m 2^e, m in [0.5, 1) */
    return ldexpl(1.0L, e - 53);
}
static double ulp_f(double v)
{
    int e;
    v = fabs(v);
    if (v < (double)FLT_MIN)
        return ldexp(1.0, -149);
    (void)frexp(v, &e);
    return ldexp(1.0, e - 24);
}
/* integer ulp distance of two finite doubles (monotone ordering of the bit patterns) */
static double ulpdist_d(double a, double b)
{
    int64_t ia, ib;
    uint64_t ua = d2u(a), ub = d2u(b);
    ia = (ua >> 63) ? -(int64_t)(ua & ~(UINT64_C(1) << 63)) : (int64_t)ua;
    ib = (ub >> 63) ? -(int64_t)(ub & ~(UINT64_C(1) << 63)) : (int64_t)ub;
    return ia > ib ? (double)(ia - ib) : (double)(ib - ia);
}

/* ---- accuracy ------------------------------------------------------------------------ */

typedef struct {
    const char *name;
    long n;
    double max_true;   /* ours vs long double, in ulps */
    double arg_true;
    double max_glibc;  /* integer ulp distance ours vs glibc */
    double arg_glibc;
    double glibc_true; /* glibc vs long double (for reference) */
} acc_t;

static void acc_init(acc_t *a, const char *name)
{
    memset(a, 0, sizeof *a);
    a->name = name;
}

static void acc_d(acc_t *a, double x, double ours, double glibc, long double ref)
{
    double d;
    a->n++;
    if (ours != ours || glibc != glibc) { /* NaN on a finite input in range: fail hard */
        if (!(ours != ours && glibc != glibc)) {
            printf("  NaN mismatch %s(%.17g): ours %.17g glibc %.17g\n", a->name, x, ours, glibc);
            n_fail++;
        }
        return;
    }
    d = ulpdist_d(ours, glibc);
    if (d > a->max_glibc) { a->max_glibc = d; a->arg_glibc = x; }
#if HAVE_WIDE_LD
    {
        long double u = ulp_d(ref);
        double e = (double)(fabsl((long double)ours - ref) / u);
        double g = (double)(fabsl((long double)glibc - ref) / u);
        if (e > a->max_true) { a->max_true = e; a->arg_true = x; }
        if (g > a->glibc_true) a->glibc_true = g;
    }
#else
    (void)ref;
#endif
}

static void acc_f(acc_t *a, float x, float ours, float libf, double ref)
{
    double u, e, g;
    a->n++;
    if (ours != ours) {
        printf("  NaN %s(%.9g)\n", a->name, (double)x);
        n_fail++;
        return;
    }
    u = ulp_f(ref);
    e = fabs((double)ours - ref) / u;
    g = fabs((double)libf - ref) / u;
    if (e > a->max_true) { a->max_true = e; a->arg_true = (double)x; }
    if (g > a->glibc_true) a->glibc_true = g;
}

static void acc_print_d(const acc_t *a)
{
#if HAVE_WIDE_LD
    printf("ACC %-6s %-26s n=%-9ld max_ulp=%.4f (x=%.17g)  ulpdiff_vs_glibc=%.0f (x=%.17g)  "
           "[glibc max_ulp=%.4f]\n",
           "double", a->name, a->n, a->max_true, a->arg_true, a->max_glibc, a->arg_glibc,
           a->glibc_true);
#else
    printf("ACC %-6s %-26s n=%-9ld ulpdiff_vs_glibc=%.0f (x=%.17g)\n", "double", a->name, a->n,
           a->max_glibc, a->arg_glibc);
#endif
}
static void acc_print_f(const acc_t *a)
{
    printf("ACC %-6s %-26s n=%-9ld max_ulp=%.4f (x=%.9g)  [libm float max_ulp=%.4f]\n", "float",
           a->name, a->n, a->max_true, a->arg_true, a->glibc_true);
}

static double worst_d = 0.0, worst_f = 0.0;
static void fold_d(const acc_t *a)
{
    double e = HAVE_WIDE_LD ? a->max_true : a->max_glibc;
    acc_print_d(a);
    if (e > worst_d) worst_d = e;
}
static void fold_f(const acc_t *a)
{
    acc_print_f(a);
    if (a->max_true > worst_f) worst_f = a->max_true;
}

#if HAVE_WIDE_LD
#define REF_LOG(x) logl((long double)(x))
#define REF_EXP(x) expl((long double)(x))
#else
#define REF_LOG(x) ((long double)log(x))
#define REF_EXP(x) ((long double)exp(x))
#endif

static void check_log_d(long n)
{
    acc_t a;
    long i;
    double x;
    acc_init(&a, "log all positive doubles");
    for (i = 0; i < n; i++) { /* random bit patterns: every exponent, subnormals included */
        do x = u2d(rng_u64() >> 1); while (!(x > 0.0 && x <= DBL_MAX));
        acc_d(&a, x, qs_log(x), log(x), REF_LOG(x));
    }
    fold_d(&a);
    acc_init(&a, "log [1e-6,1e3] log-unif");
    for (i = 0; i < n; i++) {
        x = rng_loguniform(1e-6, 1e3);
        acc_d(&a, x, qs_log(x), log(x), REF_LOG(x));
    }
    fold_d(&a);
    acc_init(&a, "log [0.5,2] uniform");
    for (i = 0; i < n; i++) {
        x = rng_uniform(0.5, 2.0);
        acc_d(&a, x, qs_log(x), log(x), REF_LOG(x));
    }
    fold_d(&a);
    acc_init(&a, "log 1+-[1e-12,1e-2]");
    for (i = 0; i < n / 4; i++) {
        double d = rng_loguniform(1e-12, 1e-2);
        x = (rng_u64() & 1) ? 1.0 + d : 1.0 - d;
        acc_d(&a, x, qs_log(x), log(x), REF_LOG(x));
    }
    fold_d(&a);
}

static void check_exp_d(long n)
{
    acc_t a;
    long i;
    double x, y;
    acc_init(&a, "exp [-708,709.78] normal");
    for (i = 0; i < n; i++) {
        x = rng_uniform(-708.39, 709.78);
        acc_d(&a, x, qs_exp(x), exp(x), REF_EXP(x));
    }
    fold_d(&a);
    acc_init(&a, "exp [-20,10] uniform");
    for (i = 0; i < n; i++) {
        x = rng_uniform(-20.0, 10.0);
        acc_d(&a, x, qs_exp(x), exp(x), REF_EXP(x));
    }
    fold_d(&a);
    acc_init(&a, "exp |x| in [1e-18,1e-1]");
    for (i = 0; i < n / 4; i++) {
        x = rng_loguniform(1e-18, 1e-1);
        if (rng_u64() & 1) x = -x;
        acc_d(&a, x, qs_exp(x), exp(x), REF_EXP(x));
    }
    fold_d(&a);
    acc_init(&a, "exp [709,709.78] near ovf");
    for (i = 0; i < n / 16; i++) {
        x = rng_uniform(709.0, 709.782712893384);
        acc_d(&a, x, qs_exp(x), exp(x), REF_EXP(x));
    }
    fold_d(&a);

    /* Subnormal results: error in units of the subnormal ulp 2^-1074, relaxed bound 1. */
    {
        double maxe = 0.0, argx = 0.0;
        long cnt = 0;
        for (i = 0; i < n / 4; i++) {
            long double ref;
            double e;
            x = rng_uniform(-745.2, -708.4);
            y = qs_exp(x);
            ref = REF_EXP(x);
            if (y != y || y < 0.0) {
                printf("  bad subnormal exp(%.17g) = %.17g\n", x, y);
                n_fail++;
                continue;
            }
            if (ref >= (long double)DBL_MIN) continue;
            cnt++;
            e = (double)(fabsl((long double)y - ref) / ldexpl(1.0L, -1074));
            if (e > maxe) { maxe = e; argx = x; }
        }
        printf("ACC double exp subnormal results         n=%-9ld max_err=%.4f subnormal-ulp "
               "(x=%.17g)\n", cnt, maxe, argx);
        if (maxe > 1.0) {
            printf("  FAIL: subnormal exp error above 1 subnormal ulp\n");
            n_fail++;
        }
    }
    /* Monotone sweep through the underflow range; results must never increase. */
    {
        double prev = qs_exp(-700.0), step = 1e-4;
        long viol = 0;
        for (x = -700.0; x > -746.0; x -= step) {
            y = qs_exp(x);
            if (y != y || y > prev) viol++;
            prev = y;
        }
        printf("MONO double exp [-746,-700] step 1e-4: violations=%ld\n", viol);
        if (viol) n_fail++;
    }
}

static void check_log_f(long n)
{
    acc_t a;
    long i;
    float x;
    acc_init(&a, "logf all positive floats");
    for (i = 0; i < n; i++) {
        do x = u2f((uint32_t)(rng_u64() >> 33)); while (!(x > 0.0f && x <= FLT_MAX));
        acc_f(&a, x, qs_logf(x), logf(x), log((double)x));
    }
    fold_f(&a);
    acc_init(&a, "logf [1e-6,1e3] log-unif");
    for (i = 0; i < n; i++) {
        x = (float)rng_loguniform(1e-6, 1e3);
        acc_f(&a, x, qs_logf(x), logf(x), log((double)x));
    }
    fold_f(&a);
    acc_init(&a, "logf [0.5,2] uniform");
    for (i = 0; i < n; i++) {
        x = (float)rng_uniform(0.5, 2.0);
        acc_f(&a, x, qs_logf(x), logf(x), log((double)x));
    }
    fold_f(&a);
}

static void check_exp_f(long n)
{
    acc_t a;
    long i;
    float x;
    acc_init(&a, "expf [-87.3,88.72] normal");
    for (i = 0; i < n; i++) {
        x = (float)rng_uniform(-87.33, 88.7228);
        acc_f(&a, x, qs_expf(x), expf(x), exp((double)x));
    }
    fold_f(&a);
    acc_init(&a, "expf [-20,10] uniform");
    for (i = 0; i < n; i++) {
        x = (float)rng_uniform(-20.0, 10.0);
        acc_f(&a, x, qs_expf(x), expf(x), exp((double)x));
    }
    fold_f(&a);
    {
        double maxe = 0.0, argx = 0.0;
        for (i = 0; i < n / 4; i++) {
            double ref, e;
            float y;
            x = (float)rng_uniform(-104.0, -87.34);
            y = qs_expf(x);
            ref = exp((double)x);
            if (y != y || y < 0.0f) { n_fail++; continue; }
            if (ref >= (double)FLT_MIN) continue;
            e = fabs((double)y - ref) / ldexp(1.0, -149);
            if (e > maxe) { maxe = e; argx = (double)x; }
        }
        printf("ACC float  expf subnormal results        max_err=%.4f subnormal-ulp (x=%.9g)\n",
               maxe, argx);
        if (maxe > 1.0) n_fail++;
    }
}

static void exhaustive_f(void)
{
    acc_t a;
    uint32_t u;
    acc_init(&a, "logf EVERY positive float");
    for (u = 1; u < 0x7f800000u; u++) {
        float x = u2f(u);
        acc_f(&a, x, qs_logf(x), logf(x), log((double)x));
    }
    fold_f(&a);
    acc_init(&a, "expf EVERY float in[-104,89]");
    for (u = 0; u < 0xffffffffu; u++) {
        float x = u2f(u), y;
        double ref;
        if (!(x >= -104.0f && x <= 89.0f)) continue;
        y = qs_expf(x);
        ref = exp((double)x);
        if (ref >= (double)FLT_MIN && ref <= (double)FLT_MAX)
            acc_f(&a, x, y, expf(x), ref);
        else if (y != y || y < 0.0f) n_fail++;
    }
    fold_f(&a);
}

/* ---- special values ------------------------------------------------------------------ */

static int same_d(double a, double b)
{
    if (a != a) return b != b;
    return a == b && (a != 0.0 || (d2u(a) >> 63) == (d2u(b) >> 63));
}
static int same_f(float a, float b)
{
    if (a != a) return b != b;
    return a == b && (a != 0.0f || (f2u(a) >> 31) == (f2u(b) >> 31));
}
static void sp_d(const char *what, double got, double want)
{
    if (!same_d(got, want)) {
        printf("  SPECIAL FAIL %s: got %.17g (0x%016llx) want %.17g\n", what, got,
               (unsigned long long)d2u(got), want);
        n_fail++;
    }
}
static void sp_f(const char *what, float got, float want)
{
    if (!same_f(got, want)) {
        printf("  SPECIAL FAIL %s: got %.9g want %.9g\n", what, (double)got, (double)want);
        n_fail++;
    }
}

static void check_special(void)
{
    const double inf = (double)INFINITY, nan = (double)NAN, dmin_sub = u2d(1), dmax = DBL_MAX;
    const float inff = INFINITY, nanf = NAN, fmin_sub = u2f(1);
    long before = n_fail;
    long i;
    /* log double */
    sp_d("log(+0)", qs_log(0.0), -inf);
    sp_d("log(-0)", qs_log(-0.0), -inf);
    sp_d("log(-1)", qs_log(-1.0), nan);
    sp_d("log(-min_sub)", qs_log(-dmin_sub), nan);
    sp_d("log(-inf)", qs_log(-inf), nan);
    sp_d("log(+inf)", qs_log(inf), inf);
    sp_d("log(NaN)", qs_log(nan), nan);
    sp_d("log(-NaN)", qs_log(-nan), nan);
    sp_d("log(1)", qs_log(1.0), 0.0);
    sp_d("log(2)", qs_log(2.0), log(2.0));
    sp_d("log(min_sub)", qs_log(dmin_sub), log(dmin_sub));
    sp_d("log(DBL_MIN)", qs_log(DBL_MIN), log(DBL_MIN));
    sp_d("log(DBL_MAX)", qs_log(dmax), log(dmax));
    for (i = 0; i < 1075; i++) { /* every power of two, incl. subnormal ones */
        double x = ldexp(1.0, (int)i - 1074);
        if (ulpdist_d(qs_log(x), log(x)) > 1.0) {
            printf("  SPECIAL FAIL log(2^%ld)\n", i - 1074);
            n_fail++;
        }
    }
    /* exp double */
    sp_d("exp(0)", qs_exp(0.0), 1.0);
    sp_d("exp(-0)", qs_exp(-0.0), 1.0);
    sp_d("exp(-inf)", qs_exp(-inf), 0.0);
    sp_d("exp(+inf)", qs_exp(inf), inf);
    sp_d("exp(NaN)", qs_exp(nan), nan);
    sp_d("exp(-NaN)", qs_exp(-nan), nan);
    sp_d("exp(709.78)", qs_exp(709.78), exp(709.78));
    sp_d("exp(709.782712893384)", qs_exp(709.782712893384), exp(709.782712893384));
    sp_d("exp(709.7827128933841)", qs_exp(709.7827128933841), inf);
    sp_d("exp(710)", qs_exp(710.0), inf);
    sp_d("exp(1000)", qs_exp(1000.0), inf);
    sp_d("exp(DBL_MAX)", qs_exp(dmax), inf);
    sp_d("exp(-DBL_MAX)", qs_exp(-dmax), 0.0);
    sp_d("exp(-746)", qs_exp(-746.0), 0.0);
    sp_d("exp(-1000)", qs_exp(-1000.0), 0.0);
    sp_d("exp(-745.1332191019411)", qs_exp(-745.1332191019411), dmin_sub);
    sp_d("exp(-745.14)", qs_exp(-745.14), 0.0);
    sp_d("exp(1e-300)", qs_exp(1e-300), 1.0);
    sp_d("exp(-1e-300)", qs_exp(-1e-300), 1.0);
    sp_d("exp(min_sub)", qs_exp(dmin_sub), 1.0);
    sp_d("exp(1)", qs_exp(1.0), exp(1.0));
    sp_d("exp(-708.4)", qs_exp(-708.4), exp(-708.4));
    if (!(qs_exp(-720.0) > 0.0 && qs_exp(-720.0) < DBL_MIN)) {
        printf("  SPECIAL FAIL exp(-720) not subnormal\n");
        n_fail++;
    }
    /* log float */
    sp_f("logf(+0)", qs_logf(0.0f), -inff);
    sp_f("logf(-0)", qs_logf(-0.0f), -inff);
    sp_f("logf(-1)", qs_logf(-1.0f), nanf);
    sp_f("logf(-inf)", qs_logf(-inff), nanf);
    sp_f("logf(+inf)", qs_logf(inff), inff);
    sp_f("logf(NaN)", qs_logf(nanf), nanf);
    sp_f("logf(1)", qs_logf(1.0f), 0.0f);
    sp_f("logf(min_sub)", qs_logf(fmin_sub), (float)log((double)fmin_sub));
    sp_f("logf(FLT_MAX)", qs_logf(FLT_MAX), (float)log((double)FLT_MAX));
    /* exp float */
    sp_f("expf(0)", qs_expf(0.0f), 1.0f);
    sp_f("expf(-0)", qs_expf(-0.0f), 1.0f);
    sp_f("expf(-inf)", qs_expf(-inff), 0.0f);
    sp_f("expf(+inf)", qs_expf(inff), inff);
    sp_f("expf(NaN)", qs_expf(nanf), nanf);
    sp_f("expf(88.7228317f)", qs_expf(88.72283172607421875f), (float)exp(88.72283172607421875));
    sp_f("expf(88.7228394f)", qs_expf(88.72283935546875f), inff);
    sp_f("expf(100)", qs_expf(100.0f), inff);
    sp_f("expf(-104)", qs_expf(-104.0f), 0.0f);
    sp_f("expf(-200)", qs_expf(-200.0f), 0.0f);
    sp_f("expf(-103.9)", qs_expf(-103.9f), (float)exp(-103.9));
    sp_f("expf(1e-30)", qs_expf(1e-30f), 1.0f);
    printf("SPECIAL failures=%ld\n", n_fail - before);
}

/* ---- timing -------------------------------------------------------------------------- */

#define NB 1024
static double bx_log[NB], bx_exp[NB], bx_a[NB], bout[NB];
static float bxf_log[NB], bxf_exp[NB], boutf[NB];
static volatile double sink;
static volatile double vzero = 0.0;
static volatile float vzerof = 0.0f;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static double pow_glibc(double y, double a) { return exp(a * log(y)); }
static double pow_qs(double y, double a) { return qs_exp(a * qs_log(y)); }

/* throughput: independent calls over an L1-resident array; best of several trials */
#define TPUT(EXPR, IN, OUT, T)                                                                \
    do {                                                                                      \
        int tr_, rp_, i_;                                                                     \
        double best_ = 1e300, t0_, t1_, cs_ = 0.0;                                            \
        for (tr_ = 0; tr_ < 7; tr_++) {                                                       \
            t0_ = now_ns();                                                                   \
            for (rp_ = 0; rp_ < reps; rp_++)                                                  \
                for (i_ = 0; i_ < NB; i_++) { const T x = IN[i_]; OUT[i_] = (EXPR); }         \
            t1_ = now_ns();                                                                   \
            cs_ += (double)OUT[rp_ & (NB - 1)];                                               \
            if (t1_ - t0_ < best_) best_ = t1_ - t0_;                                         \
        }                                                                                     \
        sink = cs_;                                                                           \
        res_ = best_ / ((double)reps * NB);                                                   \
    } while (0)

/* latency: each call's argument depends on the previous result (through 0*y + in[i]) */
#define LAT(EXPR, IN, T, Z)                                                                   \
    do {                                                                                      \
        int tr_, rp_, i_;                                                                     \
        double best_ = 1e300, t0_, t1_;                                                       \
        T y_ = 0, z_ = Z;                                                                     \
        for (tr_ = 0; tr_ < 7; tr_++) {                                                       \
            t0_ = now_ns();                                                                   \
            for (rp_ = 0; rp_ < reps; rp_++)                                                  \
                for (i_ = 0; i_ < NB; i_++) { const T x = IN[i_] + z_ * y_; y_ = (EXPR); }    \
            t1_ = now_ns();                                                                   \
            if (t1_ - t0_ < best_) best_ = t1_ - t0_;                                         \
        }                                                                                     \
        sink = (double)y_;                                                                    \
        res_ = best_ / ((double)reps * NB);                                                   \
    } while (0)

static void bench(int reps)
{
    int i;
    double res_, t_g, t_q, l_g, l_q, base, basef;
    for (i = 0; i < NB; i++) {
        bx_log[i] = rng_loguniform(1e-3, 1e3);
        bx_exp[i] = rng_uniform(-20.0, 10.0);
        bx_a[i] = rng_uniform(0.2, 3.0);
        bxf_log[i] = (float)bx_log[i];
        bxf_exp[i] = (float)bx_exp[i];
    }
    printf("BENCH ns/call; throughput = independent calls over %d inputs, latency = dependent "
           "chain (incl. the chain's own mul+add, see 'chain overhead')\n", NB);
    LAT(x, bx_log, double, vzero); base = res_;
    LAT(x, bxf_log, float, vzerof); basef = res_;
    printf("BENCH chain overhead double %.2f ns, float %.2f ns\n", base, basef);

#define ROW(NAME, GEXPR, QEXPR, IN, OUT, T, Z)                                                \
    TPUT(GEXPR, IN, OUT, T); t_g = res_;                                                      \
    TPUT(QEXPR, IN, OUT, T); t_q = res_;                                                      \
    LAT(GEXPR, IN, T, Z); l_g = res_;                                                         \
    LAT(QEXPR, IN, T, Z); l_q = res_;                                                         \
    printf("BENCH %-8s throughput glibc %6.2f  qs %6.2f  (x%.2f)   latency glibc %6.2f  qs "  \
           "%6.2f  (x%.2f)\n", NAME, t_g, t_q, t_g / t_q, l_g, l_q, l_g / l_q)

    ROW("log", log(x), qs_log(x), bx_log, bout, double, vzero);
    ROW("exp", exp(x), qs_exp(x), bx_exp, bout, double, vzero);
    ROW("logf", logf(x), qs_logf(x), bxf_log, boutf, float, vzerof);
    ROW("expf", expf(x), qs_expf(x), bxf_exp, boutf, float, vzerof);
    /* pow_pos(y, a) = exp(a*log(y)); the exponent a comes from a second array */
    ROW("pow_pos", pow_glibc(x, bx_a[i_]), pow_qs(x, bx_a[i_]), bx_log, bout, double, vzero);
#undef ROW
}

/* ---- main ---------------------------------------------------------------------------- */

int main(int argc, char **argv)
{
    long n = 2000000;
    int do_bench = 1, exhaustive = 0, i;
    for (i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--quick")) n /= 8;
        else if (!strcmp(argv[i], "--no-bench")) do_bench = 0;
        else if (!strcmp(argv[i], "--exhaustive")) exhaustive = 1;
        else {
            fprintf(stderr, "usage: %s [--quick] [--no-bench] [--exhaustive]\n", argv[0]);
            return 2;
        }
    }
    printf("qs_math_check: %ld samples per range; double reference: %s\n", n,
           HAVE_WIDE_LD ? "long double expl/logl" : "glibc exp/log (long double not wider)");
    check_special();
    check_log_d(n);
    check_exp_d(n);
    check_log_f(n);
    check_exp_f(n);
    if (exhaustive) exhaustive_f();
    printf("MAXULP double %.4f\n", worst_d);
    printf("MAXULP float %.4f\n", worst_f);
    if (worst_d > 1.0) { printf("  FAIL: double error above 1 ulp\n"); n_fail++; }
    if (worst_f > 1.0) { printf("  FAIL: float error above 1 ulp\n"); n_fail++; }
    if (do_bench) bench(exhaustive ? 2000 : 400);
    printf("RESULT %s (%ld failures)\n", n_fail ? "FAIL" : "PASS", n_fail);
    return n_fail ? 1 : 0;
}
