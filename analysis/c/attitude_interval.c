/* Compiled enclosure of sup_theta G on boxes of the homogeneous sphere S (attitude_interval.py).
 *
 * The same enclosure as quadsym_analysis.attitude_interval.sup_g (with its separable
 * refinement) and the same split rule as quadsym_analysis.interval._split_axis("best"),
 * one box at a time in C.  Arithmetic: every +, -, *, /, sqrt is computed in the default
 * round-to-nearest mode and then widened outward by at least two ulps (DN/UP below: the
 * IEEE 754 result is within half an ulp of the exact one, so the widened end point
 * bounds it); powers use libm's pow, widened by POW_REL relative and POW_ABS absolute as
 * in interval.py.  Compile without -ffast-math and with -ffp-contract=off (contractions
 * would be fine for soundness but change the rounding the tests compare).  M(a, b) comes
 * from the arb tables of m_tables by monotonicity, as in m_point / m_box.
 *
 * Not a translation tool: a hand port, tested against the numpy enclosure (equal up to a
 * few ulps) and against arb at random points (tests/test_analysis_interval_c.py).
 */
#include <math.h>
#include <stddef.h>

#define POW_REL 1e-13
#define POW_ABS 1e-100
/* The refinement evaluates a power at the rounded sum of two grid end points; the rounding
 * of the sum is relative 2^-53, which raises the power's relative error by < 2.3e-16. */
#define POW_REL_SUM (1e-13 + 1e-15)

typedef struct { double lo, hi; } iv;

typedef struct {
    double inv_c_lo, inv_c_hi;       /* 1 / beta_1^(1/r_2) */
    double half_pc_lo, half_pc_hi;   /* (2 - r_2) beta_1^(1/r_2) / 2 */
    double b2k_lo, b2k_hi;           /* beta_2 - k */
    double k;                        /* 0: dV2/dt, 1: residual of (48) */
    double r2;                       /* r_2 = 1 + r */
    double margin;                   /* added to the enclosure */
    int refine;                      /* sub-boxes per side in the separable bound (<= 1: off) */
    int n;                           /* the tables have n + 1 nodes x_k = -1 + 2k/n */
    const double *x, *m1l, *m1h, *m2l, *m2h;
    /* (52) on e0 >= 0: + rho^-kappa (2 |e|^2 + sum_j W_j)^kappa, W from its own tables */
    int eq52;                        /* 0: off */
    double kappa;                    /* (1 + r_2) / 2 */
    double rhok_hi;                  /* rho^-kappa, rounded up */
    int nw;                          /* the W tables have nw + 1 nodes */
    const double *xw, *w1l, *w1h, *w2l, *w2h;
} qs_att_params;

static inline double DN(double x) { return x - (fabs(x) * 0x1p-51 + 0x1p-1060); }
static inline double UP(double x) { return x + (fabs(x) * 0x1p-51 + 0x1p-1060); }
static inline double dmin(double a, double b) { return a < b ? a : b; }
static inline double dmax(double a, double b) { return a > b ? a : b; }

static inline iv I(double lo, double hi) { iv r = {lo, hi}; return r; }
static inline iv P(double x) { return I(x, x); }
static inline iv add(iv a, iv b) { return I(DN(a.lo + b.lo), UP(a.hi + b.hi)); }
static inline iv neg(iv a) { return I(-a.hi, -a.lo); }
static inline iv sub(iv a, iv b) { return add(a, neg(b)); }
static inline iv mul(iv a, iv b)
{
    double p1 = a.lo * b.lo, p2 = a.lo * b.hi, p3 = a.hi * b.lo, p4 = a.hi * b.hi;
    return I(DN(dmin(dmin(p1, p2), dmin(p3, p4))), UP(dmax(dmax(p1, p2), dmax(p3, p4))));
}
static inline double mag(iv a) { return dmax(fabs(a.lo), fabs(a.hi)); }
static inline double mig(iv a) { return (a.lo <= 0 && a.hi >= 0) ? 0.0 : dmin(fabs(a.lo), fabs(a.hi)); }
static inline iv sqr(iv a) { double m = mig(a), M = mag(a); return I(dmax(DN(m * m), 0.0), UP(M * M)); }
static inline iv nonneg(iv a) { return I(dmax(a.lo, 0.0), a.hi); }
static inline iv pos(iv a) { return I(dmax(a.lo, 0.0), dmax(a.hi, 0.0)); }
static inline iv sqrt_nn(iv a) { return I(dmax(DN(sqrt(a.lo)), 0.0), UP(sqrt(a.hi))); } /* a.lo >= 0 */

/* [lo^k, hi^k] for 0 <= lo <= hi, widened. */
static inline double pow_dn(double x, double k, double rel) { return dmax(pow(x, k) * (1 - rel) - POW_ABS, 0.0); }
static inline double pow_up(double x, double k, double rel) { return pow(x, k) * (1 + rel) + POW_ABS; }
static inline iv abs_pow(iv a, double k) { return I(pow_dn(mig(a), k, POW_REL), pow_up(mag(a), k, POW_REL)); }
static inline iv sig_pow(iv a, double k)
{
    double L = fabs(a.lo), H = fabs(a.hi);
    return I(a.lo >= 0 ? pow_dn(L, k, POW_REL) : -pow_up(L, k, POW_REL),
             a.hi >= 0 ? pow_up(H, k, POW_REL) : -pow_dn(H, k, POW_REL));
}

/* ---- M(a, b) from the monotone tables (m_point, m_box of attitude_interval.py) ---- */

/* Node indices around the ratio num/den of the homogeneous reduction (table_brackets in
 * attitude_interval.py): x[*klo] <= ratio <= x[*khi] for the exact ratio. */
static void bracket(double num, double den, const double *x, int n, int *klo, int *khi)
{
    double ratio = num / den;
    double rl = nextafter(ratio, -INFINITY), rh = nextafter(ratio, INFINITY);
    double fl = floor((rl + 1.0) * (n / 2.0)), fh = ceil((rh + 1.0) * (n / 2.0));
    *klo = fl < 0 ? 0 : (fl > n ? n : (int)fl);
    *khi = fh < 0 ? 0 : (fh > n ? n : (int)fh);
    if (!(x[*klo] <= rl)) *klo = *klo > 0 ? *klo - 1 : 0;
    if (!(x[*khi] >= rh)) *khi = *khi < n ? *khi + 1 : n;
}

static iv m_point(double a, double b, const qs_att_params *p)
{
    int use1 = (fabs(b) <= fabs(a)) && (a != 0), use2 = !use1 && (b != 0);
    if (!use1 && !use2)
        return P(0.0);
    double den = use1 ? a : b;
    int klo, khi;
    bracket(use1 ? b : a, den, p->x, p->n, &klo, &khi);
    double mlo, mhi;
    if (use1) { mlo = p->m1l[klo]; mhi = p->m1h[khi]; }
    else      { mlo = p->m2l[khi]; mhi = p->m2h[klo]; }
    return mul(P(den), I(mlo, mhi));
}

static iv m_box(iv a, iv b, iv xi, const qs_att_params *p)
{
    double lo = m_point(a.hi, b.lo, p).lo, hi = m_point(a.lo, b.hi, p).hi;
    int c[4] = {xi.lo >= 0 && a.lo >= 0, xi.lo >= 0 && a.hi <= -xi.hi,
                xi.hi <= 0 && a.hi <= 0, xi.hi <= 0 && a.lo >= -xi.lo};
    double al[4] = {a.hi, a.lo, a.hi, a.lo}, ah[4] = {a.lo, a.hi, a.lo, a.hi};
    for (int i = 0; i < 4; i++) {
        if (!c[i]) continue;
        iv bl = add(P(al[i]), P(xi.lo)), bh = add(P(ah[i]), P(xi.hi));
        lo = dmax(lo, m_point(al[i], bl.lo, p).lo);
        hi = dmin(hi, m_point(ah[i], bh.hi, p).hi);
    }
    if (xi.lo >= 0) lo = dmax(lo, 0.0);
    if (xi.hi <= 0) hi = dmin(hi, 0.0);
    return I(lo, hi);
}

/* ---- W(a, b) of (39) from its monotone tables (attitude_region.w_point, w_box) ---- */

static double w_point_hi(double a, double b, const qs_att_params *p)
{
    int use1 = (fabs(b) <= fabs(a)) && (a != 0), use2 = !use1 && (b != 0);
    if (!use1 && !use2)
        return 0.0;
    double den = use1 ? a : b;
    int klo, khi;
    bracket(use1 ? b : a, den, p->xw, p->nw, &klo, &khi);
    double t = use1 ? p->w1h[klo] : p->w2h[klo];      /* decreasing: the upper end at the lower node */
    return mul(sqr(P(den)), P(t)).hi;
}

static double w_box_hi(iv a, iv b, const qs_att_params *p)
{
    return dmax(dmax(w_point_hi(a.lo, b.lo, p), w_point_hi(a.lo, b.hi, p)),
                dmax(w_point_hi(a.hi, b.lo, p), w_point_hi(a.hi, b.hi, p)));
}

/* ---- the separable refined bound (_axis_terms, _refined_sum) ---- */

static double axis_term_hi(iv a, iv xi, iv b, iv W, iv pxi, double s, const qs_att_params *p)
{
    iv inv_c = I(p->inv_c_lo, p->inv_c_hi), hpc = I(p->half_pc_lo, p->half_pc_hi);
    iv e = neg(mul(a, inv_c));
    iv f = sub(mul(W, add(e, mul(mul(P(s), hpc), m_box(a, b, xi, p)))), mul(I(p->b2k_lo, p->b2k_hi), pxi));
    if (p->k != 0) f = add(f, abs_pow(e, 1 + p->r2));
    return f.hi;
}

#define MAXREF 8

static double refined_sum(const double *lo, const double *hi, double s, const qs_att_params *p)
{
    int m = p->refine;
    double total = 0.0, k1 = 1 + p->r2;
    for (int j = 0; j < 3; j++) {
        double ga[MAXREF + 1], gx[MAXREF + 1], px[MAXREF + 1];
        for (int i = 0; i < m; i++) {
            ga[i] = lo[j] + (hi[j] - lo[j]) * ((double)i / m);
            gx[i] = lo[3 + j] + (hi[3 + j] - lo[3 + j]) * ((double)i / m);
        }
        ga[m] = hi[j];
        gx[m] = hi[3 + j];
        for (int i = 0; i <= m; i++) px[i] = pow(fabs(gx[i]), k1);
        /* powers of b = a + xi at the grid's sums, shared by the sub-boxes */
        double pb[MAXREF + 1][MAXREF + 1], sb[MAXREF + 1][MAXREF + 1];
        for (int i = 0; i <= m; i++)
            for (int l = 0; l <= m; l++) {
                sb[i][l] = ga[i] + gx[l];
                pb[i][l] = pow(fabs(sb[i][l]), p->r2);
            }
        double best = -INFINITY;
        for (int i = 0; i < m; i++)
            for (int l = 0; l < m; l++) {
                iv a = I(ga[i], ga[i + 1]), xi = I(gx[l], gx[l + 1]);
                double sl = sb[i][l], sh = sb[i + 1][l + 1], ql = pb[i][l], qh = pb[i + 1][l + 1];
                iv b = I(DN(sl), UP(sh));
                /* sig^(r_2) of b: increasing; end points from the shared powers */
                double wl = sl >= 0 ? dmax(ql * (1 - POW_REL_SUM) - POW_ABS, 0.0) : -(ql * (1 + POW_REL_SUM) + POW_ABS);
                double wh = sh >= 0 ? qh * (1 + POW_REL_SUM) + POW_ABS : -dmax(qh * (1 - POW_REL_SUM) - POW_ABS, 0.0);
                /* |xi|^(1+r_2) on [gx_l, gx_l+1]: from the grid powers (exact end points) */
                double xm = (xi.lo <= 0 && xi.hi >= 0) ? 0.0 : (fabs(xi.lo) < fabs(xi.hi) ? px[l] : px[l + 1]);
                double xM = fabs(xi.lo) > fabs(xi.hi) ? px[l] : px[l + 1];
                if (xi.lo <= 0 && xi.hi >= 0) xM = dmax(px[l], px[l + 1]);
                iv pxi = I(xm == 0.0 ? 0.0 : dmax(xm * (1 - POW_REL) - POW_ABS, 0.0), xM * (1 + POW_REL) + POW_ABS);
                double f = axis_term_hi(a, xi, b, I(wl, wh), pxi, s, p);
                if (!(f <= best)) best = f;         /* NaN propagates */
            }
        total = UP(total + best);
    }
    return total;
}

/* ---- sup_theta G on one box ---- */

static iv sup_g_box(const double *lo, const double *hi, const qs_att_params *p)
{
    iv inv_c = I(p->inv_c_lo, p->inv_c_hi), hpc = I(p->half_pc_lo, p->half_pc_hi);
    iv b2k = I(p->b2k_lo, p->b2k_hi);
    double r2 = p->r2;
    iv a[3], xi[3], b[3], e[3], W[3], M[3];
    for (int j = 0; j < 3; j++) {
        a[j] = I(lo[j], hi[j]);
        xi[j] = I(lo[3 + j], hi[3 + j]);
        b[j] = add(a[j], xi[j]);
        e[j] = neg(mul(a[j], inv_c));
        W[j] = sig_pow(b[j], r2);
        M[j] = m_box(a[j], b[j], xi[j], p);
    }
    iv A = add(add(mul(e[0], W[0]), mul(e[1], W[1])), mul(e[2], W[2]));
    iv px0 = abs_pow(xi[0], 1 + r2), px1 = abs_pow(xi[1], 1 + r2), px2 = abs_pow(xi[2], 1 + r2);
    A = sub(A, mul(b2k, add(add(px0, px1), px2)));
    if (p->k != 0)
        A = add(A, add(add(abs_pow(e[0], 1 + r2), abs_pow(e[1], 1 + r2)), abs_pow(e[2], 1 + r2)));
    iv B = mul(hpc, add(add(mul(M[0], W[0]), mul(M[1], W[1])), mul(M[2], W[2])));
    iv v0 = sub(mul(W[1], M[2]), mul(W[2], M[1]));
    iv v1 = sub(mul(W[2], M[0]), mul(W[0], M[2]));
    iv v2 = sub(mul(W[0], M[1]), mul(W[1], M[0]));
    double vn = sqrt_nn(nonneg(add(add(sqr(v0), sqr(v1)), sqr(v2)))).hi;
    iv na = add(add(sqr(a[0]), sqr(a[1])), sqr(a[2]));
    iv cn;
    if (na.lo > 0) {
        iv s = sqrt_nn(nonneg(na));
        iv rn = I(DN(1.0 / s.hi), UP(1.0 / s.lo));
        iv nv = neg(mul(rn, add(add(mul(a[0], v0), mul(a[1], v1)), mul(a[2], v2))));
        cn = I(dmax(nv.lo, -vn), dmin(nv.hi, vn));
    } else {
        cn = I(-vn, vn);
    }
    iv C = mul(hpc, cn);
    iv S = sqrt_nn(nonneg(add(sqr(B), sqr(pos(C)))));
    iv G = add(A, S);
    if (p->refine > 1) {
        double cp = dmax(C.hi, 0.0);
        for (int t = 0; t < 2; t++) {
            double sgn = t == 0 ? 1.0 : -1.0, bmin = t == 0 ? B.lo : -B.hi;
            int ok = t == 0 ? B.lo >= 0 : B.hi <= 0;
            if (!ok || G.hi < 0) continue;
            double ref = refined_sum(lo, hi, sgn, p);
            double den = (sqrt(bmin * bmin + cp * cp) + bmin) * (1 - 1e-14);
            double extra = den > 0 ? cp * cp * (1 + 1e-14) / den : cp;
            double up = nextafter(ref + nextafter(extra, INFINITY), INFINITY);
            G.hi = dmin(G.hi, up);
        }
    }
    if (p->eq52) {           /* V2 <= lam^2 (2 |e^|^2 + sum W^) on e0 >= 0 */
        double u = 0.0;
        for (int j = 0; j < 3; j++)
            u = UP(u + UP(2.0 * sqr(e[j]).hi) + w_box_hi(a[j], b[j], p));
        G.hi = UP(G.hi + UP(p->rhok_hi * pow_up(u, p->kappa, POW_REL)));
    }
    if (p->margin != 0) G = add(G, P(p->margin));
    return G;
}

/* Enclosures of sup_theta G (+ margin) on n boxes (row-major (n, 6) corners). */
void qs_att_enclose(int n, const double *lo, const double *hi, const qs_att_params *p,
                    double *glo, double *ghi)
{
    for (int i = 0; i < n; i++) {
        iv g = sup_g_box(lo + 6 * i, hi + 6 * i, p);
        glo[i] = g.lo;
        ghi[i] = g.hi;
    }
}

/* The side to bisect of each of n boxes: the side whose collapse to its midpoint lowers the
 * upper bound most, among the sides at least 1/64 of the widest (the widest when no
 * collapse gives a finite bound): interval.py's _split_axis(..., "best"). */
void qs_att_split(int n, const double *lo, const double *hi, const qs_att_params *p, int *axis)
{
    qs_att_params q = *p;
    q.refine = 1;
    for (int i = 0; i < n; i++) {
        const double *l = lo + 6 * i, *h = hi + 6 * i;
        double wmax = 0.0;
        int widest = 0;
        for (int s = 0; s < 6; s++)
            if (h[s] - l[s] > wmax) { wmax = h[s] - l[s]; widest = s; }
        double best = INFINITY;
        int k = -1;
        for (int s = 0; s < 6; s++) {
            double w = h[s] - l[s];
            if (!(w >= wmax / 64) || !(w > 0)) continue;
            double ll[6], hh[6];
            for (int t = 0; t < 6; t++) { ll[t] = l[t]; hh[t] = h[t]; }
            ll[s] = hh[s] = 0.5 * (l[s] + h[s]);
            double g = sup_g_box(ll, hh, &q).hi;
            if (isfinite(g) && g < best) { best = g; k = s; }
        }
        axis[i] = k < 0 ? widest : k;
    }
}
