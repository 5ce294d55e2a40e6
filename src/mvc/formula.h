/* One triangle's contribution to the (unnormalised) mean value weights of a
 * point, in the mean-vector form of Ju, Schaefer & Warren (2005):
 *
 *   m = -1/2 sum_k theta_k c_k / |c_k|,  c_k = a_k x a_{k+1},  a_k = p_k - x,
 *   theta_k = atan2(|c_k|, a_k . a_{k+1})          (robust for any angle)
 *   w_i = m . c_{i+1} / det(a_0, a_1, a_2)          (w solves sum w_i a_i = m)
 *
 * c_k is formed as a_k x (p_{k+1} - p_k) and det as (p_0 - x) . N with the
 * triangle normal N precomputed from the cage, so neither cancels when the
 * triangle is small or far.  Included with MVC_REAL, MVC_SQRT, MVC_ATAN2 and
 * MVC_NAME defined (double and __float128 instantiations). */

static void MVC_NAME(const MVC_REAL p[3][3], const MVC_REAL edge[3][3], const MVC_REAL normal[3], const MVC_REAL x[3],
                     MVC_REAL w[3])
{
    MVC_REAL a[3][3], c[3][3], g[3];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) a[k][j] = p[k][j] - x[j];
    for (int k = 0; k < 3; k++) {
        const MVC_REAL *ak = a[k], *ek = edge[k], *an = a[(k + 1) % 3];
        c[k][0] = ak[1] * ek[2] - ak[2] * ek[1];
        c[k][1] = ak[2] * ek[0] - ak[0] * ek[2];
        c[k][2] = ak[0] * ek[1] - ak[1] * ek[0];
        MVC_REAL s = MVC_SQRT(c[k][0] * c[k][0] + c[k][1] * c[k][1] + c[k][2] * c[k][2]);
        MVC_REAL dot = ak[0] * an[0] + ak[1] * an[1] + ak[2] * an[2];
        MVC_REAL theta = MVC_ATAN2(s, dot);
        /* theta / sin(theta) -> 1 on the extension of an edge (s = 0, dot > 0) */
        g[k] = s > 0 ? theta / s : (dot > 0 ? 1 / dot : 0);
    }
    MVC_REAL m[3];
    for (int j = 0; j < 3; j++) m[j] = -(MVC_REAL)0.5 * (g[0] * c[0][j] + g[1] * c[1][j] + g[2] * c[2][j]);
    MVC_REAL det = a[0][0] * normal[0] + a[0][1] * normal[1] + a[0][2] * normal[2];
    for (int i = 0; i < 3; i++) {
        const MVC_REAL *ci = c[(i + 1) % 3];
        w[i] = (m[0] * ci[0] + m[1] * ci[1] + m[2] * ci[2]) / det;
    }
}
