/* qs_math.h -- header-only natural exponential and logarithm (C99, no libm).
 *
 *   static inline double qs_exp(double x);   static inline float qs_expf(float x);
 *   static inline double qs_log(double x);   static inline float qs_logf(float x);
 *
 * Meant to replace exp()/log() inside generated controller code, where they are called a
 * handful of times per step (|y|^a = exp(a*log(|y|))): being inline they cost no call,
 * need no errno handling and interleave with the surrounding arithmetic.
 *
 * Rules kept: arithmetic and bit copies (memcpy to/from uint64_t/uint32_t) only, no libm,
 * no writable state, no heap, no recursion; read-only tables of 3 KiB (log), 1 KiB (exp),
 * 192 B (logf) and 256 B (expf).  The only data-dependent branches are for special inputs
 * (log: x <= 0, subnormal, inf, NaN; exp: |x| >= 512 (expf: 64), inf, NaN), all cold in
 * normal use; those go to an out-of-line function (GCC/Clang) so each inlined call stays
 * small.  Correct under IEEE-754 binary64/binary32 arithmetic with round-to-nearest and
 * FLT_EVAL_METHOD 0 (x86-64 SSE, AArch64, Cortex-M FPU), with or without FMA contraction
 * (every product that must be exact is exact, so fusing it changes nothing); do not build
 * with -ffast-math (it may reassociate the error-compensation steps away).
 *
 * Method (tables as in the ARM optimized-routines exp/log, but no near-1 special path):
 *   log:  x = 2^k z, z in [0x1.5fp-1, 0x1.5fp0), split into 128 cells by the top bits of
 *         z (16 for logf); cell i has invc ~ 1/centre with 26 (logf: 12) significant bits,
 *         and the cell around 1 has invc = 1.  Then r = z*invc - 1 is computed EXACTLY as
 *         a double-double (z split by masking: both partial products are exact), and
 *         log(x) = k*ln2 + log(1/invc) + log1p(r), log1p(r) = r + r^2*Q(r) (minimax,
 *         |r| <= 2^-8, logf 2^-5).  k*ln2_hi + logc_hi is exact by construction
 *         (logc_hi is rounded to a multiple of 2^-43, logf 2^-17), and it is added to r
 *         with Fast2Sum, so the result has one large rounding.  Around 1 the cell with
 *         invc = 1 makes the result r + r^2*Q(r) with r = x - 1 exact: full relative
 *         accuracy without a branch.
 *   exp:  k = round(x*N/ln2) (N = 64, expf 32), r = x - k*ln2/N (ln2/N in two parts),
 *         e^x = 2^(k/N) * e^r, 2^(k/N) = 2^floor(k/N) * T[k mod N] * (1 + tail), the
 *         exponent added to the table entry's bits; e^r - 1 = r + r^2*Q(r) (minimax,
 *         |r| <= ln2/128), result = scale + scale*(tail + r + r^2*Q(r)).  Near overflow
 *         and for subnormal results the scaling is done in two steps.
 *
 * Table generation (mpmath, 80 digits): invc = 1/((zlo+zhi)/2) rounded to 26 (12) bits,
 * logc = -log(invc), logc_hi = logc rounded to a multiple of 2^-43 (2^-17), logc_lo =
 * logc - logc_hi; exp: S_j = 2^(j/N) rounded, tail_j = 2^(j/N)/S_j - 1 rounded, entry =
 * bits(S_j) - (j << (52 - 6)) (float: 23 - 5); polynomials from a Remez fit.
 *
 * Accuracy (qs_math_check.c, millions of random inputs, against long double expl/logl;
 * the float versions against double exp/log): max 0.503 ulp (log), 0.537 (exp); over
 * every float (--exhaustive) 0.537 (logf) and 0.538 (expf); results in the subnormal range within 0.76 ulp of the subnormal
 * grid and monotone.  The check program enforces <= 1 ulp.
 */
#ifndef QS_MATH_H
#define QS_MATH_H

#include <stdint.h>
#include <string.h>

#if defined(__GNUC__) || defined(__clang__)
#define QS__UNLIKELY(c) __builtin_expect(!!(c), 0)
/* rare paths: kept out of line so that each inlined call stays small */
#define QS__COLD_FN static __attribute__((noinline, cold, unused))
#else
#define QS__UNLIKELY(c) (c)
#define QS__COLD_FN static inline
#endif

/* ---- bit copies ---------------------------------------------------------------------- */

static inline uint64_t qs__d2u(double x) { uint64_t u; memcpy(&u, &x, sizeof u); return u; }
static inline double qs__u2d(uint64_t u) { double x; memcpy(&x, &u, sizeof x); return x; }
static inline uint32_t qs__f2u(float x) { uint32_t u; memcpy(&u, &x, sizeof u); return u; }
static inline float qs__u2f(uint32_t u) { float x; memcpy(&x, &u, sizeof x); return x; }

/* ---- tables -------------------------------------------------------------------------- */

static const double qs__log_tab[128][3] = { /* invc, logc_hi, logc_lo */
    {0x1.745d178p+0, -0x1.7fafa45d818p-2, 0x1.726d0c811afbfp-45},
    {0x1.724288p+0, -0x1.79e266a7cf8p-2, -0x1.9ec3d2efd18cdp-45},
    {0x1.702e06p+0, -0x1.741d881c678p-2, -0x1.d837949dd3e88p-45},
    {0x1.6e1f768p+0, -0x1.6e60edd8f18p-2, -0x1.716fcfc213042p-46},
    {0x1.6c16c18p+0, -0x1.68ac8421c68p-2, -0x1.0a00f2756f2c5p-45},
    {0x1.6a13cdp+0, -0x1.63003077abp-2, 0x1.db704e731b6cap-45},
    {0x1.6816818p+0, -0x1.5d5bde3996p-2, 0x1.a0fae08a432afp-47},
    {0x1.661ec68p+0, -0x1.57bf74d28dp-2, -0x1.fa8716e5ce002p-46},
    {0x1.642c858p+0, -0x1.522ae0438ap-2, -0x1.ebde08164c2d9p-45},
    {0x1.623fa78p+0, -0x1.4c9e0a0f73p-2, 0x1.e210d5b0ad4aep-45},
    {0x1.605816p+0, -0x1.4718dc171c8p-2, 0x1.f27de0967d6ap-45},
    {0x1.5e75bb8p+0, -0x1.419b42175e8p-2, -0x1.8e2cdec90d7afp-47},
    {0x1.5c98828p+0, -0x1.3c2526cb33p-2, -0x1.82d8cb6053b7cp-46},
    {0x1.5ac0568p+0, -0x1.36b676dde1p-2, -0x1.164f530f08ec4p-46},
    {0x1.58ed23p+0, -0x1.314f1e0536p-2, 0x1.8e29ed3213d48p-45},
    {0x1.571ed4p+0, -0x1.2bef087dc9p-2, -0x1.a956a4a50e2c9p-45},
    {0x1.5555558p+0, -0x1.269621934d8p-2, -0x1.c8fc1df5c090bp-45},
    {0x1.5390948p+0, -0x1.214456a2eb8p-2, -0x1.a85cdba46ab12p-47},
    {0x1.51d07e8p+0, -0x1.1bf995a9a68p-2, -0x1.ca22451474e1p-45},
    {0x1.5015018p+0, -0x1.16b5cd4ccf8p-2, -0x1.b9599b7a59523p-45},
    {0x1.4e5e0a8p+0, -0x1.1178e84a7e8p-2, 0x1.c217263a5ed82p-45},
    {0x1.4cab888p+0, -0x1.0c42d6a016p-2, -0x1.7181cd63cedecp-45},
    {0x1.4afd6ap+0, -0x1.071385f4d58p-2, -0x1.89c5b16ed4d3cp-48},
    {0x1.49539ep+0, -0x1.01eae4aa6c8p-2, 0x1.701141487e43fp-46},
    {0x1.47ae148p+0, -0x1.f991c6eb3bp-3, -0x1.bcbccca0cdf85p-46},
    {0x1.460cbc8p+0, -0x1.ef5ade51dp-3, 0x1.a212565bb8e0cp-51},
    {0x1.446f868p+0, -0x1.e530f10671p-3, -0x1.101e7605959bp-51},
    {0x1.42d6628p+0, -0x1.db13dbe949p-3, 0x1.b021f37157a0cp-45},
    {0x1.4141418p+0, -0x1.d10380b656p-3, 0x1.8718e75b1e0cep-47},
    {0x1.3fb014p+0, -0x1.c6ffbc8f01p-3, 0x1.1ecf2c5962a7dp-48},
    {0x1.3e22ccp+0, -0x1.bd0874c3bep-3, 0x1.d520459536c0bp-45},
    {0x1.3c995a8p+0, -0x1.b31d86e1bdp-3, 0x1.c55e64ea90c74p-47},
    {0x1.3b13b1p+0, -0x1.a93ed248aep-3, 0x1.87b4350574169p-45},
    {0x1.3991c3p+0, -0x1.9f6c420889p-3, -0x1.986246866daecp-45},
    {0x1.381381p+0, -0x1.95a5ac5f7p-3, -0x1.7d118589d0985p-47},
    {0x1.3698dfp+0, -0x1.8beafd1b9p-3, 0x1.765f8aaee9299p-47},
    {0x1.3521cf8p+0, -0x1.823c15051ap-3, -0x1.e00139a619ca3p-46},
    {0x1.33ae458p+0, -0x1.7898d6f045p-3, 0x1.c7588f0930dfcp-46},
    {0x1.323e348p+0, -0x1.6f0127cf57p-3, 0x1.514d6e59c6165p-45},
    {0x1.30d19p+0, -0x1.6574eb68c1p-3, -0x1.9cd8b2c3c1922p-46},
    {0x1.2f684cp+0, -0x1.5bf407b544p-3, 0x1.27823eb67ed71p-46},
    {0x1.2e025cp+0, -0x1.527e5e2a1bp-3, -0x1.633d8e5697d9cp-45},
    {0x1.2c9fb5p+0, -0x1.4913d9433bp-3, -0x1.57ef554fe1cd3p-45},
    {0x1.2b404bp+0, -0x1.3fb45ba193p-3, 0x1.cd8697e6981d2p-45},
    {0x1.29e4128p+0, -0x1.365fca3159p-3, -0x1.586a823400134p-51},
    {0x1.288b01p+0, -0x1.2d160fb068p-3, -0x1.38a48cb7ff603p-47},
    {0x1.27350b8p+0, -0x1.23d7126c9cp-3, -0x1.00cc18fd3dd93p-46},
    {0x1.25e227p+0, -0x1.1aa2b7aa3fp-3, -0x1.ca75d4438985p-45},
    {0x1.249249p+0, -0x1.1178e7227ep-3, -0x1.1eb78ce2cb29cp-45},
    {0x1.2345678p+0, -0x1.08598b15e4p-3, 0x1.7e625b00991c5p-45},
    {0x1.21fb78p+0, -0x1.fe89129dbep-4, 0x1.535d64fa115a7p-45},
    {0x1.20b471p+0, -0x1.ec739b60a2p-4, 0x1.dca91afe4ec6ep-45},
    {0x1.1f7048p+0, -0x1.da72783844p-4, -0x1.a81401fa7c1dep-46},
    {0x1.1e2ef38p+0, -0x1.c8857d33c4p-4, -0x1.63e5f8659a6fdp-45},
    {0x1.1cf06bp+0, -0x1.b6ac8afad6p-4, 0x1.399882bf69c3p-46},
    {0x1.1bb4a4p+0, -0x1.a4e763cb1cp-4, 0x1.e42f6b9440873p-47},
    {0x1.1a7b96p+0, -0x1.9335e4d594p-4, -0x1.3105c3abd3d2fp-45},
    {0x1.194538p+0, -0x1.8197e2740ep-4, -0x1.f7fdcf96ff8a2p-47},
    {0x1.181181p+0, -0x1.700d2f4eacp-4, -0x1.c004da99c3188p-49},
    {0x1.16e0688p+0, -0x1.5e95a3b17ap-4, 0x1.c6a5c7c5d2d9bp-45},
    {0x1.15b1e6p+0, -0x1.4d31165208p-4, 0x1.53c2582f4d745p-48},
    {0x1.1485f1p+0, -0x1.3bdf5c4d1ep-4, -0x1.cc515a5db8e5ap-45},
    {0x1.135c81p+0, -0x1.2aa0492472p-4, 0x1.0b82cae9c78adp-45},
    {0x1.12358e8p+0, -0x1.1973bdac66p-4, 0x1.532b7960d9c5fp-45},
    {0x1.111111p+0, -0x1.08598a59e4p-4, 0x1.7e7dd7009a581p-46},
    {0x1.0fef01p+0, -0x1.eea31a206cp-5, 0x1.e14c24fc95ea3p-47},
    {0x1.0ecf568p+0, -0x1.ccb7357ddcp-5, 0x1.a842447dc55b6p-46},
    {0x1.0db20a8p+0, -0x1.aaef2bffbp-5, -0x1.0fbd1f53bb295p-45},
    {0x1.0c9715p+0, -0x1.894aa1c9fcp-5, 0x1.979b5d05a2628p-46},
    {0x1.0b7e6fp+0, -0x1.67c9568d4cp-5, 0x1.2d55fec115444p-47},
    {0x1.0a68108p+0, -0x1.466ae8a2ep-5, 0x1.c1bcc75be8111p-45},
    {0x1.0953f38p+0, -0x1.252f3108dp-5, -0x1.83daaa021acc8p-45},
    {0x1.0842108p+0, -0x1.0415d81e74p-5, -0x1.111805cf1d6a9p-47},
    {0x1.0732608p+0, -0x1.c63d25e148p-6, -0x1.573d9ff9e3e71p-45},
    {0x1.0624ddp+0, -0x1.8492470c9p-6, 0x1.aa8fe325b09afp-45},
    {0x1.05197f8p+0, -0x1.432a92f98p-6, -0x1.9812092863828p-47},
    {0x1.041041p+0, -0x1.0205648938p-6, 0x1.3dc6b06e2f7fdp-45},
    {0x1.03091b8p+0, -0x1.8244a0f89p-7, 0x1.75d8e1a7400f3p-45},
    {0x1.020408p+0, -0x1.01014f589p-7, 0x1.0c96b999d413ep-46},
    {0x1.010101p+0, -0x1.008054958p-8, -0x1.166aecb31c67ap-45},
    {0x1p+0, 0.0, 0.0},
    {0x1.fc07fp-1, 0x1.fe02b6b1p-8, 0x1.9e43f0dda563ap-46},
    {0x1.f81f82p-1, 0x1.fc0a890fcp-7, 0x1.f207cf6d3a147p-50},
    {0x1.f4465ap-1, 0x1.7b91acfd58p-6, 0x1.88e1893fa9f13p-45},
    {0x1.f07c1fp-1, 0x1.f829b1e78p-6, 0x1.980367c7e0a0fp-45},
    {0x1.ecc07bp-1, 0x1.39e87ebfecp-5, -0x1.4ef2ff525b925p-48},
    {0x1.e9131a8p-1, 0x1.774593832cp-5, 0x1.d008734f2ff84p-45},
    {0x1.e573ac8p-1, 0x1.b42dd82198p-5, -0x1.c81ea65d66d19p-46},
    {0x1.e1e1e2p-1, 0x1.f0a30a0118p-5, -0x1.d589e8336993cp-45},
    {0x1.de5d6ep-1, 0x1.1653710a38p-4, -0x1.47356768ed653p-46},
    {0x1.dae6078p-1, 0x1.341d78b1bep-4, -0x1.c5e61ccf91757p-45},
    {0x1.d77b658p-1, 0x1.51b0722862p-4, -0x1.efc02e1c6d6e9p-46},
    {0x1.d41d42p-1, 0x1.6f0d272e56p-4, 0x1.69977c9334fdap-45},
    {0x1.d0cb59p-1, 0x1.8c345d131ap-4, -0x1.37bf74d2f570fp-46},
    {0x1.cd85688p-1, 0x1.a926d434aep-4, -0x1.538e4e85ba8e2p-45},
    {0x1.ca4b308p-1, 0x1.c5e5477dbcp-4, 0x1.d10a7d85f7a6ep-46},
    {0x1.c71c72p-1, 0x1.e27074e2bp-4, -0x1.a302c2af05591p-45},
    {0x1.c3f8fp-1, 0x1.fec9141dbep-4, 0x1.576545ca33e9dp-45},
    {0x1.c0e07p-1, 0x1.0d77e8cd09p-3, -0x1.a599688e7069ep-47},
    {0x1.bdd2b88p-1, 0x1.1b72adc6f6p-3, 0x1.e81765811ab87p-45},
    {0x1.bacf918p-1, 0x1.29552e91ffp-3, 0x1.490b417717db8p-45},
    {0x1.b7d6c4p-1, 0x1.371fc161e9p-3, -0x1.16c064d27fae5p-48},
    {0x1.b4e81b8p-1, 0x1.44d2b5e4b8p-3, -0x1.7062f6135f743p-46},
    {0x1.b20364p-1, 0x1.526e5e5a1bp-3, 0x1.0de9b90075bbap-45},
    {0x1.af286cp-1, 0x1.5ff3060a79p-3, 0x1.ea6439f0fa58ep-46},
    {0x1.ac57018p-1, 0x1.6d60ff459dp-3, 0x1.0e9e723b34353p-46},
    {0x1.a98ef6p-1, 0x1.7ab890410ep-3, -0x1.bdb8072534a2dp-45},
    {0x1.a6d01a8p-1, 0x1.87fa05f60dp-3, -0x1.bbd3b3fdbfdffp-45},
    {0x1.a41a418p-1, 0x1.9525aa7f45p-3, 0x1.ad3bd04c1f09ep-45},
    {0x1.a16d3f8p-1, 0x1.a23bc2722bp-3, 0x1.58d371c46c9dbp-45},
    {0x1.9ec8e98p-1, 0x1.af3c94000cp-3, -0x1.8a9e33fed5211p-52},
    {0x1.9c2d15p-1, 0x1.bc2866ead9p-3, -0x1.94dbe318bbe7ep-46},
    {0x1.9999998p-1, 0x1.c8ff7cf9aap-3, -0x1.7784f689f7989p-45},
    {0x1.970e4f8p-1, 0x1.d5c216b8fcp-3, -0x1.1ba917bca681bp-45},
    {0x1.948b1p-1, 0x1.e27075e2afp-3, 0x1.7374f543f5465p-46},
    {0x1.920fb48p-1, 0x1.ef0add51c6p-3, -0x1.b25615c869ea7p-45},
    {0x1.8f9c19p-1, 0x1.fb9186b5e4p-3, -0x1.d56eaab993d31p-47},
    {0x1.8d3019p-1, 0x1.040258d74dp-2, 0x1.051009ef23164p-48},
    {0x1.8acb91p-1, 0x1.0a324e0f39p-2, 0x1.c6c7e7ef400cep-47},
    {0x1.886e5fp-1, 0x1.1058bfb6e48p-2, 0x1.6a8f5fd055b4ap-45},
    {0x1.8618618p-1, 0x1.1675cacaba8p-2, -0x1.f1fa63382a89ap-46},
    {0x1.83c9778p-1, 0x1.1c898c88998p-2, 0x1.fb614e8e7cc95p-46},
    {0x1.8181818p-1, 0x1.22941fc0f78p-2, 0x1.65a262853da77p-46},
    {0x1.7f406p-1, 0x1.2895a0bde88p-2, -0x1.5c214b6d05aeap-46},
    {0x1.7d05f4p-1, 0x1.2e8e2bee12p-2, -0x1.67a1e99b7212dp-45},
    {0x1.7ad2208p-1, 0x1.347dd9cf88p-2, -0x1.558f394c57e56p-45},
    {0x1.78a4c8p-1, 0x1.3a64c596948p-2, -0x1.0b0c6865189b5p-45},
    {0x1.767dce8p-1, 0x1.404307c26a8p-2, -0x1.b6babed994f57p-50},
};
static const float qs__logf_tab[16][3] = { /* invc, logc_hi, logc_lo */
    {0x1.642p+0f, -0x1.5206p-2f, -0x1.bfa30cp-19f},
    {0x1.556p+0f, -0x1.26b6p-2f, -0x1.049a84p-21f},
    {0x1.47ap+0f, -0x1.f938p-3f, -0x1.c4e72ep-19f},
    {0x1.3b2p+0f, -0x1.a99p-3f, 0x1.2dc748p-19f},
    {0x1.2f6p+0f, -0x1.5bbcp-3f, -0x1.7c5012p-25f},
    {0x1.24ap+0f, -0x1.11d8p-3f, -0x1.cbc52p-20f},
    {0x1.1a8p+0f, -0x1.9378p-4f, 0x1.0d5536p-19f},
    {0x1.112p+0f, -0x1.0938p-4f, -0x1.853a1cp-20f},
    {0x1.084p+0f, -0x1.03dp-5f, -0x1.76179cp-19f},
    {0x1p+0f, 0.0f, 0.0f},
    {0x1.e1ep-1f, 0x1.f0cp-5f, 0x1.86088cp-20f},
    {0x1.c72p-1f, 0x1.e25p-4f, 0x1.dc0abcp-22f},
    {0x1.af2p-1f, 0x1.601cp-3f, -0x1.f1230ap-20f},
    {0x1.99ap-1f, 0x1.c8ep-3f, -0x1.068caep-20f},
    {0x1.862p-1f, 0x1.1662p-2f, -0x1.a89a32p-21f},
    {0x1.746p-1f, 0x1.461p-2f, 0x1.78538cp-19f},
};
static const uint64_t qs__exp_tab[128] = { /* tail, sbits - (j << 46) */
    0x0000000000000000, 0x3ff0000000000000, 0xbc7160139cd8dc5d, 0x3fefec9a3e778061,
    0x3c8cd2523567f613, 0x3fefd9b0d3158574, 0x3c60f74e61e6c861, 0x3fefc74518759bc8,
    0x3c979aa65d837b6d, 0x3fefb5586cf9890f, 0x3c3ebe3d702f9cd1, 0x3fefa3ec32d3d1a2,
    0xbc9556522a2fbd0e, 0x3fef9301d0125b51, 0xbc91c923b9d5f416, 0x3fef829aaea92de0,
    0xbc801b15eaa59348, 0x3fef72b83c7d517b, 0x3c8b898c3f1353bf, 0x3fef635beb6fcb75,
    0x3c9aecf73e3a2f60, 0x3fef54873168b9aa, 0x3c8a6f4144a6c38d, 0x3fef463b88628cd6,
    0x3c968efde3a8a894, 0x3fef387a6e756238, 0x3c80472b981fe7f2, 0x3fef2b4565e27cdd,
    0x3c82f7e16d09ab31, 0x3fef1e9df51fdee1, 0x3c8b3782720c0ab4, 0x3fef1285a6e4030b,
    0x3c834d754db0abb6, 0x3fef06fe0a31b715, 0x3c8fdd395dd3f84a, 0x3feefc08b26416ff,
    0xbc924aedcc4b5068, 0x3feef1a7373aa9cb, 0xbc71d1e83e9436d2, 0x3feee7db34e59ff7,
    0x3c859f48a72a4c6d, 0x3feedea64c123422, 0xbc58a78f4817895b, 0x3feed60a21f72e2a,
    0x3c4363ed60c2ac11, 0x3feece086061892d, 0x3c6ecce1daa10379, 0x3feec6a2b5c13cd0,
    0x3c7690cebb7aafb0, 0x3feebfdad5362a27, 0xbc8f94340071a38e, 0x3feeb9b2769d2ca7,
    0xbc78dec6bd0f385f, 0x3feeb42b569d4f82, 0x3c93350518fdd78e, 0x3feeaf4736b527da,
    0x3c9063e1e21c5409, 0x3feeab07dd485429, 0x3c9432e62b64c035, 0x3feea76f15ad2148,
    0xbc8c33c53bef4da8, 0x3feea47eb03a5585, 0xbc93cedd78565858, 0x3feea23882552225,
    0xbc93b3efbf5e2228, 0x3feea09e667f3bcd, 0xbc6367efb86da9ee, 0x3fee9fb23c651a2f,
    0xbc781f647e5a3ecf, 0x3fee9f75e8ec5f74, 0xbc8619321e55e68a, 0x3fee9feb564267c9,
    0xbc7b32dcb94da51d, 0x3feea11473eb0187, 0x3c65ebe1abd66c55, 0x3feea2f336cf4e62,
    0xbc9369b6f13b3734, 0x3feea589994cce13, 0xbc94d450d872576e, 0x3feea8d99b4492ed,
    0x3c8db72fc1f0eab4, 0x3feeace5422aa0db, 0x3c7bf68359f35f44, 0x3feeb1ae99157736,
    0xbc5da9b88b6c1e29, 0x3feeb737b0cdc5e5, 0xbc92434322f4f9aa, 0x3feebd829fde4e50,
    0x3c71affc2b91ce27, 0x3feec49182a3f090, 0xbc87c50422622263, 0x3feecc667b5de565,
    0xbc91bbd1d3bcbb15, 0x3feed503b23e255d, 0x3c8469846e735ab3, 0x3feede6b5579fdbf,
    0x3c8c1a7792cb3387, 0x3feee89f995ad3ad, 0xbc55c3d956dcaeba, 0x3feef3a2b84f15fb,
    0xbc68d6f438ad9334, 0x3feeff76f2fb5e47, 0x3c74ffd70a5fddcd, 0x3fef0c1e904bc1d2,
    0x3c736eae30af0cb3, 0x3fef199bdd85529c, 0x3c84e08fd10959ac, 0x3fef27f12e57d14b,
    0x3c676b2c6c921968, 0x3fef3720dcef9069, 0xbc8fad5d3ffffa6f, 0x3fef472d4a07897c,
    0x3c74a385a63d07a7, 0x3fef5818dcfba487, 0x3c8e5a50d5c192ac, 0x3fef69e603db3285,
    0xbc82d52107b43e1f, 0x3fef7c97337b9b5f, 0x3c74b604603a88d3, 0x3fef902ee78b3ff6,
    0xbc8ff7128fd391f0, 0x3fefa4afa2a490da, 0x3c8ec3bc41aa2008, 0x3fefba1bee615a27,
    0x3c8a64a931d185ee, 0x3fefd0765b6e4540, 0x3c77893b4d91cd9d, 0x3fefe7c1819e90d8,
};
static const uint32_t qs__expf_tab[64] = { /* tail, sbits - (j << 18) */
    0x00000000u, 0x3f800000u, 0xb34a3a0au, 0x3f7ecd87u, 0x3346cb6au, 0x3f7daac3u,
    0xb36ed17eu, 0x3f7c980fu, 0xb24e0611u, 0x3f7b95c2u, 0xb3517dd9u, 0x3f7aa43au,
    0x334b2482u, 0x3f79c3d3u, 0xb31586deu, 0x3f78f4f0u, 0x33092801u, 0x3f7837f0u,
    0xb2e6f467u, 0x3f778d3au, 0x331b85f2u, 0x3f76f532u, 0x3099b6f1u, 0x3f767043u,
    0xb3051aa8u, 0x3f75fed7u, 0xb2e2a0dau, 0x3f75a15bu, 0xb2006c56u, 0x3f75583fu,
    0xb3365942u, 0x3f7523f6u, 0x329302aeu, 0x3f7504f3u, 0x32c595dcu, 0x3f74fbafu,
    0xb302e5a2u, 0x3f7508a4u, 0xb28e10a1u, 0x3f752c4du, 0x31b3d0e5u, 0x3f75672au,
    0xb31a472bu, 0x3f75b9beu, 0x31d1daf2u, 0x3f76248cu, 0xb305bf64u, 0x3f76a81eu,
    0xb27ce182u, 0x3f7744fdu, 0xb2f26443u, 0x3f77fbb8u, 0xb1b4b0dau, 0x3f78ccdfu,
    0xb1da8a8fu, 0x3f79b907u, 0xb1d290beu, 0x3f7ac0c7u, 0xb2d5b899u, 0x3f7be4bau,
    0x31b0a147u, 0x3f7d257du, 0xb2156afcu, 0x3f7e83b3u,
};

/* ---- double log ----------------------------------------------------------------------- */

static inline double qs_log(double x)
{
    /* ln2_hi has 32 significant bits: k*ln2_hi is exact and a multiple of 2^-32. */
    const double ln2_hi = 0x1.62e42fee00000p-1;
    const double ln2_lo = 0x1.a39ef35793c76p-33;
    /* log1p(r) = r + r^2*Q(r), |Q - (log1p(r)-r)/r^2| < 2^-55.9 for |r| <= 2^-8 */
    const double A0 = -0.5;
    const double A1 = 0x1.5555555555557p-2;
    const double A2 = -0x1.ffffffff6f6bap-3;
    const double A3 = 0x1.999999988a4aep-3;
    const double A4 = -0x1.5556d61b716d8p-3;
    const double A5 = 0x1.2494112bf157fp-3;
    const uint64_t off = UINT64_C(0x3fe5f00000000000); /* 0x1.5fp-1: 1.0 is a cell centre */
    uint64_t ix = qs__d2u(x), tmp;
    uint32_t hx = (uint32_t)(ix >> 32);
    unsigned i;
    int k;
    double z, zh, zl, invc, a, b, rh, rl, kd, w, hi, lo, r2, r4, p;

    /* One unsigned compare catches x < 2^-1022 (incl. zeros, subnormals), x < 0, inf, NaN. */
    if (QS__UNLIKELY(hx - 0x00100000u >= 0x7ff00000u - 0x00100000u)) {
        if ((ix << 1) == 0)
            return qs__u2d(UINT64_C(0xfff0000000000000)); /* log(+-0) = -inf */
        if (ix >> 63)
            return qs__u2d(UINT64_C(0x7ff8000000000000)); /* x < 0 (or -NaN): NaN */
        if (hx >= 0x7ff00000u)
            return x + x;                                  /* +inf -> +inf, NaN -> NaN */
        /* subnormal: scale by 2^52 and take 52 off the exponent field (wraps harmlessly,
         * all index arithmetic below is modulo 2^64) */
        ix = qs__d2u(x * 0x1p52) - (UINT64_C(52) << 52);
    }
    /* x = 2^k z, z in [off, 2 off); biased by 2^63 so that k comes out of an unsigned shift */
    tmp = ix + (UINT64_C(0x8000000000000000) - off);
    i = (unsigned)(tmp >> 45) & 127u;
    k = (int)(tmp >> 52) - 2048;
    ix = ix - (tmp & UINT64_C(0xfff0000000000000)) + UINT64_C(0x8000000000000000);
    z = qs__u2d(ix);
    zh = qs__u2d(ix & ~UINT64_C(0x3ffffff)); /* top 27 bits of z */
    zl = z - zh;                             /* the other 26, exact */
    invc = qs__log_tab[i][0];                /* 26 bits */

    /* r = z*invc - 1 as rh + rl: both products are exact, zh*invc - 1 is exact
     * (Sterbenz), and Fast2Sum gives the rounding error of the last addition: exactly
     * when |a| >= |b|, otherwise both are below 2^-25 and rl is off by < 2^-76, far
     * below an ulp of any result outside the centre cell (where r is exact anyway). */
    a = zh * invc - 1.0;
    b = zl * invc;
    rh = a + b;
    rl = (a - rh) + b;

    /* k ln2 + log(c) + r: w is exact; Fast2Sum since |w| >= 2|rh| or w == 0 */
    kd = (double)k;
    w = kd * ln2_hi + qs__log_tab[i][1];
    hi = w + rh;
    lo = (w - hi) + rh;

    r2 = rh * rh;
    r4 = r2 * r2;
    p = (r2 * (A0 + A1 * rh) + r4 * (A2 + A3 * rh)) + (r4 * r2) * (A4 + A5 * rh);
    return hi + (((lo + rl) + (kd * ln2_lo + qs__log_tab[i][2])) + p);
}

/* ---- double exp ----------------------------------------------------------------------- */

/* e^x = scale + scale*tmp, with scale's bits = *sbits (2^(k/64) up to the tail). */
static inline double qs__exp_core(double x, uint64_t *sbits)
{
    const double invln2N = 0x1.71547652b82fep6; /* 64/ln2 */
    const double shift = 0x1.8p52;              /* round to integer: 1.5*2^52 + k */
    const double ln2hiN = 0x1.62e42fefa0000p-7; /* 35 bits: kd*ln2hiN exact */
    const double ln2loN = 0x1.cf79abc9e3b3ap-46;
    /* e^r = 1 + r + r^2*Q(r), relative error < 2^-57.5 for |r| <= ln2/128 */
    const double C2 = 0.4999999999998446;
    const double C3 = 0.1666666666665779;
    const double C4 = 0.041666708213837014;
    const double C5 = 0.008333342236016679;
    double kd, r, r2, tail;
    uint64_t ki, idx;

    kd = x * invln2N + shift;
    ki = qs__d2u(kd);
    kd -= shift;
    r = (x - kd * ln2hiN) - kd * ln2loN; /* the first difference is exact */
    idx = 2 * (ki & 63u);
    tail = qs__u2d(qs__exp_tab[idx]);
    *sbits = qs__exp_tab[idx + 1] + (ki << 46);
    r2 = r * r;
    return (tail + r) + (r2 * (C2 + r * C3) + (r2 * r2) * (C4 + r * C5));
}

/* |x| >= 512, inf, NaN */
QS__COLD_FN double qs__exp_special(double x)
{
    uint64_t sbits;
    double tmp, scale;
    if (x != x)
        return x + x;                                  /* NaN */
    if (x > 0x1.62e42fefa39efp9)                       /* 709.782712893384 = ln(DBL_MAX) */
        return qs__u2d(UINT64_C(0x7ff0000000000000)); /* overflow, +inf (and +inf) */
    if (x < -745.2)                                    /* e^x below half the least subnormal */
        return 0.0;                                    /* (and -inf) */
    tmp = qs__exp_core(x, &sbits);
    if (x > 0) { /* k up to 1024: build 2^(k-1009), multiply by 2^1009 at the end */
        scale = qs__u2d(sbits - (UINT64_C(1009) << 52));
        return (scale + scale * tmp) * 0x1p1009;
    }
    /* k down to -1075: build 2^(k+1022) (normal), result rounds once in the last product */
    scale = qs__u2d(sbits + (UINT64_C(1022) << 52));
    return (scale + scale * tmp) * 0x1p-1022;
}

static inline double qs_exp(double x)
{
    uint64_t sbits;
    double tmp, scale;
    /* |x| >= 512 (exponent field >= 0x408), inf and NaN go the cold way. */
    if (QS__UNLIKELY(((uint32_t)(qs__d2u(x) >> 52) & 0x7ffu) >= 0x408u))
        return qs__exp_special(x);
    tmp = qs__exp_core(x, &sbits);
    scale = qs__u2d(sbits);
    return scale + scale * tmp;
}

/* ---- float log ------------------------------------------------------------------------ */

static inline float qs_logf(float x)
{
    /* ln2_hi has 15 significant bits: k*ln2_hi is exact for |k| < 2^9. */
    const float ln2_hi = 0x1.62e4p-1f;         /* 0x3f317200 */
    const float ln2_lo = 0x1.7f7d1cp-20f;      /* 0x35bfbe8e */
    /* log1p(r) = r + r^2*Q(r), relative error < 2^-30 for |r| <= 2^-5 */
    const float A0 = -4.999999702e-01f;
    const float A1 = 3.333332539e-01f;
    const float A2 = -2.501631975e-01f;
    const float A3 = 2.002098709e-01f;
    const uint32_t off = 0x3f340000u; /* 0x1.68p-1: 1.0 is a cell centre */
    uint32_t ix = qs__f2u(x), tmp;
    unsigned i;
    int k;
    float z, zh, zl, invc, a, b, rh, rl, kd, w, hi, lo, r2, p;

    if (QS__UNLIKELY(ix - 0x00800000u >= 0x7f800000u - 0x00800000u)) {
        if ((ix << 1) == 0)
            return qs__u2f(0xff800000u); /* log(+-0) = -inf */
        if (ix >> 31)
            return qs__u2f(0x7fc00000u); /* x < 0 (or -NaN): NaN */
        if (ix >= 0x7f800000u)
            return x + x;                /* +inf -> +inf, NaN -> NaN */
        ix = qs__f2u(x * 0x1p23f) - (23u << 23); /* subnormal (wraps harmlessly) */
    }
    tmp = ix + (0x80000000u - off);
    i = (unsigned)(tmp >> 19) & 15u;
    k = (int)(tmp >> 23) - 256;
    ix = ix - (tmp & 0xff800000u) + 0x80000000u;
    z = qs__u2f(ix);
    zh = qs__u2f(ix & ~0xfffu); /* top 12 bits */
    zl = z - zh;                /* low 12 bits, exact */
    invc = qs__logf_tab[i][0];  /* 12 bits */
    a = zh * invc - 1.0f; /* exact, as in qs_log */
    b = zl * invc;        /* exact */
    rh = a + b;
    rl = (a - rh) + b;    /* Fast2Sum error (see qs_log) */
    kd = (float)k;
    w = kd * ln2_hi + qs__logf_tab[i][1];
    hi = w + rh;
    lo = (w - hi) + rh;
    r2 = rh * rh;
    p = r2 * (A0 + A1 * rh) + (r2 * r2) * (A2 + A3 * rh);
    return hi + (((lo + rl) + (kd * ln2_lo + qs__logf_tab[i][2])) + p);
}

/* ---- float exp ------------------------------------------------------------------------ */

static inline float qs__expf_core(float x, uint32_t *sbits)
{
    const float invln2N = 0x1.715476p5f;  /* 32/ln2 */
    const float shift = 0x1.8p23f;
    const float ln2hiN = 0x1.63p-6f;      /* 11 bits: kd*ln2hiN exact for |kd| < 2^13 */
    const float ln2loN = -0x1.bd0106p-18f;
    /* e^r = 1 + r + r^2*(C2 + C3 r), relative error < 2^-31 for |r| <= ln2/64 */
    const float C2 = 5.000025034e-01f;
    const float C3 = 1.666676700e-01f;
    float kd, r, tail;
    uint32_t ki, idx;

    kd = x * invln2N + shift;
    ki = qs__f2u(kd);
    kd -= shift;
    r = (x - kd * ln2hiN) - kd * ln2loN;
    idx = 2 * (ki & 31u);
    tail = qs__u2f(qs__expf_tab[idx]);
    *sbits = qs__expf_tab[idx + 1] + (ki << 18);
    return (tail + r) + (r * r) * (C2 + r * C3);
}

/* |x| >= 64, inf, NaN */
QS__COLD_FN float qs__expf_special(float x)
{
    uint32_t sbits;
    float tmp, scale;
    if (x != x)
        return x + x;                  /* NaN */
    if (x > 0x1.62e42ep6f)             /* 88.7228317 (0x42b17217): largest finite result */
        return qs__u2f(0x7f800000u);   /* overflow, +inf */
    if (x < -104.0f)                   /* e^-104 < half the least subnormal */
        return 0.0f;
    tmp = qs__expf_core(x, &sbits);
    if (x > 0) {
        scale = qs__u2f(sbits - (100u << 23));
        return (scale + scale * tmp) * 0x1p100f;
    }
    scale = qs__u2f(sbits + (100u << 23));
    return (scale + scale * tmp) * 0x1p-100f;
}

static inline float qs_expf(float x)
{
    uint32_t sbits;
    float tmp, scale;
    /* |x| >= 64 (exponent field >= 0x85), inf and NaN go the cold way. */
    if (QS__UNLIKELY(((qs__f2u(x) >> 23) & 0xffu) >= 0x85u))
        return qs__expf_special(x);
    tmp = qs__expf_core(x, &sbits);
    scale = qs__u2f(sbits);
    return scale + scale * tmp;
}

#endif /* QS_MATH_H */
