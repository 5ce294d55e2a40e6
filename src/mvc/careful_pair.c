/* The careful path's double-precision pairs: cd_mvc_pair's regular case, the same formula (formula.h) with the same
 * decisions, and an arctangent of its own (no libm call, no errno, no
 * correctly-rounded slow path).
 *
 * Why: on tight published cages 1-2% of the pairs take the careful path,
 * where libm's atan2 (three a pair) and the scalar formula had been 40-55%
 * of the whole bind (1.5x faster on its own).  Pairs that are not regular (on or near the surface
 * within the snap distance, near a triangle's plane, or far from it: quad
 * precision) are left to cd_mvc_pair.
 *
 * The arctangent: Cephes' atan (S. L. Moshier; range reduction by pi/4 and
 * a 4/5 rational approximation, peak relative error 1.2e-16 on [-1, 1]) on
 * t = min(s, |d|) / max(s, |d|), then the octant; theta in [0, pi] as
 * atan2(s, d) for s >= 0.  A few ulp from libm's, far below the double
 * formula's own error where the careful path keeps it (1e-12). */
#include "mvc/mvc.h"
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

/* No contraction into fused multiply-adds, whatever the build's flags
 * (-std=gnu99 lets GCC fuse, clang fuses by default): the scalar and the
 * vector code must round alike (careful_pair/batch_same_bits).  GCC at -O3
 * (no change to the arithmetic): it unrolls the lanes' loops over corners,
 * edges and coordinates and keeps their arrays in registers, where -O2 kept
 * them on the stack (the batch 1.1x faster, hot, in one process). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("O3", "fp-contract=off")
#endif

#define CD_ATAN_PIO2 1.57079632679489661923
#define CD_ATAN_PIO4 0.78539816339744830962
#define CD_ATAN_MOREBITS 6.123233995736765886130e-17 /* pi/2 - CD_ATAN_PIO2 */
/* atan(x) = x + x z P(z) / Q(z), Q monic, for x in [-0.21, 0.66] */
static const double CD_ATAN_P[5] = {-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
                                    -1.228866684490136173410e2, -6.485021904942025371773e1};
static const double CD_ATAN_Q[5] = {2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
                                    4.853903996359136964868e2, 1.945506571482613964425e2};

/* atan2(s, d) for s >= 0 (both finite, not both 0). */
static inline double angle(double s, double d)
{
    const double ad = fabs(d), big = s > ad ? s : ad, small = s > ad ? ad : s;
    /* x = t or (t - 1) / (t + 1) for t = small / big, as one division */
    const int reduce = small > 0.66 * big;
    const double x = (reduce ? small - big : small) / (reduce ? small + big : big), z = x * x;
    const double *P = CD_ATAN_P, *Q = CD_ATAN_Q;
    const double p = (((P[0] * z + P[1]) * z + P[2]) * z + P[3]) * z + P[4];
    const double q = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4];
    double a = x + x * (z * p / q);
    a = reduce ? (a + 0.5 * CD_ATAN_MOREBITS) + CD_ATAN_PIO4 : a; /* atan(t) in [0, pi/4] */
    a = s > ad ? (CD_ATAN_PIO2 - a) + CD_ATAN_MOREBITS : a;       /* atan(s / |d|) in [0, pi/2] */
    return d < 0 ? (2 * CD_ATAN_PIO2 - a) + 2 * CD_ATAN_MOREBITS : a;
}

double cd_mvc_angle(double s, double d) { return angle(s, d); }

int cd_mvc_pair_regular(const cd_cage_geometry *g, int32_t t, const double x[3], double min_elevation, double w[3])
{
    const cd_tri_geom *tg = &g->tris[t];
    double a[3][3], c[3][3], gk[3];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) a[k][j] = tg->p[k][j] - x[j];
    /* cd_mvc_pair's decisions (its height, its bounds) */
    const double det = a[0][0] * tg->normal[0] + a[0][1] * tg->normal[1] + a[0][2] * tg->normal[2];
    const double height = fabs(det) / tg->normal_length;
    /* the nearest corner's squared distance: the elevation test squared
     * (height^2 and dmin^2 both of the size squared, as a's own squares; no
     * square root: the same decisions but for rounding at their boundaries,
     * where either side is as accurate) */
    double dmin2 = INFINITY;
    for (int k = 0; k < 3; k++) dmin2 = fmin(dmin2, a[k][0] * a[k][0] + a[k][1] * a[k][1] + a[k][2] * a[k][2]);
    const double min_elevation2 = min_elevation * min_elevation;
    if (!(height > g->snap && height * height >= min_elevation2 * dmin2 && dmin2 <= CD_QUAD_FAR2 * tg->max_edge2))
        return 0;
    /* formula.h in double */
    for (int k = 0; k < 3; k++) {
        const double *ak = a[k], *ek = tg->edge[k], *an = a[k == 2 ? 0 : k + 1];
        c[k][0] = ak[1] * ek[2] - ak[2] * ek[1];
        c[k][1] = ak[2] * ek[0] - ak[0] * ek[2];
        c[k][2] = ak[0] * ek[1] - ak[1] * ek[0];
        const double s = sqrt(c[k][0] * c[k][0] + c[k][1] * c[k][1] + c[k][2] * c[k][2]);
        const double dot = ak[0] * an[0] + ak[1] * an[1] + ak[2] * an[2];
        /* theta / s, or 1 / dot on the extension of an edge: one division */
        gk[k] = (s > 0 ? angle(s, dot) : dot > 0 ? 1 : 0) / (s > 0 ? s : dot > 0 ? dot : 1);
    }
    /* m = -1/2 sum_k g_k c_k, w_i = m . c_{i+1} / det: the -1/2 and 1/det as one factor (one division) */
    double m[3];
    for (int j = 0; j < 3; j++) m[j] = gk[0] * c[0][j] + gk[1] * c[1][j] + gk[2] * c[2][j];
    const double factor = -0.5 / det;
    for (int i = 0; i < 3; i++) {
        const double *ci = c[i == 2 ? 0 : i + 1];
        w[i] = (m[0] * ci[0] + m[1] * ci[1] + m[2] * ci[2]) * factor;
    }
    return 1;
}

/* ---- CD_PAIR_BATCH pairs at once (careful_lanes.h per instruction set) */

/* The batch's inputs lane by lane (structure of arrays), gathered from the
 * cage geometry: the arithmetic then runs on whole vectors.  The fields
 * in cd_tri_geom's order (p, normal, normal_length, max_edge2), so that
 * field f of the triangle is row f here, then the points' coordinates. */
typedef struct {
    double p[3][3][CD_PAIR_BATCH], n[3][CD_PAIR_BATCH], nlen[CD_PAIR_BATCH], max_edge2[CD_PAIR_BATCH],
        x[3][CD_PAIR_BATCH];
} pair_lanes; /* the edges p[k+1] - p[k] are worked out in the lanes (cd_tri_geom.edge, the same bits) */
_Static_assert(offsetof(cd_tri_geom, normal) == 9 * sizeof(double) &&
                   offsetof(cd_tri_geom, normal_length) == 12 * sizeof(double) &&
                   offsetof(cd_tri_geom, max_edge2) == 13 * sizeof(double) &&
                   sizeof(cd_tri_geom) >= 16 * sizeof(double),
               "cd_tri_geom: the batch's fields first, two rows of 8 doubles");
_Static_assert(offsetof(pair_lanes, n) == 9 * CD_PAIR_BATCH * sizeof(double) &&
                   offsetof(pair_lanes, x) == CD_TRI_GEOM_BATCH_FIELDS * CD_PAIR_BATCH * sizeof(double),
               "pair_lanes: cd_tri_geom's fields as rows, then x");

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define HAVE_LANES 1

/* r[f][l] = r[l][f]: an 8 x 8 transpose of doubles in 24 shuffles */
__attribute__((target("avx512f"))) static inline void transpose_avx512(__m512d r[8])
{
    const __m512i pairs_lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13),
                  pairs_hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
    const __m512i halves_lo = _mm512_setr_epi64(0, 1, 2, 3, 8, 9, 10, 11),
                  halves_hi = _mm512_setr_epi64(4, 5, 6, 7, 12, 13, 14, 15);
    __m512d t[8], u[8];
    for (int i = 0; i < 4; i++) { /* t[2i]: rows 2i, 2i+1 at even fields; t[2i+1] at odd */
        t[2 * i] = _mm512_unpacklo_pd(r[2 * i], r[2 * i + 1]);
        t[2 * i + 1] = _mm512_unpackhi_pd(r[2 * i], r[2 * i + 1]);
    }
    for (int h = 0; h < 2; h++) /* u[4h + f]: rows 4h..4h+3 of fields f and f+4 (f = 0..3) */
        for (int odd = 0; odd < 2; odd++) {
            u[4 * h + odd] = _mm512_permutex2var_pd(t[4 * h + odd], pairs_lo, t[4 * h + 2 + odd]);
            u[4 * h + 2 + odd] = _mm512_permutex2var_pd(t[4 * h + odd], pairs_hi, t[4 * h + 2 + odd]);
        }
    for (int f = 0; f < 4; f++) {
        r[f] = _mm512_permutex2var_pd(u[f], halves_lo, u[4 + f]);
        r[f + 4] = _mm512_permutex2var_pd(u[f], halves_hi, u[4 + f]);
    }
}

#define LANES 8
#define ATTR __attribute__((target("avx512f")))
#define NAME(f) f##_avx512
#define VD __m512d
#define MASK __mmask8
#define LD _mm512_loadu_pd
#define ST _mm512_storeu_pd
#define SET1 _mm512_set1_pd
#define ADD _mm512_add_pd
#define SUB _mm512_sub_pd
#define MUL _mm512_mul_pd
#define DIV _mm512_div_pd
#define SQRT _mm512_sqrt_pd
#define MIN _mm512_min_pd
#define ABS(v) _mm512_castsi512_pd(_mm512_and_epi64(_mm512_castpd_si512(v), _mm512_set1_epi64(INT64_MAX)))
#define GT(a, b) _mm512_cmp_pd_mask(a, b, _CMP_GT_OQ)
#define GE(a, b) _mm512_cmp_pd_mask(a, b, _CMP_GE_OQ)
#define LE(a, b) _mm512_cmp_pd_mask(a, b, _CMP_LE_OQ)
#define LT(a, b) _mm512_cmp_pd_mask(a, b, _CMP_LT_OQ)
#define MAND(a, b) ((__mmask8)((a) & (b)))
#define BLEND(m, yes, no) _mm512_mask_blend_pd(m, no, yes)
#define MASKBITS(m) ((unsigned)(m))
#define TRANSPOSE transpose_avx512
#define LOAD3(p) _mm512_maskz_loadu_pd(0x07, p)
#include "mvc/careful_lanes.h"
#undef LANES
#undef ATTR
#undef NAME
#undef VD
#undef MASK
#undef LD
#undef ST
#undef SET1
#undef ADD
#undef SUB
#undef MUL
#undef DIV
#undef SQRT
#undef MIN
#undef ABS
#undef GT
#undef GE
#undef LE
#undef LT
#undef MAND
#undef BLEND
#undef MASKBITS
#undef TRANSPOSE
#undef LOAD3

/* the same for 4 x 4 in 8 */
__attribute__((target("avx2"))) static inline void transpose_avx2(__m256d r[4])
{
    const __m256d t0 = _mm256_unpacklo_pd(r[0], r[1]), t1 = _mm256_unpackhi_pd(r[0], r[1]);
    const __m256d t2 = _mm256_unpacklo_pd(r[2], r[3]), t3 = _mm256_unpackhi_pd(r[2], r[3]);
    r[0] = _mm256_permute2f128_pd(t0, t2, 0x20);
    r[1] = _mm256_permute2f128_pd(t1, t3, 0x20);
    r[2] = _mm256_permute2f128_pd(t0, t2, 0x31);
    r[3] = _mm256_permute2f128_pd(t1, t3, 0x31);
}

#define LANES 4
#define ATTR __attribute__((target("avx2")))
#define NAME(f) f##_avx2
#define VD __m256d
#define MASK __m256d
#define LD _mm256_loadu_pd
#define ST _mm256_storeu_pd
#define SET1 _mm256_set1_pd
#define ADD _mm256_add_pd
#define SUB _mm256_sub_pd
#define MUL _mm256_mul_pd
#define DIV _mm256_div_pd
#define SQRT _mm256_sqrt_pd
#define MIN _mm256_min_pd
#define ABS(v) _mm256_andnot_pd(_mm256_set1_pd(-0.0), v)
#define GT(a, b) _mm256_cmp_pd(a, b, _CMP_GT_OQ)
#define GE(a, b) _mm256_cmp_pd(a, b, _CMP_GE_OQ)
#define LE(a, b) _mm256_cmp_pd(a, b, _CMP_LE_OQ)
#define LT(a, b) _mm256_cmp_pd(a, b, _CMP_LT_OQ)
#define MAND _mm256_and_pd
#define BLEND(m, yes, no) _mm256_blendv_pd(no, yes, m)
#define MASKBITS(m) ((unsigned)_mm256_movemask_pd(m))
#define TRANSPOSE transpose_avx2
#define LOAD3(p) _mm256_maskload_pd(p, _mm256_setr_epi64x(-1, -1, -1, 0))
#include "mvc/careful_lanes.h"
#endif

int cd_mvc_pair_batch_isa(void)
{
#ifdef HAVE_LANES
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") ? 2 : __builtin_cpu_supports("avx2") ? 1 : 0;
#else
    return 0;
#endif
}

void cd_mvc_pair_batch_on(int isa, const cd_cage_geometry *g, int count, const int32_t *tri, const double *x,
                          double min_elevation, double *w, int *regular)
{
    if (count < 1) return;
#ifdef HAVE_LANES
    const int avx512 = isa == 2, avx2 = isa == 1;
    if (avx512 || avx2) {
        const int lanes = avx512 ? 8 : 4, used = (count + lanes - 1) / lanes * lanes; /* whole vectors */
        pair_lanes in;
        for (int first = 0; first < used; first += lanes)
            if (avx512) stage_avx512(g->tris, tri, x, count, first, &in);
            else stage_avx2(g->tris, tri, x, count, first, &in);
        double out[3][CD_PAIR_BATCH];
        int lanes_regular[CD_PAIR_BATCH];
        /* two vectors at a time where there are two */
        for (int first = 0; first < used; first += 2 * lanes) {
            const int two = used - first > lanes;
            if (avx512)
                (two ? pairs2_avx512 : pairs1_avx512)(&in, first, g->snap, g->near, min_elevation, out, lanes_regular);
            else (two ? pairs2_avx2 : pairs1_avx2)(&in, first, g->snap, g->near, min_elevation, out, lanes_regular);
        }
        for (int l = 0; l < count; l++) {
            regular[l] = lanes_regular[l];
            for (int i = 0; i < 3; i++) w[3 * l + i] = out[i][l];
        }
        return;
    }
#endif
    (void)isa;
    for (int l = 0; l < count; l++)
        regular[l] = (cd_mvc_pair_regular(g, tri[l], x + 3 * l, min_elevation, w + 3 * l) ? CD_PAIR_BATCH_REGULAR : 0) |
                     (cd_pair_near_plane(g, tri[l], x + 3 * l) ? CD_PAIR_BATCH_NEAR_PLANE : 0);
}

void cd_mvc_pair_batch(const cd_cage_geometry *g, int count, const int32_t *tri, const double *x, double min_elevation,
                       double *w, int *regular)
{
    cd_mvc_pair_batch_on(cd_mvc_pair_batch_isa(), g, count, tri, x, min_elevation, w, regular);
}

int cd_mvc_point_batched(const cd_cage_geometry *g, const double x[3], double min_elevation, double *row)
{
    memset(row, 0, sizeof(double) * (size_t)g->vertex_count);
    int32_t tri[CD_PAIR_BATCH];
    double xs[3 * CD_PAIR_BATCH], w[3 * CD_PAIR_BATCH];
    int regular[CD_PAIR_BATCH];
    for (int l = 0; l < CD_PAIR_BATCH; l++) memcpy(xs + 3 * l, x, sizeof(double) * 3);
    for (int32_t t0 = 0; t0 < g->triangle_count; t0 += CD_PAIR_BATCH) {
        const int count = g->triangle_count - t0 < CD_PAIR_BATCH ? (int)(g->triangle_count - t0) : CD_PAIR_BATCH;
        for (int l = 0; l < count; l++) tri[l] = t0 + l;
        cd_mvc_pair_batch(g, count, tri, xs, min_elevation, w, regular);
        for (int l = 0; l < count; l++) {
            const cd_tri_geom *tg = &g->tris[t0 + l];
            double *wl = w + 3 * l;
            if (!(regular[l] & CD_PAIR_BATCH_REGULAR) && cd_mvc_pair(g, t0 + l, x, wl) == CD_PAIR_ON_SURFACE) {
                memset(row, 0, sizeof(double) * (size_t)g->vertex_count);
                for (int k = 0; k < 3; k++) row[tg->v[k]] += wl[k];
                return 1;
            }
            for (int k = 0; k < 3; k++) row[tg->v[k]] += wl[k];
        }
    }
    double sum = 0;
    for (int32_t i = 0; i < g->vertex_count; i++) sum += row[i];
    const double inv = 1 / sum;
    for (int32_t i = 0; i < g->vertex_count; i++) row[i] *= inv;
    return 0;
}
