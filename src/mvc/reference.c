/* Double-precision reference of the mean value coordinates, with exact
 * handling of points on the cage and more precision for the pairs where the
 * double formula cancels (point near a triangle's plane: double-double,
 * near_plane.c, or quadruple precision; far from a small triangle: quad). */
/* No contraction into fused multiply-adds, whatever the build's flags:
 * cd_pair_near_plane must round as the careful batch's lanes do
 * (careful_pair/batch_same_bits). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif
#include "mvc/mvc.h"
#include <assert.h>
#include <float.h>
#include <math.h>
#include <quadmath.h>
#include <stdlib.h>
#include <string.h>

#define MVC_REAL double
#define MVC_SQRT sqrt
#define MVC_ATAN2 atan2
#define MVC_NAME mvc_triangle_double
#include "mvc/formula.h"
#undef MVC_REAL
#undef MVC_SQRT
#undef MVC_ATAN2
#undef MVC_NAME
#define MVC_REAL __float128
#define MVC_SQRT sqrtq
#define MVC_ATAN2 atan2q
#define MVC_NAME mvc_triangle_quad
#include "mvc/formula.h"

/* Surface snap distance relative to the cage's bounding-box diagonal. */
#define CD_SNAP_RELATIVE 1e-13
/* Points closer than this (relative to the diagonal) are warned about: their
 * weights are steep functions of position. */
#define CD_NEAR_RELATIVE 1e-6

cd_status cd_geometry_build(cd_context *ctx, const double *vertices, int32_t vertex_count, const int32_t *triangles,
                            int32_t triangle_count, cd_cage_geometry *out)
{
    assert(vertices && triangles && vertex_count > 0 && triangle_count > 0); /* a cage checked by the caller */
    memset(out, 0, sizeof *out);
    out->tris = cd_malloc_array((size_t)triangle_count, sizeof *out->tris);
    out->cache = calloc(1, sizeof *out->cache);
    if (!out->tris || !out->cache) {
        cd_geometry_free(out);
        return cd_fail_alloc(ctx, "the cage geometry", (size_t)triangle_count, sizeof *out->tris);
    }
    double lo[3], hi[3];
    double diag = cd_bbox(vertices, vertex_count, lo, hi);
    for (int32_t t = 0; t < triangle_count; t++) {
        cd_tri_geom *tg = &out->tris[t];
        for (int k = 0; k < 3; k++) {
            tg->v[k] = triangles[3 * t + k];
            for (int j = 0; j < 3; j++) tg->p[k][j] = vertices[3 * tg->v[k] + j];
        }
        for (int k = 0; k < 3; k++)
            for (int j = 0; j < 3; j++) tg->edge[k][j] = tg->p[(k + 1) % 3][j] - tg->p[k][j];
        const double *e0 = tg->edge[0], *e2 = tg->edge[2]; /* p1-p0, p0-p2 */
        /* (p1-p0) x (p2-p0) = e0 x (-e2) */
        tg->normal[0] = -(e0[1] * e2[2] - e0[2] * e2[1]);
        tg->normal[1] = -(e0[2] * e2[0] - e0[0] * e2[2]);
        tg->normal[2] = -(e0[0] * e2[1] - e0[1] * e2[0]);
        tg->normal_length = sqrt(tg->normal[0] * tg->normal[0] + tg->normal[1] * tg->normal[1] +
                                 tg->normal[2] * tg->normal[2]);
        tg->max_edge2 = 0;
        for (int k = 0; k < 3; k++)
            tg->max_edge2 = fmax(tg->max_edge2, tg->edge[k][0] * tg->edge[k][0] + tg->edge[k][1] * tg->edge[k][1] +
                                                    tg->edge[k][2] * tg->edge[k][2]);
    }
    out->vertex_count = vertex_count;
    out->triangle_count = triangle_count;
    out->snap = CD_SNAP_RELATIVE * diag;
    out->near = CD_NEAR_RELATIVE * diag;
    for (int j = 0; j < 3; j++) out->center[j] = vertex_count > 0 ? 0.5 * (lo[j] + hi[j]) : 0;
    out->kernel_scale = diag > 0 && isfinite(diag) ? ldexp(1.0, -ilogb(diag)) : 1.0;
    return CD_OK;
}

void cd_geometry_free(cd_cage_geometry *g)
{
    if (!g) return;
    free(g->tris);
    g->tris = NULL;
    if (g->cache && g->cache->host_plan) g->cache->free_host_plan(g->cache->host_plan);
    free(g->cache);
    g->cache = NULL;
}

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void cross3(const double *a, const double *b, double *out)
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

/* Closest point of the triangle to x, as barycentric weights; returns the
 * squared distance.  Inside (x's projection in the triangle) the weights
 * are the signed areas of (p_j - x, p_k - x) along the normal over |N|^2:
 * their error is eps |p - x|^2 / |N|.  (Ericson's region tests, from
 * products of dot products, lose eps |p - x|^4 / |N|^2: on a sliver of |N| =
 * 1e-6 edge^2 a point on it came out 3e-6 away and was not snapped.)
 * Outside, the nearest point of the nearest edge. */
static double closest_on_triangle(const cd_tri_geom *tg, const double x[3], double bary[3])
{
    const double *n = tg->normal, n2 = dot3(n, n);
    double a[3][3], area[3];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) a[k][j] = tg->p[k][j] - x[j];
    for (int k = 0; k < 3; k++) {
        double c[3];
        cross3(a[(k + 1) % 3], a[(k + 2) % 3], c);
        area[k] = dot3(c, n);
    }
    if (area[0] >= 0 && area[1] >= 0 && area[2] >= 0) {
        const double sum = area[0] + area[1] + area[2], height = dot3(a[0], n);
        for (int k = 0; k < 3; k++) bary[k] = sum > 0 ? area[k] / sum : 1.0 / 3;
        return height * height / n2;
    }
    double best = INFINITY;
    for (int k = 0; k < 3; k++) {
        const double *e = tg->edge[k], e2 = dot3(e, e); /* p[k+1] - p[k] */
        double t = e2 > 0 ? -dot3(a[k], e) / e2 : 0;    /* x - p[k] = -a[k] */
        t = t < 0 ? 0 : t > 1 ? 1 : t;
        double d2 = 0;
        for (int j = 0; j < 3; j++) {
            const double q = a[k][j] + t * e[j]; /* p[k] + t e - x */
            d2 += q * q;
        }
        if (d2 < best) {
            best = d2;
            bary[k] = 1 - t;
            bary[(k + 1) % 3] = t;
            bary[(k + 2) % 3] = 0;
        }
    }
    return best;
}

int cd_mvc_pair(const cd_cage_geometry *g, int32_t t, const double x[3], double w[3])
{
    const cd_tri_geom *tg = &g->tris[t];
    double a0[3] = {tg->p[0][0] - x[0], tg->p[0][1] - x[1], tg->p[0][2] - x[2]};
    double height = fabs(dot3(a0, tg->normal)) / tg->normal_length; /* distance to the plane */
    if (height <= g->snap) {
        double bary[3];
        if (closest_on_triangle(tg, x, bary) <= g->snap * g->snap) {
            memcpy(w, bary, sizeof bary);
            return CD_PAIR_ON_SURFACE;
        }
    }
    double dmin = INFINITY;
    for (int k = 0; k < 3; k++) {
        double d = sqrt((tg->p[k][0] - x[0]) * (tg->p[k][0] - x[0]) + (tg->p[k][1] - x[1]) * (tg->p[k][1] - x[1]) +
                        (tg->p[k][2] - x[2]) * (tg->p[k][2] - x[2]));
        dmin = fmin(dmin, d);
    }
    if (height >= CD_QUAD_ELEVATION * dmin && dmin * dmin <= CD_QUAD_FAR2 * tg->max_edge2) {
        mvc_triangle_double(tg->p, tg->edge, tg->normal, x, w);
        return CD_PAIR_REGULAR;
    }
    /* Near the triangle's plane (w -> 0 as 0/0): in double-double
     * (near_plane.c).  Far from it (the edge terms cancel), or where
     * double-double's range is not enough: redo in quadruple precision,
     * normal and edges recomputed from the corners. */
    if (dmin * dmin <= CD_QUAD_FAR2 * tg->max_edge2 && cd_mvc_pair_near_plane(tg, x, w)) return CD_PAIR_REGULAR;
    __float128 p[3][3], e[3][3], n[3], xq[3], wq[3];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) p[k][j] = tg->p[k][j];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) e[k][j] = p[(k + 1) % 3][j] - p[k][j];
    n[0] = e[0][1] * (p[2][2] - p[0][2]) - e[0][2] * (p[2][1] - p[0][1]);
    n[1] = e[0][2] * (p[2][0] - p[0][0]) - e[0][0] * (p[2][2] - p[0][2]);
    n[2] = e[0][0] * (p[2][1] - p[0][1]) - e[0][1] * (p[2][0] - p[0][0]);
    for (int j = 0; j < 3; j++) xq[j] = x[j];
    __float128 det = (p[0][0] - xq[0]) * n[0] + (p[0][1] - xq[1]) * n[1] + (p[0][2] - xq[2]) * n[2];
    __float128 nlen = sqrtq(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    /* In the plane to within quad precision: the true contribution is
     * O(elevation) and the quad formula's error eps_q / elevation, so below
     * sqrt(eps_q) ~ 1e-17 the contribution is dropped (error < 1e-17). */
    if (fabsq(det) <= (__float128)1e-17 * nlen * (__float128)dmin) {
        w[0] = w[1] = w[2] = 0;
        return CD_PAIR_REGULAR;
    }
    mvc_triangle_quad(p, e, n, xq, wq);
    for (int k = 0; k < 3; k++) w[k] = (double)wq[k];
    return CD_PAIR_REGULAR;
}

int cd_pair_near_plane(const cd_cage_geometry *g, int32_t t, const double x[3])
{
    const cd_tri_geom *tg = &g->tris[t];
    const double a0[3] = {tg->p[0][0] - x[0], tg->p[0][1] - x[1], tg->p[0][2] - x[2]};
    return !(fabs(dot3(a0, tg->normal)) > g->near * tg->normal_length);
}

int cd_pair_near(const cd_cage_geometry *g, int32_t t, const double x[3])
{
    if (!cd_pair_near_plane(g, t, x)) return 0;
    double bary[3];
    return closest_on_triangle(&g->tris[t], x, bary) <= g->near * g->near;
}

int cd_mvc_point(const cd_cage_geometry *g, const double x[3], double *row, int *near)
{
    memset(row, 0, sizeof(double) * (size_t)g->vertex_count);
    if (near) *near = 0;
    for (int32_t t = 0; t < g->triangle_count; t++) {
        double w[3];
        if (near && !*near) *near = cd_pair_near(g, t, x);
        if (cd_mvc_pair(g, t, x, w) == CD_PAIR_ON_SURFACE) {
            memset(row, 0, sizeof(double) * (size_t)g->vertex_count);
            for (int k = 0; k < 3; k++) row[g->tris[t].v[k]] += w[k];
            if (near) *near = 1;
            return 1;
        }
        for (int k = 0; k < 3; k++) row[g->tris[t].v[k]] += w[k];
    }
    double sum = 0;
    for (int32_t i = 0; i < g->vertex_count; i++) sum += row[i];
    double inv = 1 / sum;
    for (int32_t i = 0; i < g->vertex_count; i++) row[i] *= inv;
    return 0;
}

/* Solid angle of each triangle (Van Oosterom & Strackee 1983), summed. */
double cd_winding_point(const cd_cage_geometry *g, const double x[3])
{
    double total = 0;
    for (int32_t t = 0; t < g->triangle_count; t++) {
        const cd_tri_geom *tg = &g->tris[t];
        double a[3][3], d[3];
        for (int k = 0; k < 3; k++) {
            for (int j = 0; j < 3; j++) a[k][j] = tg->p[k][j] - x[j];
            d[k] = sqrt(dot3(a[k], a[k]));
        }
        double det = dot3(a[0], tg->normal);
        double den = d[0] * d[1] * d[2] + dot3(a[0], a[1]) * d[2] + dot3(a[1], a[2]) * d[0] + dot3(a[2], a[0]) * d[1];
        total += 2 * atan2(det, den);
    }
    return total / (4 * CD_PI);
}
