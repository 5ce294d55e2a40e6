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

#define PIO2 1.57079632679489661923
#define PIO4 0.78539816339744830962
#define MOREBITS 6.123233995736765886130e-17 /* pi/2 - PIO2 */

/* atan2(s, d) for s >= 0 (both finite, not both 0). */
static inline double angle(double s, double d)
{
    const double ad = fabs(d), big = s > ad ? s : ad, small = s > ad ? ad : s;
    const double t = small / big; /* [0, 1] */
    const int reduce = t > 0.66;
    const double x = reduce ? (t - 1) / (t + 1) : t, z = x * x;
    /* atan(x) = x + x z P(z) / Q(z), Q monic, for x in [-0.21, 0.66] */
    static const double P[5] = {-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
                                -1.228866684490136173410e2, -6.485021904942025371773e1};
    static const double Q[5] = {2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
                                4.853903996359136964868e2, 1.945506571482613964425e2};
    const double p = (((P[0] * z + P[1]) * z + P[2]) * z + P[3]) * z + P[4];
    const double q = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4];
    double a = x + x * (z * p / q);
    a = reduce ? (a + 0.5 * MOREBITS) + PIO4 : a; /* atan(t) in [0, pi/4] */
    a = s > ad ? (PIO2 - a) + MOREBITS : a;       /* atan(s / |d|) in [0, pi/2] */
    return d < 0 ? (2 * PIO2 - a) + 2 * MOREBITS : a;
}

double cd_mvc_angle(double s, double d) { return angle(s, d); }

int cd_mvc_pair_regular(const cd_cage_geometry *g, int32_t t, const double x[3], double w[3])
{
    const cd_tri_geom *tg = &g->tris[t];
    double a[3][3], c[3][3], gk[3];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) a[k][j] = tg->p[k][j] - x[j];
    /* cd_mvc_pair's decisions, the same expressions */
    const double det = a[0][0] * tg->normal[0] + a[0][1] * tg->normal[1] + a[0][2] * tg->normal[2];
    const double height = fabs(det) / tg->normal_length;
    double dmin = INFINITY;
    for (int k = 0; k < 3; k++) dmin = fmin(dmin, sqrt(a[k][0] * a[k][0] + a[k][1] * a[k][1] + a[k][2] * a[k][2]));
    if (!(height > g->snap && height >= CD_QUAD_ELEVATION * dmin && dmin * dmin <= CD_QUAD_FAR2 * tg->max_edge2))
        return 0;
    /* formula.h in double */
    for (int k = 0; k < 3; k++) {
        const double *ak = a[k], *ek = tg->edge[k], *an = a[k == 2 ? 0 : k + 1];
        c[k][0] = ak[1] * ek[2] - ak[2] * ek[1];
        c[k][1] = ak[2] * ek[0] - ak[0] * ek[2];
        c[k][2] = ak[0] * ek[1] - ak[1] * ek[0];
        const double s = sqrt(c[k][0] * c[k][0] + c[k][1] * c[k][1] + c[k][2] * c[k][2]);
        const double dot = ak[0] * an[0] + ak[1] * an[1] + ak[2] * an[2];
        gk[k] = s > 0 ? angle(s, dot) / s : (dot > 0 ? 1 / dot : 0);
    }
    double m[3];
    for (int j = 0; j < 3; j++) m[j] = -0.5 * (gk[0] * c[0][j] + gk[1] * c[1][j] + gk[2] * c[2][j]);
    for (int i = 0; i < 3; i++) {
        const double *ci = c[i == 2 ? 0 : i + 1];
        w[i] = (m[0] * ci[0] + m[1] * ci[1] + m[2] * ci[2]) / det;
    }
    return 1;
}
