/* The pairs near a triangle's plane in double-double arithmetic: formula.h
 * with every operation in about 106 bits, for cd_mvc_pair.
 *
 * Why: near the plane (elevation below CD_QUAD_ELEVATION) the double
 * formula's weights are 0 / 0 and lose eps / elevation.  They had all been
 * redone in __float128, whose software arithmetic and libquadmath's atan2q
 * took 5.4 us a pair: 308 such pairs were 9% of a tight published cage's
 * bind (pgc_horse, 98 triangles).  Double-double does the same steps on
 * the double hardware in 1.0 us.  The extreme pairs (below, and far pairs
 * beyond CD_QUAD_FAR2) stay in quad, as before.
 *
 * The arctangent: atan(t) = atan(j / 128) + atan(r), r = (t - j/128) / (1 +
 * t j/128), |r| <= 1/256, by a table (tools/dd_atan_table.py) and 7 terms
 * of its series (truncation 1e-35). */
#include "mvc/near_plane.h"
#include "mvc/dd_atan_table.h"
#include <math.h>

/* Double-double needs the operations rounded one by one (no fused
 * multiply-adds), whatever the build's flags (double_double.h, included by
 * near_plane.h, says so for its own functions). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

/* The pairs taken here, and their error: the same algorithm as quad's, so
 * its error is quad's times 2^9 (about 5e-32 a step), magnified by what
 * the inputs cancel.  Pairs where that could pass 1e-17 of the weights'
 * scale stay in quad:
 *  - far pairs (beyond CD_QUAD_FAR2; cd_mvc_pair does not send them,
 *    but its test overflows for huge coordinates);
 *  - elevation |det| / (|N| dmin) below CD_DD_MIN_ELEVATION (outside a
 *    triangle near its plane the mean vector cancels as elevation / (d /
 *    edge)^2, d / edge <= 64 here);
 *  - det below CD_DD_MIN_DET of |a_0| |e_0| |e_2| (a point nearly in the
 *    plane of a sliver: det's own cancellation);
 *  - x near the line of an edge: |a_k x e_k| below CD_DD_MIN_SINE |a_k| |e_k|;
 *  - inputs that are not finite, or lengths that could reach the
 *    subnormals in products of three once scaled (below CD_DD_SMALLEST of
 *    the farthest corner).  Scaled, the coordinates are within 2^54 of the
 *    scale (doubles' differences), far inside the split's range, and the
 *    estimates below, worked out from the scaled values, cannot overflow;
 *  - builds where double-double is not exact (CD_DD_EXACT). */
#define CD_DD_MIN_ELEVATION 1e-10
#define CD_DD_MIN_DET 1e-12
#define CD_DD_MIN_SINE 1e-8
#define CD_DD_SMALLEST 0x1p-200

static int dd_less(cd_dd a, cd_dd b) { return a.hi < b.hi || (a.hi == b.hi && a.lo < b.lo); }

static cd_dd dd_abs(cd_dd a) { return a.hi < 0 || (a.hi == 0 && a.lo < 0) ? dd_neg(a) : a; }

cd_dd cd_dd_angle(cd_dd s, cd_dd d)
{
    const cd_dd ad = dd_abs(d);
    const int s_big = dd_less(ad, s);
    const cd_dd small = s_big ? ad : s, big = s_big ? s : ad; /* t = small / big in [0, 1] */
    const int j = (int)(small.hi / big.hi * CD_DD_ATAN_STEPS + 0.5);
    const double q = (double)j / CD_DD_ATAN_STEPS; /* exact */
    /* r = (t - q) / (1 + t q), as one division */
    const cd_dd r = dd_div(dd_sub(small, dd_mul_d(big, q)), dd_add(big, dd_mul_d(small, q)));
    const cd_dd r2 = dd_mul(r, r);
    cd_dd series = CD_DD_ATAN_SERIES[CD_DD_ATAN_TERMS - 1];
    for (int k = CD_DD_ATAN_TERMS - 2; k >= 0; k--) series = dd_add(dd_mul(series, r2), CD_DD_ATAN_SERIES[k]);
    cd_dd a = dd_add(CD_DD_ATAN_TABLE[j], dd_mul(r, series)); /* atan(t) in [0, pi/4] */
    if (s_big) a = dd_sub(CD_DD_PI_2, a);                     /* atan(s / |d|) in [0, pi/2] */
    return d.hi < 0 ? dd_sub(CD_DD_PI, a) : a;
}

int cd_mvc_pair_near_plane(const cd_tri_geom *tg, const double x[3], double w[3])
{
    /* 1. The scale, a power of two (exact; the weights scale as 1 / length)
     * that puts the farthest corner's largest coordinate difference in [1,
     * 2), from differences alone (no squares to overflow). */
    double far = 0;
    for (int j = 0; j < 3; j++) {
        if (!isfinite(x[j])) return 0;
        for (int k = 0; k < 3; k++) {
            if (!isfinite(tg->p[k][j])) return 0;
            far = fmax(far, fabs(tg->p[k][j] - x[j]));
        }
    }
    if (!CD_DD_EXACT || !(far > 0 && far < INFINITY)) return 0;
    const double scale = ldexp(1.0, -ilogb(far));

    /* 2. Whether the pair is for double-double (see above), by double
     * estimates from the scaled values (all of them about 1 or below). */
    double a[3][3], e[3][3], a_len[3], e_len[3], normal[3], sine = INFINITY;
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) a[k][j] = tg->p[k][j] * scale - x[j] * scale;
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) e[k][j] = a[k == 2 ? 0 : k + 1][j] - a[k][j];
    for (int k = 0; k < 3; k++) {
        const double *ak = a[k], *ek = e[k];
        const double c[3] = {ak[1] * ek[2] - ak[2] * ek[1], ak[2] * ek[0] - ak[0] * ek[2],
                             ak[0] * ek[1] - ak[1] * ek[0]};
        a_len[k] = sqrt(ak[0] * ak[0] + ak[1] * ak[1] + ak[2] * ak[2]);
        e_len[k] = sqrt(ek[0] * ek[0] + ek[1] * ek[1] + ek[2] * ek[2]);
        sine = fmin(sine, sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]) / (a_len[k] * e_len[k]));
    }
    normal[0] = e[2][1] * e[0][2] - e[2][2] * e[0][1]; /* (p1 - p0) x (p2 - p0) = e0 x -e2 */
    normal[1] = e[2][2] * e[0][0] - e[2][0] * e[0][2];
    normal[2] = e[2][0] * e[0][1] - e[2][1] * e[0][0];
    const double nlen = sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
    const double det_d = fabs(a[0][0] * normal[0] + a[0][1] * normal[1] + a[0][2] * normal[2]);
    const double dmin = fmin(fmin(a_len[0], a_len[1]), a_len[2]), longest = fmax(fmax(e_len[0], e_len[1]), e_len[2]);
    if (!(dmin >= CD_DD_SMALLEST && fmin(fmin(e_len[0], e_len[1]), e_len[2]) >= CD_DD_SMALLEST &&
          dmin * dmin <= CD_QUAD_FAR2 * longest * longest && det_d >= CD_DD_MIN_ELEVATION * nlen * dmin &&
          det_d >= CD_DD_MIN_DET * a_len[0] * e_len[0] * e_len[2] && sine >= CD_DD_MIN_SINE))
        return 0;

    /* 3. The corners relative to x, the edges and the normal from the
     * corners, all exact or to 2^-106 (quad's steps, in double-double). */
    cd_dd ad[3][3], ed[3][3], n[3], from0[3];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) ad[k][j] = dd_two_diff(tg->p[k][j] * scale, x[j] * scale);
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) ed[k][j] = dd_two_diff(tg->p[k == 2 ? 0 : k + 1][j] * scale, tg->p[k][j] * scale);
    for (int j = 0; j < 3; j++) from0[j] = dd_neg(ed[2][j]); /* p2 - p0, exactly -(p0 - p2) */
    dd_cross(ed[0], from0, n);
    const cd_dd det = dd_dot3(ad[0], n);

    /* 4. formula.h: c_k = a_k x e_k, theta_k = atan2(|c_k|, a_k . a_k+1),
     * m = -1/2 sum_k theta_k / |c_k| c_k, w_i = m . c_i+1 / det. */
    cd_dd c[3][3], g[3], m[3];
    for (int k = 0; k < 3; k++) {
        dd_cross(ad[k], ed[k], c[k]);
        const cd_dd s = dd_sqrt(dd_dot3(c[k], c[k])), dot = dd_dot3(ad[k], ad[k == 2 ? 0 : k + 1]);
        /* theta / sin(theta) -> 1 on the extension of an edge (s = 0, dot > 0) */
        g[k] = s.hi > 0 ? dd_div(cd_dd_angle(s, dot), s) : dot.hi > 0 ? dd_div(dd_from(1), dot) : dd_from(0);
    }
    for (int j = 0; j < 3; j++)
        m[j] = dd_add(dd_add(dd_mul(g[0], c[0][j]), dd_mul(g[1], c[1][j])), dd_mul(g[2], c[2][j]));
    const cd_dd factor = dd_div(dd_from(-0.5), det); /* the -1/2 and 1 / det */
    for (int i = 0; i < 3; i++) {
        const cd_dd wi = dd_mul(dd_dot3(m, c[i == 2 ? 0 : i + 1]), factor);
        w[i] = (wi.hi + wi.lo) * scale;
    }
    return 1;
}
