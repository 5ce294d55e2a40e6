/* Geometry for the automatic cage: point/segment/triangle distances, a
 * triangle-triangle proximity test, solid angles, triangle-cube overlap. */
#include "autocage/autocage.h"
#include <float.h>
#include <stdlib.h>

int ac_ilist_push(ac_ilist *l, int32_t v)
{
    if (l->n == l->cap) {
        int32_t cap = l->cap ? 2 * l->cap : 8;
        int32_t *a = realloc(l->a, sizeof(int32_t) * (size_t)cap);
        if (!a) return 0;
        l->a = a;
        l->cap = cap;
    }
    l->a[l->n++] = v;
    return 1;
}

void ac_ilist_remove(ac_ilist *l, int32_t v)
{
    for (int32_t i = 0; i < l->n; i++)
        if (l->a[i] == v) {
            l->a[i] = l->a[--l->n];
            return;
        }
}

/* Ericson, Real-Time Collision Detection 5.1.5. */
double ac_point_tri_dist2(const double p[3], const double a[3], const double b[3], const double c[3])
{
    double ab[3], ac[3], ap[3], q[3];
    ac_sub(ab, b, a);
    ac_sub(ac, c, a);
    ac_sub(ap, p, a);
    double d1 = ac_dot(ab, ap), d2 = ac_dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) return ac_dist2(p, a);
    double bp[3];
    ac_sub(bp, p, b);
    double d3 = ac_dot(ab, bp), d4 = ac_dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) return ac_dist2(p, b);
    double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0 && d1 - d3 > 0) {
        double v = d1 / (d1 - d3);
        for (int k = 0; k < 3; k++) q[k] = a[k] + v * ab[k];
        return ac_dist2(p, q);
    }
    double cp[3];
    ac_sub(cp, p, c);
    double d5 = ac_dot(ab, cp), d6 = ac_dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) return ac_dist2(p, c);
    double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0 && d2 - d6 > 0) {
        double w = d2 / (d2 - d6);
        for (int k = 0; k < 3; k++) q[k] = a[k] + w * ac[k];
        return ac_dist2(p, q);
    }
    double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0 && (d4 - d3) + (d5 - d6) > 0) {
        double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        for (int k = 0; k < 3; k++) q[k] = b[k] + w * (c[k] - b[k]);
        return ac_dist2(p, q);
    }
    double s = va + vb + vc;
    if (!(s > 0)) { /* degenerate triangle: nearest of its edges */
        double e1 = ac_seg_seg_dist2(p, p, a, b), e2 = ac_seg_seg_dist2(p, p, b, c), e3 = ac_seg_seg_dist2(p, p, c, a);
        return ac_min(e1, ac_min(e2, e3));
    }
    double v = vb / s, w = vc / s;
    for (int k = 0; k < 3; k++) q[k] = a[k] + ab[k] * v + ac[k] * w;
    return ac_dist2(p, q);
}

static double clamp01(double x) { return x < 0 ? 0 : x > 1 ? 1 : x; }

/* Ericson 5.1.9. */
double ac_seg_seg_dist2(const double p1[3], const double q1[3], const double p2[3], const double q2[3])
{
    double d1[3], d2[3], r[3];
    ac_sub(d1, q1, p1);
    ac_sub(d2, q2, p2);
    ac_sub(r, p1, p2);
    double a = ac_dot(d1, d1), e = ac_dot(d2, d2), f = ac_dot(d2, r);
    double s, t;
    if (a <= 0 && e <= 0) return ac_dot(r, r);
    if (a <= 0) {
        s = 0;
        t = clamp01(f / e);
    } else {
        double c = ac_dot(d1, r);
        if (e <= 0) {
            t = 0;
            s = clamp01(-c / a);
        } else {
            double b = ac_dot(d1, d2), denom = a * e - b * b;
            s = denom > 0 ? clamp01((b * f - c * e) / denom) : 0;
            t = (b * s + f) / e;
            if (t < 0) {
                t = 0;
                s = clamp01(-c / a);
            } else if (t > 1) {
                t = 1;
                s = clamp01((b - c) / a);
            }
        }
    }
    double c1[3], c2[3];
    for (int k = 0; k < 3; k++) {
        c1[k] = p1[k] + d1[k] * s;
        c2[k] = p2[k] + d2[k] * t;
    }
    return ac_dist2(c1, c2);
}

/* 1 if segment pq crosses triangle abc at a single point (boundary included). */
static int seg_tri_cross(const double p[3], const double q[3], const double a[3], const double b[3], const double c[3])
{
    double n[3];
    ac_tri_normal(n, a, b, c);
    double pa[3], qa[3];
    ac_sub(pa, p, a);
    ac_sub(qa, q, a);
    double dp = ac_dot(n, pa), dq = ac_dot(n, qa);
    if ((dp > 0 && dq > 0) || (dp < 0 && dq < 0) || dp == dq) return 0;
    double t = dp / (dp - dq), x[3];
    for (int k = 0; k < 3; k++) x[k] = p[k] + t * (q[k] - p[k]);
    const double *v[3] = {a, b, c};
    for (int k = 0; k < 3; k++) {
        double e[3], xv[3], cr[3];
        ac_sub(e, v[(k + 1) % 3], v[k]);
        ac_sub(xv, x, v[k]);
        ac_cross(cr, e, xv);
        if (ac_dot(cr, n) < 0) return 0;
    }
    return 1;
}

double ac_seg_tri_dist2(const double p[3], const double q[3], const double a[3], const double b[3], const double c[3])
{
    if (seg_tri_cross(p, q, a, b, c)) return 0;
    double d = ac_point_tri_dist2(p, a, b, c);
    d = ac_min(d, ac_point_tri_dist2(q, a, b, c));
    d = ac_min(d, ac_seg_seg_dist2(p, q, a, b));
    d = ac_min(d, ac_seg_seg_dist2(p, q, b, c));
    d = ac_min(d, ac_seg_seg_dist2(p, q, c, a));
    return d;
}

/* Separating-axis test in the plane with unit normal n: 1 if the convex
 * point sets a (na points) and b (nb points), both lying within eps of that
 * plane, are separated by more than eps along an in-plane edge normal. */
static int separated_in_plane(const double n[3], const double *const a[], int na, const double *const b[], int nb,
                              double eps)
{
    for (int set = 0; set < 2; set++) {
        const double *const *s = set ? b : a;
        int ns = set ? nb : na;
        for (int k = 0; k < ns; k++) {
            if (ns == 2 && k == 1) break;
            double e[3], ax[3];
            ac_sub(e, s[(k + 1) % ns], s[k]);
            ac_cross(ax, n, e);
            double l = ac_norm(ax);
            if (!(l > 0)) continue;
            double alo = DBL_MAX, ahi = -DBL_MAX, blo = DBL_MAX, bhi = -DBL_MAX;
            for (int i = 0; i < na; i++) {
                double p = ac_dot(ax, a[i]) / l;
                alo = ac_min(alo, p);
                ahi = ac_max(ahi, p);
            }
            for (int i = 0; i < nb; i++) {
                double p = ac_dot(ax, b[i]) / l;
                blo = ac_min(blo, p);
                bhi = ac_max(bhi, p);
            }
            if (alo > bhi + eps || blo > ahi + eps) return 1;
        }
    }
    return 0;
}

int ac_seg_tri_near(const double p[3], const double q[3], const double a[3], const double b[3], const double c[3],
                    double eps)
{
    for (int k = 0; k < 3; k++) {
        double slo = ac_min(p[k], q[k]), shi = ac_max(p[k], q[k]);
        double tlo = ac_min(a[k], ac_min(b[k], c[k])), thi = ac_max(a[k], ac_max(b[k], c[k]));
        if (slo > thi + eps || tlo > shi + eps) return 0;
    }
    double n[3];
    ac_tri_normal(n, a, b, c);
    double len = ac_norm(n);
    if (!(len > 0)) return ac_seg_tri_dist2(p, q, a, b, c) < eps * eps;
    for (int k = 0; k < 3; k++) n[k] /= len;
    double pa[3], qa[3];
    ac_sub(pa, p, a);
    ac_sub(qa, q, a);
    double dp = ac_dot(n, pa), dq = ac_dot(n, qa);
    if ((dp > eps && dq > eps) || (dp < -eps && dq < -eps)) return 0;
    if (fabs(dp) <= eps && fabs(dq) <= eps) {
        const double *s2[2] = {p, q}, *t3[3] = {a, b, c};
        return !separated_in_plane(n, s2, 2, t3, 3, eps);
    }
    return ac_seg_tri_dist2(p, q, a, b, c) < eps * eps;
}

/* Are all vertices of t on one side of the plane of s, farther than eps?
 * *coplanar is set when all are within eps of it. */
static int separated_by_plane(const double *const s[3], const double *const t[3], double eps, double n[3],
                              int *coplanar)
{
    ac_tri_normal(n, s[0], s[1], s[2]);
    double len = ac_norm(n);
    *coplanar = 0;
    if (!(len > 0)) return 0;
    for (int k = 0; k < 3; k++) n[k] /= len;
    int pos = 0, neg = 0;
    for (int k = 0; k < 3; k++) {
        double d[3];
        ac_sub(d, t[k], s[0]);
        double h = ac_dot(n, d);
        if (h > eps) pos++;
        else if (h < -eps) neg++;
    }
    *coplanar = pos == 0 && neg == 0;
    return pos == 3 || neg == 3;
}

int ac_tri_tri_near(const double *const a[3], const double *const b[3], double eps)
{
    for (int k = 0; k < 3; k++) {
        double alo = ac_min(a[0][k], ac_min(a[1][k], a[2][k])), ahi = ac_max(a[0][k], ac_max(a[1][k], a[2][k]));
        double blo = ac_min(b[0][k], ac_min(b[1][k], b[2][k])), bhi = ac_max(b[0][k], ac_max(b[1][k], b[2][k]));
        if (alo > bhi + eps || blo > ahi + eps) return 0;
    }
    double na[3], nb[3];
    int ca, cb;
    if (separated_by_plane(a, b, eps, na, &ca) || separated_by_plane(b, a, eps, nb, &cb)) return 0;
    if (ca && cb) return !separated_in_plane(na, a, 3, b, 3, eps);
    for (int k = 0; k < 3; k++) {
        if (ac_seg_tri_near(a[k], a[(k + 1) % 3], b[0], b[1], b[2], eps)) return 1;
        if (ac_seg_tri_near(b[k], b[(k + 1) % 3], a[0], a[1], a[2], eps)) return 1;
    }
    return 0;
}

double ac_solid_angle(const double x[3], const double a[3], const double b[3], const double c[3])
{
    double A[3], B[3], C[3], bc[3];
    ac_sub(A, a, x);
    ac_sub(B, b, x);
    ac_sub(C, c, x);
    double la = ac_norm(A), lb = ac_norm(B), lc = ac_norm(C);
    ac_cross(bc, B, C);
    double det = ac_dot(A, bc);
    double div = la * lb * lc + ac_dot(A, B) * lc + ac_dot(A, C) * lb + ac_dot(B, C) * la;
    return 2 * atan2(det, div);
}

static int axis_separates(const double ax[3], const double *v0, const double *v1, const double *v2, double h)
{
    double p0 = ac_dot(ax, v0), p1 = ac_dot(ax, v1), p2 = ac_dot(ax, v2);
    double lo = ac_min(p0, ac_min(p1, p2)), hi = ac_max(p0, ac_max(p1, p2));
    double r = h * (fabs(ax[0]) + fabs(ax[1]) + fabs(ax[2]));
    return lo > r || hi < -r;
}

int ac_tri_box_overlap(const double centre[3], double h, const double a[3], const double b[3], const double c[3])
{
    double v0[3], v1[3], v2[3];
    ac_sub(v0, a, centre);
    ac_sub(v1, b, centre);
    ac_sub(v2, c, centre);
    for (int k = 0; k < 3; k++) {
        double lo = ac_min(v0[k], ac_min(v1[k], v2[k])), hi = ac_max(v0[k], ac_max(v1[k], v2[k]));
        if (lo > h || hi < -h) return 0;
    }
    double e[3][3];
    ac_sub(e[0], v1, v0);
    ac_sub(e[1], v2, v1);
    ac_sub(e[2], v0, v2);
    for (int i = 0; i < 3; i++) {
        const double *E = e[i];
        double ax[3][3] = {{0, -E[2], E[1]}, {E[2], 0, -E[0]}, {-E[1], E[0], 0}};
        for (int j = 0; j < 3; j++)
            if (axis_separates(ax[j], v0, v1, v2, h)) return 0;
    }
    double n[3];
    ac_cross(n, e[0], e[1]);
    double d = ac_dot(n, v0);
    double r = h * (fabs(n[0]) + fabs(n[1]) + fabs(n[2]));
    return fabs(d) <= r;
}

double ac_tri_quality(const double a[3], const double b[3], const double c[3])
{
    double n[3];
    ac_tri_normal(n, a, b, c);
    double s = ac_dist2(a, b) + ac_dist2(b, c) + ac_dist2(c, a);
    if (!(s > 0)) return 0;
    return 2 * sqrt(3.0) * ac_norm(n) / s;
}
