/* Independent quadruple-precision mean value coordinates (Ju, Schaefer &
 * Warren 2005, Figure 5), see mvc_independent.h.
 *
 * The paper's pseudo-code, for a point x and cage vertices p_j:
 *
 *   d_j = |p_j - x|;  if d_j < eps: return f_j                (on a vertex)
 *   u_j = (p_j - x) / d_j
 *   for each triangle (p_1, p_2, p_3):
 *     l_i = |u_{i+1} - u_{i-1}|,  theta_i = 2 asin(l_i / 2),  h = (sum theta_i) / 2
 *     if pi - h < eps: barycentric w_i = sin(theta_i) d_{i-1} d_{i+1}  (on the face)
 *     c_i = 2 sin(h) sin(h - theta_i) / (sin(theta_{i+1}) sin(theta_{i-1})) - 1
 *     s_i = sign(det[u_1, u_2, u_3]) sqrt(1 - c_i^2)
 *     if some |s_i| <= eps: skip the triangle      (x outside it, in its plane)
 *     w_i = (theta_i - c_{i+1} theta_{i-1} - c_{i-1} theta_{i+1}) / (d_i sin(theta_{i+1}) s_{i-1})
 *   weights = w / sum w
 *
 * Three numerically motivated details, each an exact rewrite of the paper's
 * quantities (no approximation):
 *  - theta = 2 asin(l/2) loses half the digits when theta is near pi (the
 *    derivative of asin is unbounded at 1): there theta = pi - 2 asin(m/2)
 *    with m = |u_{i+1} + u_{i-1}|, so both branches call asin on <= 1/sqrt 2.
 *  - 1 - c_i^2 = (1 + c_i)(1 - c_i) with the half-angle identities of
 *    spherical trigonometry
 *        1 + c_i = 2 sin(h) sin(h - theta_i)             / (sin theta_{i+1} sin theta_{i-1})
 *        1 - c_i = 2 sin(h - theta_{i+1}) sin(h - theta_{i-1}) / (sin theta_{i+1} sin theta_{i-1})
 *    (the first is the paper's c_i + 1), so s_i does not cancel when c_i is
 *    near -1 (x near the face) or +1 (x near the face's plane outside it).
 *  - sign(det) is 0 when |det| <= eps: with sign 0 every s_i is 0 and the
 *    paper's skip rule drops the triangle (x exactly in its plane, outside).
 *
 * On an edge (x strictly between p_a and p_b): in each adjacent triangle
 * u_a = -u_b, so the angle opposite the third vertex k is theta_k = pi and
 * the other two are theta_a + theta_b = pi (u_k makes supplementary angles
 * with u_a and -u_a).  Hence h = pi and the on-face rule applies:
 * w_k = sin(pi) d_a d_b = 0, w_a = sin(theta_a) d_b d_k, w_b = sin(theta_b) d_a d_k
 * = sin(theta_a) d_a d_k, so w_a : w_b = d_b : d_a, which is linear
 * interpolation along the edge, the same from both triangles.  With the
 * plain 2 asin(l/2) this is numerically fragile (theta_k comes out as
 * pi - O(sqrt(eps)), so pi - h is ~1e-17, far above eps); the explicit
 * on-edge test below (distance to the edge's line <= eps and between the
 * ends) returns the same interpolation directly, and MVCQ_NO_EDGE_RULE lets
 * a test check that the (stable) on-face rule reaches the same answer. */
#include "mvc_independent.h"
#include <quadmath.h>
#include <stdlib.h>

typedef __float128 quad;

/* Tolerances: distances relative to the cage's bounding-box diagonal, and
 * dimensionless angle quantities. */
#define MVCQ_EPS_VERTEX 1e-28
#define MVCQ_EPS_EDGE 1e-28
#define MVCQ_EPS_FACE 1e-28 /* pi - h; h deviates from pi by ~(distance / size)^2 */
#define MVCQ_EPS_SIGN 1e-30 /* det of three unit vectors */
#define MVCQ_EPS_S 1e-30

static quad qdot(const quad *a, const quad *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void qcross(const quad *a, const quad *b, quad *c)
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* Arc length between unit vectors u and v (the paper's 2 asin(|u - v| / 2))
 * and its sine, sin(2 asin(y)) = 2 y sqrt(1 - y^2). */
static quad arc(const quad *u, const quad *v, quad *sine)
{
    quad dm[3] = {u[0] - v[0], u[1] - v[1], u[2] - v[2]};
    quad l2 = qdot(dm, dm);
    int near_pi = l2 > 2;
    if (near_pi) {
        quad dp[3] = {u[0] + v[0], u[1] + v[1], u[2] + v[2]};
        l2 = qdot(dp, dp);
    }
    quad y = sqrtq(l2) / 2;
    if (y > 1) y = 1;
    *sine = 2 * y * sqrtq(1 - y * y);
    quad a = 2 * asinq(y);
    return near_pi ? M_PIq - a : a;
}

static int finish(const quad *acc, quad total, const double *vertices, int32_t nv, const quad *xq, quad scale,
                  double *w, double *residual)
{
    if (!(total != 0) || isnanq(total) || isinfq(total)) return MVCQ_ERROR;
    quad r[3] = {-xq[0], -xq[1], -xq[2]};
    for (int32_t j = 0; j < nv; j++) {
        quad wj = acc[j] / total;
        w[j] = (double)wj;
        for (int k = 0; k < 3; k++) r[k] += wj * (quad)vertices[3 * j + k];
    }
    if (residual) *residual = (double)(sqrtq(qdot(r, r)) / scale);
    return 0;
}

int mvcq_weights(const double *vertices, int32_t nv, const int32_t *tris, int32_t nt, const double x[3], int options,
                 double *w, double *residual, int32_t *face, double *cond)
{
    if (face) *face = -1;
    if (cond) *cond = 1;
    if (residual) *residual = 0;
    if (nv < 1 || nt < 1) return MVCQ_ERROR;
    quad *u = malloc(sizeof(quad) * 3 * (size_t)nv);
    quad *d = malloc(sizeof(quad) * (size_t)nv);
    quad *acc = calloc((size_t)nv, sizeof(quad));
    int kind = MVCQ_ERROR;
    if (!u || !d || !acc) goto done;
    const quad xq[3] = {x[0], x[1], x[2]};
    quad lo[3], hi[3];
    for (int k = 0; k < 3; k++) lo[k] = hi[k] = vertices[k];
    for (int32_t j = 0; j < nv; j++)
        for (int k = 0; k < 3; k++) {
            quad v = vertices[3 * j + k];
            if (v < lo[k]) lo[k] = v;
            if (v > hi[k]) hi[k] = v;
        }
    quad ext[3] = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
    const quad scale = sqrtq(qdot(ext, ext));
    for (int32_t j = 0; j < nv; j++) w[j] = 0;

    /* vertices: d_j, u_j; on a vertex its weight is 1 */
    for (int32_t j = 0; j < nv; j++) {
        quad a[3];
        for (int k = 0; k < 3; k++) a[k] = (quad)vertices[3 * j + k] - xq[k]; /* exact */
        d[j] = sqrtq(qdot(a, a));
        if (d[j] <= MVCQ_EPS_VERTEX * scale) {
            w[j] = 1;
            kind = MVCQ_ON_VERTEX;
            goto done;
        }
        for (int k = 0; k < 3; k++) u[3 * j + k] = a[k] / d[j];
    }

    /* edges: linear interpolation of the two ends (see the comment above) */
    if (!(options & MVCQ_NO_EDGE_RULE))
        for (int32_t t = 0; t < nt; t++)
            for (int k = 0; k < 3; k++) {
                int32_t ia = tris[3 * t + k], ib = tris[3 * t + (k + 1) % 3];
                quad a[3], b[3], e[3], c[3];
                for (int j = 0; j < 3; j++) {
                    a[j] = (quad)vertices[3 * ia + j] - xq[j];
                    b[j] = (quad)vertices[3 * ib + j] - xq[j];
                    e[j] = (quad)vertices[3 * ib + j] - (quad)vertices[3 * ia + j];
                }
                qcross(a, b, c);
                quad e2 = qdot(e, e), tol = MVCQ_EPS_EDGE * scale;
                if (qdot(c, c) <= tol * tol * e2 && qdot(a, b) < 0) {
                    quad s = -qdot(a, e) / e2; /* (x - p_a) . e / |e|^2 */
                    acc[ia] = 1 - s;
                    acc[ib] = s;
                    kind = finish(acc, 1, vertices, nv, xq, scale, w, residual) == 0 ? MVCQ_ON_EDGE : MVCQ_ERROR;
                    goto done;
                }
            }

    quad total = 0, total_abs = 0;
    for (int32_t t = 0; t < nt; t++) {
        const int32_t *v = tris + 3 * t;
        const quad *uu[3] = {u + 3 * v[0], u + 3 * v[1], u + 3 * v[2]};
        quad th[3], sn[3];
        for (int i = 0; i < 3; i++) th[i] = arc(uu[(i + 1) % 3], uu[(i + 2) % 3], &sn[i]);
        quad h = (th[0] + th[1] + th[2]) / 2;
        if (M_PIq - h < MVCQ_EPS_FACE) { /* on the triangle: 2D barycentric */
            quad b[3], sum = 0;
            for (int i = 0; i < 3; i++) {
                b[i] = sn[i] * d[v[(i + 2) % 3]] * d[v[(i + 1) % 3]];
                sum += b[i];
            }
            for (int32_t j = 0; j < nv; j++) acc[j] = 0; /* only this triangle counts */
            for (int i = 0; i < 3; i++) acc[v[i]] += b[i];
            kind = finish(acc, sum, vertices, nv, xq, scale, w, residual) == 0 ? MVCQ_ON_FACE : MVCQ_ERROR;
            if (face) *face = t;
            goto done;
        }
        quad cr[3];
        qcross(uu[1], uu[2], cr);
        quad det = qdot(uu[0], cr);
        int sgn = det > MVCQ_EPS_SIGN ? 1 : det < -MVCQ_EPS_SIGN ? -1 : 0;
        if (sgn == 0) continue; /* every s_i = 0: skip */
        quad sh = sinq(h), shm[3], c[3], s[3];
        for (int i = 0; i < 3; i++) shm[i] = sinq(h - th[i]);
        int skip = 0;
        for (int i = 0; i < 3; i++) {
            quad den = sn[(i + 1) % 3] * sn[(i + 2) % 3];
            quad onepc = 2 * sh * shm[i] / den;                         /* 1 + c_i */
            quad onemc = 2 * shm[(i + 1) % 3] * shm[(i + 2) % 3] / den; /* 1 - c_i */
            c[i] = onepc - 1;
            quad p = onepc * onemc; /* 1 - c_i^2 */
            s[i] = sgn * sqrtq(p > 0 ? p : 0);
            if (fabsq(s[i]) <= MVCQ_EPS_S || isnanq(s[i])) skip = 1;
        }
        if (skip) continue;
        for (int i = 0; i < 3; i++) {
            int ip = (i + 1) % 3, im = (i + 2) % 3;
            quad wi = (th[i] - c[ip] * th[im] - c[im] * th[ip]) / (d[v[i]] * sn[ip] * s[im]);
            acc[v[i]] += wi;
            total += wi;
            total_abs += fabsq(wi);
        }
    }
    kind = finish(acc, total, vertices, nv, xq, scale, w, residual) == 0 ? MVCQ_REGULAR : MVCQ_ERROR;
    if (cond && kind == MVCQ_REGULAR) *cond = (double)(total_abs / fabsq(total));
done:
    free(u);
    free(d);
    free(acc);
    return kind;
}
