/* Mean value coordinates: properties of the bind for every backend, and
 * agreement with an independent quadruple-precision evaluation written from
 * the paper (tests/mvc_independent.c).
 *
 * Backends: reference (double C), OpenCL single, OpenCL double (if the
 * device has cl_khr_fp64).  Cages are generated: a cube (12 triangles), a
 * cube with 4x4 coplanar quads per face (192), icospheres (80, 320), a
 * non-convex "C" (deep notch, flat walls whose planes pass through the
 * interior and the notch) and a thin 128:1 box.  The voxel cages have
 * dyadic coordinates, so points on their vertices, edges and faces are exact
 * in floating point.
 *
 * Tolerances are relative to the cage's bounding-box diagonal (positions)
 * or absolute (weights): 1e-12 reference double, 1e-11 OpenCL double, 1e-5
 * OpenCL float, times a per-point conditioning factor (see tol_factor: 1
 * for points inside, on or near the surface; the cancellation of the
 * normalisation and the mean-vector form's (distance / triangle size)^2
 * growth for points outside; measured, not a looser check of the method).
 * The tables printed to stderr give the measured errors per category. */
#include "geometry.h"
#include "test.h"
#include "cagedeform.h"
#include "mvc_independent.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* ------------------------------------------------------------------ */
/* Small helpers                                                        */

static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static double rnd(double lo, double hi)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return lo + (hi - lo) * ((double)(rng_state >> 11) / 9007199254740992.0);
}

static void *xmalloc(size_t n)
{
    void *p = malloc(n ? n : 1);
    if (!p) {
        fprintf(stderr, "out of memory\n");
        exit(2);
    }
    return p;
}
static void *xcalloc(size_t n, size_t s)
{
    void *p = calloc(n ? n : 1, s ? s : 1);
    if (!p) {
        fprintf(stderr, "out of memory\n");
        exit(2);
    }
    return p;
}

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static void sub3(const double *a, const double *b, double *c)
{
    for (int k = 0; k < 3; k++) c[k] = a[k] - b[k];
}
static void cross3(const double *a, const double *b, double *c)
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}
static double norm3(const double *a) { return sqrt(dot3(a, a)); }
static void normalize3(double *a)
{
    double n = norm3(a);
    for (int k = 0; k < 3; k++) a[k] /= n;
}
static void random_unit(double *d)
{
    do {
        for (int k = 0; k < 3; k++) d[k] = rnd(-1, 1);
    } while (dot3(d, d) > 1 || dot3(d, d) < 1e-2);
    normalize3(d);
}

/* Distance from x to triangle (a, b, c) (own implementation). */
static double seg_dist(const double *x, const double *a, const double *b)
{
    double ab[3], ax[3];
    sub3(b, a, ab);
    sub3(x, a, ax);
    double t = dot3(ax, ab) / dot3(ab, ab);
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    double q[3];
    for (int k = 0; k < 3; k++) q[k] = a[k] + t * ab[k] - x[k];
    return norm3(q);
}
static double tri_dist(const double *x, const double *a, const double *b, const double *c)
{
    double e1[3], e2[3], n[3], ax[3];
    sub3(b, a, e1);
    sub3(c, a, e2);
    cross3(e1, e2, n);
    normalize3(n);
    sub3(x, a, ax);
    double h = dot3(ax, n);
    double p[3] = {x[0] - h * n[0], x[1] - h * n[1], x[2] - h * n[2]};
    /* inside test by signs of sub-triangle normals */
    const double *v[3] = {a, b, c};
    int inside = 1;
    for (int k = 0; k < 3; k++) {
        double e[3], q[3], cr[3];
        sub3(v[(k + 1) % 3], v[k], e);
        sub3(p, v[k], q);
        cross3(e, q, cr);
        if (dot3(cr, n) < 0) inside = 0;
    }
    if (inside) return fabs(h);
    double d = seg_dist(x, a, b);
    d = fmin(d, seg_dist(x, b, c));
    return fmin(d, seg_dist(x, c, a));
}

/* ------------------------------------------------------------------ */
/* Cages                                                                */

typedef struct cage_t {
    const char *name;
    double *v;
    int32_t nv;
    int32_t *t;
    int32_t nt;
    double diag, lo[3], hi[3], min_edge;
    int dyadic; /* coordinates exact: on-surface points can be built exactly */
    /* voxel cages: grid and filled cells, for exact inside tests */
    int n[3];
    double *g[3];
    unsigned char *filled;
    int convex; /* inside = below every face plane */
} cage_t;

static void cage_bbox(cage_t *c)
{
    for (int k = 0; k < 3; k++) c->lo[k] = INFINITY, c->hi[k] = -INFINITY;
    for (int32_t i = 0; i < c->nv; i++)
        for (int k = 0; k < 3; k++) {
            c->lo[k] = fmin(c->lo[k], c->v[3 * i + k]);
            c->hi[k] = fmax(c->hi[k], c->v[3 * i + k]);
        }
    double e[3] = {c->hi[0] - c->lo[0], c->hi[1] - c->lo[1], c->hi[2] - c->lo[2]};
    c->diag = norm3(e);
    c->min_edge = INFINITY;
    for (int32_t t = 0; t < c->nt; t++)
        for (int k = 0; k < 3; k++) {
            double d[3];
            sub3(c->v + 3 * c->t[3 * t + k], c->v + 3 * c->t[3 * t + (k + 1) % 3], d);
            c->min_edge = fmin(c->min_edge, norm3(d));
        }
}

static void cage_free(cage_t *c)
{
    free(c->v);
    free(c->t);
    for (int k = 0; k < 3; k++) free(c->g[k]);
    free(c->filled);
    memset(c, 0, sizeof *c);
}

static int voxel_filled(const cage_t *c, int i, int j, int k)
{
    if (i < 0 || j < 0 || k < 0 || i >= c->n[0] || j >= c->n[1] || k >= c->n[2]) return 0;
    return c->filled[(k * c->n[1] + j) * c->n[0] + i];
}

/* Cage made of the boundary faces of filled grid cells; every boundary cell
 * face is two triangles (diagonal alternating with the cell parity), so
 * walls are made of many coplanar triangles.  Outward orientation. */
static cage_t voxel_cage(const char *name, const int n[3], double *const grid[3], const unsigned char *filled)
{
    cage_t c;
    memset(&c, 0, sizeof c);
    c.name = name;
    c.dyadic = 1;
    int ncells = n[0] * n[1] * n[2];
    for (int k = 0; k < 3; k++) {
        c.n[k] = n[k];
        c.g[k] = xmalloc(sizeof(double) * (size_t)(n[k] + 1));
        memcpy(c.g[k], grid[k], sizeof(double) * (size_t)(n[k] + 1));
    }
    c.filled = xmalloc((size_t)ncells);
    memcpy(c.filled, filled, (size_t)ncells);
    int np = (n[0] + 1) * (n[1] + 1) * (n[2] + 1);
    int32_t *map = xmalloc(sizeof(int32_t) * (size_t)np);
    for (int i = 0; i < np; i++) map[i] = -1;
    c.v = xmalloc(sizeof(double) * 3 * (size_t)np);
    c.t = xmalloc(sizeof(int32_t) * 36 * (size_t)ncells);
    for (int k = 0; k < n[2]; k++)
        for (int j = 0; j < n[1]; j++)
            for (int i = 0; i < n[0]; i++) {
                if (!voxel_filled(&c, i, j, k)) continue;
                int cell[3] = {i, j, k};
                for (int axis = 0; axis < 3; axis++)
                    for (int side = 0; side < 2; side++) {
                        int nb[3] = {i, j, k};
                        nb[axis] += side ? 1 : -1;
                        if (voxel_filled(&c, nb[0], nb[1], nb[2])) continue;
                        int b = (axis + 1) % 3, cc = (axis + 2) % 3;
                        /* corners in the (b, cc) plane, counter-clockwise seen from +axis */
                        int off[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
                        int32_t q[4];
                        for (int m = 0; m < 4; m++) {
                            int gp[3] = {cell[0], cell[1], cell[2]};
                            gp[axis] += side;
                            gp[b] += off[m][0];
                            gp[cc] += off[m][1];
                            int key = (gp[2] * (n[1] + 1) + gp[1]) * (n[0] + 1) + gp[0];
                            if (map[key] < 0) {
                                map[key] = c.nv;
                                for (int a = 0; a < 3; a++) c.v[3 * c.nv + a] = grid[a][gp[a]];
                                c.nv++;
                            }
                            q[m] = map[key];
                        }
                        if (!side) {
                            int32_t s = q[1];
                            q[1] = q[3];
                            q[3] = s;
                        } /* -axis: reversed */
                        int32_t *t = c.t + 3 * c.nt;
                        if ((i + j + k + axis) % 2 == 0) {
                            t[0] = q[0], t[1] = q[1], t[2] = q[2], t[3] = q[0], t[4] = q[2], t[5] = q[3];
                        } else {
                            t[0] = q[0], t[1] = q[1], t[2] = q[3], t[3] = q[1], t[4] = q[2], t[5] = q[3];
                        }
                        c.nt += 2;
                    }
            }
    free(map);
    cage_bbox(&c);
    return c;
}

static cage_t make_box(const char *name, const double lo[3], const double hi[3], int cells)
{
    int n[3] = {cells, cells, cells};
    double *g[3];
    for (int k = 0; k < 3; k++) {
        g[k] = xmalloc(sizeof(double) * (size_t)(cells + 1));
        for (int i = 0; i <= cells; i++) g[k][i] = lo[k] + (hi[k] - lo[k]) * i / cells;
    }
    unsigned char *f = xmalloc((size_t)(cells * cells * cells));
    memset(f, 1, (size_t)(cells * cells * cells));
    cage_t c = voxel_cage(name, n, g, f);
    for (int k = 0; k < 3; k++) free(g[k]);
    free(f);
    return c;
}

/* "C" in the xy plane: 3x3 cells minus the middle and right of the middle
 * row (a deep notch), 2 cells high; 0.5 spacing. */
static cage_t make_cshape(void)
{
    int n[3] = {3, 3, 2};
    double gx[4] = {-0.75, -0.25, 0.25, 0.75}, gy[4] = {-0.75, -0.25, 0.25, 0.75}, gz[3] = {-0.5, 0, 0.5};
    double *g[3] = {gx, gy, gz};
    unsigned char f[18];
    for (int k = 0; k < 2; k++)
        for (int j = 0; j < 3; j++)
            for (int i = 0; i < 3; i++) f[(k * 3 + j) * 3 + i] = !(j == 1 && i >= 1);
    return voxel_cage("cshape", n, g, f);
}

static void orient_outward_convex(cage_t *c)
{
    for (int32_t t = 0; t < c->nt; t++) {
        int32_t *f = c->t + 3 * t;
        double e1[3], e2[3], nn[3];
        sub3(c->v + 3 * f[1], c->v + 3 * f[0], e1);
        sub3(c->v + 3 * f[2], c->v + 3 * f[0], e2);
        cross3(e1, e2, nn);
        if (dot3(nn, c->v + 3 * f[0]) < 0) {
            int32_t s = f[1];
            f[1] = f[2];
            f[2] = s;
        }
    }
}

static cage_t make_icosphere(const char *name, int levels)
{
    cage_t c;
    memset(&c, 0, sizeof c);
    c.name = name;
    c.convex = 1;
    const double p = (1 + sqrt(5.0)) / 2;
    const double base[12][3] = {{-1, p, 0},  {1, p, 0},  {-1, -p, 0}, {1, -p, 0}, {0, -1, p},  {0, 1, p},
                                {0, -1, -p}, {0, 1, -p}, {p, 0, -1},  {p, 0, 1},  {-p, 0, -1}, {-p, 0, 1}};
    const int faces[20][3] = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                              {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                              {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
    int nt = 20, nv = 12;
    for (int l = 0; l < levels; l++) nt *= 4;
    int maxv = 12 + 30 * (1 << (2 * levels)); /* generous */
    c.v = xmalloc(sizeof(double) * 3 * (size_t)maxv);
    c.t = xmalloc(sizeof(int32_t) * 3 * (size_t)nt);
    for (int i = 0; i < 12; i++) {
        double q[3] = {base[i][0], base[i][1], base[i][2]};
        normalize3(q);
        memcpy(c.v + 3 * i, q, sizeof q);
    }
    int32_t *cur = xmalloc(sizeof(int32_t) * 3 * (size_t)nt);
    for (int i = 0; i < 60; i++) cur[i] = faces[i / 3][i % 3];
    int cnt = 20;
    for (int l = 0; l < levels; l++) {
        int32_t *next = xmalloc(sizeof(int32_t) * 3 * (size_t)cnt * 4);
        /* edge midpoint cache: linear search is fine at these sizes */
        int32_t *ea = xmalloc(sizeof(int32_t) * 3 * (size_t)(cnt * 3)), ne = 0;
        for (int t = 0; t < cnt; t++) {
            int32_t m[3];
            for (int k = 0; k < 3; k++) {
                int32_t a = cur[3 * t + k], b = cur[3 * t + (k + 1) % 3];
                int32_t lo = a < b ? a : b, hi = a < b ? b : a, found = -1;
                for (int32_t e = 0; e < ne; e++)
                    if (ea[3 * e] == lo && ea[3 * e + 1] == hi) {
                        found = ea[3 * e + 2];
                        break;
                    }
                if (found < 0) {
                    double q[3];
                    for (int j = 0; j < 3; j++) q[j] = (c.v[3 * a + j] + c.v[3 * b + j]) / 2;
                    normalize3(q);
                    memcpy(c.v + 3 * nv, q, sizeof q);
                    found = nv++;
                    ea[3 * ne] = lo, ea[3 * ne + 1] = hi, ea[3 * ne + 2] = found;
                    ne++;
                }
                m[k] = found;
            }
            int32_t a = cur[3 * t], b = cur[3 * t + 1], cc = cur[3 * t + 2];
            int32_t quads[4][3] = {{a, m[0], m[2]}, {m[0], b, m[1]}, {m[2], m[1], cc}, {m[0], m[1], m[2]}};
            memcpy(next + 12 * t, quads, sizeof quads);
        }
        free(ea);
        free(cur);
        cur = next;
        cnt *= 4;
    }
    memcpy(c.t, cur, sizeof(int32_t) * 3 * (size_t)nt);
    free(cur);
    c.nv = nv;
    c.nt = nt;
    orient_outward_convex(&c);
    cage_bbox(&c);
    return c;
}

/* Inside test independent of the library: exact cell lookup for voxel
 * cages, face planes for convex ones.  Returns 1 inside, 0 outside, -1 on
 * the boundary (or undecidable). */
static int cage_inside(const cage_t *c, const double *x)
{
    if (c->convex) {
        int on = 0;
        for (int32_t t = 0; t < c->nt; t++) {
            const int32_t *f = c->t + 3 * t;
            double e1[3], e2[3], nn[3], a[3];
            sub3(c->v + 3 * f[1], c->v + 3 * f[0], e1);
            sub3(c->v + 3 * f[2], c->v + 3 * f[0], e2);
            cross3(e1, e2, nn);
            sub3(x, c->v + 3 * f[0], a);
            double s = dot3(a, nn);
            if (s > 0) return 0;
            if (s == 0) on = 1;
        }
        return on ? -1 : 1;
    }
    /* cells touching x (two per coordinate if x is on a grid plane) */
    int lo[3], hi[3];
    for (int k = 0; k < 3; k++) {
        lo[k] = -1, hi[k] = -1;
        if (x[k] < c->g[k][0] || x[k] > c->g[k][c->n[k]]) return 0;
        for (int i = 0; i < c->n[k]; i++)
            if (x[k] >= c->g[k][i] && x[k] <= c->g[k][i + 1]) {
                if (lo[k] < 0) lo[k] = i;
                hi[k] = i;
                if (x[k] == c->g[k][i]) lo[k] = i - 1;
                if (x[k] == c->g[k][i + 1]) hi[k] = i + 1;
            }
    }
    int any = 0, all = 1;
    for (int i = lo[0]; i <= hi[0]; i++)
        for (int j = lo[1]; j <= hi[1]; j++)
            for (int k = lo[2]; k <= hi[2]; k++) {
                int f = voxel_filled(c, i, j, k);
                any |= f;
                all &= f;
            }
    return all ? 1 : any ? -1 : 0;
}

static double cage_surface_dist(const cage_t *c, const double *x)
{
    double d = INFINITY;
    for (int32_t t = 0; t < c->nt; t++) {
        const int32_t *f = c->t + 3 * t;
        d = fmin(d, tri_dist(x, c->v + 3 * f[0], c->v + 3 * f[1], c->v + 3 * f[2]));
    }
    return d;
}

static void tri_normal(const cage_t *c, int32_t t, double *n)
{
    const int32_t *f = c->t + 3 * t;
    double e1[3], e2[3];
    sub3(c->v + 3 * f[1], c->v + 3 * f[0], e1);
    sub3(c->v + 3 * f[2], c->v + 3 * f[0], e2);
    cross3(e1, e2, n);
    normalize3(n);
}

/* ------------------------------------------------------------------ */
/* Point sets                                                           */

enum {
    CAT_INTERIOR,
    CAT_OUTSIDE,
    CAT_FAR,
    CAT_VERTEX,
    CAT_EDGE,
    CAT_FACE,
    CAT_NEAR_VERTEX_IN,
    CAT_NEAR_VERTEX_OUT,
    CAT_NEAR_EDGE_IN,
    CAT_NEAR_EDGE_OUT,
    CAT_NEAR_FACE_IN,
    CAT_NEAR_FACE_OUT,
    CAT_VNEAR_FACE_IN,
    CAT_VNEAR_FACE_OUT,
    CAT_PLANE_OUT,
    CAT_PLANE_IN,
    CAT_WALL_EDGE,
    CAT_WALL_NEAR_IN,
    CAT_WALL_NEAR_OUT,
    CAT_ELEV,
    CAT_COUNT
};
static const char *cat_names[CAT_COUNT] = {"interior",
                                           "outside",
                                           "far",
                                           "on-vertex",
                                           "on-edge",
                                           "on-face",
                                           "1e-9 vertex in",
                                           "1e-9 vertex out",
                                           "1e-9 edge in",
                                           "1e-9 edge out",
                                           "1e-9 face in",
                                           "1e-9 face out",
                                           "1e-12 face in",
                                           "1e-12 face out",
                                           "face plane out",
                                           "face plane in",
                                           "wall shared edge",
                                           "1e-9 wall in",
                                           "1e-9 wall out",
                                           "at switch elevations"};

typedef struct point_t {
    double x[3];
    int cat;
    int inside;       /* 1, 0, -1 (on the surface) */
    double far_ratio; /* distance from the cage centre / diag */
    int exp_n;        /* on-surface: expected weights (vertex, weight) */
    int32_t exp_v[3];
    double exp_w[3];
    int exact;        /* the point is exactly on the surface in floating point */
    double cond;      /* cancellation in the normalisation (mvcq_weights), >= 1 */
    double surf_dist; /* distance to the cage surface */
} point_t;

typedef struct case_t {
    cage_t cage;
    cd_cage *cd;
    point_t *p;
    int np, cap;
    double *xyz;   /* np x 3 */
    double *indep; /* np x nv, independent weights */
    int *indep_kind;
    double *indep_residual;
    int indep_done;
    /* binds per backend */
    cd_binding *bind[3];
    double *w[3];
    int bind_state[3]; /* 0 not tried, 1 ok, -1 unavailable */
} case_t;

static point_t *add_point(case_t *cs, const double *x, int cat)
{
    if (cs->np == cs->cap) {
        cs->cap = cs->cap ? 2 * cs->cap : 256;
        point_t *grown = realloc(cs->p, sizeof *grown * (size_t)cs->cap);
        if (!grown) {
            fprintf(stderr, "out of memory\n");
            exit(2);
        }
        cs->p = grown;
    }
    point_t *p = &cs->p[cs->np++];
    memset(p, 0, sizeof *p);
    memcpy(p->x, x, sizeof p->x);
    p->cat = cat;
    p->inside = cage_inside(&cs->cage, x);
    double c[3];
    for (int k = 0; k < 3; k++) c[k] = (cs->cage.lo[k] + cs->cage.hi[k]) / 2 - x[k];
    p->far_ratio = norm3(c) / cs->cage.diag;
    p->surf_dist = cage_surface_dist(&cs->cage, x);
    return p;
}

/* Is the combination sum b_k p_k exactly representable (dyadic cages)? */
static int combo_exact(const double *x, const double *const p[3], const double b[3], int n)
{
    for (int k = 0; k < 3; k++) {
        __float128 s = 0;
        for (int i = 0; i < n; i++) s += (__float128)b[i] * (__float128)p[i][k];
        if (s != (__float128)x[k]) return 0;
    }
    return 1;
}

/* Edge list (unique) of a cage. */
static int32_t *cage_edges(const cage_t *c, int *count)
{
    int32_t *e = xmalloc(sizeof(int32_t) * 4 * 3 * (size_t)c->nt);
    int n = 0;
    for (int32_t t = 0; t < c->nt; t++)
        for (int k = 0; k < 3; k++) {
            int32_t a = c->t[3 * t + k], b = c->t[3 * t + (k + 1) % 3];
            if (a > b) continue; /* each edge once, from the triangle with a < b */
            e[4 * n] = a, e[4 * n + 1] = b, e[4 * n + 2] = t, e[4 * n + 3] = -1;
            n++;
        }
    /* other triangle of each edge */
    for (int i = 0; i < n; i++)
        for (int32_t t = 0; t < c->nt && e[4 * i + 3] < 0; t++)
            for (int k = 0; k < 3; k++)
                if (c->t[3 * t + k] == e[4 * i + 1] && c->t[3 * t + (k + 1) % 3] == e[4 * i]) e[4 * i + 3] = t;
    *count = n;
    return e;
}

static void build_points(case_t *cs, int n_interior, int n_outside, int n_vertex, int n_edge, int n_face, int n_near)
{
    const cage_t *c = &cs->cage;
    const double diag = c->diag;
    double pt[3];
    /* random interior */
    for (int got = 0, tries = 0; got < n_interior && tries < 100000; tries++) {
        for (int k = 0; k < 3; k++) pt[k] = rnd(c->lo[k], c->hi[k]);
        if (cage_inside(c, pt) != 1 || cage_surface_dist(c, pt) < 1e-3 * diag) continue;
        add_point(cs, pt, CAT_INTERIOR);
        got++;
    }
    /* random outside, within 1.5x the box */
    for (int got = 0, tries = 0; got < n_outside && tries < 100000; tries++) {
        for (int k = 0; k < 3; k++) {
            double m = (c->hi[k] - c->lo[k]) * 0.5;
            pt[k] = rnd(c->lo[k] - m, c->hi[k] + m);
        }
        if (cage_inside(c, pt) != 0 || cage_surface_dist(c, pt) < 1e-3 * diag) continue;
        add_point(cs, pt, CAT_OUTSIDE);
        got++;
    }
    /* far outside: 2, 5 and 20 diagonals from the centre */
    const double far[3] = {2, 5, 20};
    for (int f = 0; f < 3; f++)
        for (int r = 0; r < 3; r++) {
            double d[3];
            random_unit(d);
            for (int k = 0; k < 3; k++) pt[k] = (c->lo[k] + c->hi[k]) / 2 + far[f] * diag * d[k];
            add_point(cs, pt, CAT_FAR);
        }
    /* on vertices (exact by construction) */
    int stride = c->nv / n_vertex > 1 ? c->nv / n_vertex : 1;
    for (int32_t i = 0; i < c->nv; i += stride) {
        point_t *p = add_point(cs, c->v + 3 * i, CAT_VERTEX);
        p->exp_n = 1, p->exp_v[0] = i, p->exp_w[0] = 1, p->exact = 1;
    }
    /* on edges, at dyadic fractions */
    int ne;
    int32_t *edges = cage_edges(c, &ne);
    const double fr[6] = {0.5, 0.25, 0.75, 0.125, 0.625, 0.9375};
    stride = ne / n_edge > 1 ? ne / n_edge : 1;
    for (int i = 0, m = 0; i < ne; i += stride, m++) {
        int32_t a = edges[4 * i], b = edges[4 * i + 1];
        double t = fr[m % 6];
        for (int k = 0; k < 3; k++) pt[k] = c->v[3 * a + k] + t * (c->v[3 * b + k] - c->v[3 * a + k]);
        const double *pp[3] = {c->v + 3 * a, c->v + 3 * b, NULL};
        double bb[3] = {1 - t, t, 0};
        point_t *p = add_point(cs, pt, CAT_EDGE);
        p->exp_n = 2, p->exp_v[0] = a, p->exp_v[1] = b, p->exp_w[0] = 1 - t, p->exp_w[1] = t;
        p->exact = combo_exact(pt, pp, bb, 2);
    }
    /* on faces, at dyadic barycentric coordinates */
    const double bc[4][3] = {{0.25, 0.25, 0.5}, {0.125, 0.375, 0.5}, {0.5, 0.3125, 0.1875}, {0.0625, 0.0625, 0.875}};
    stride = c->nt / n_face > 1 ? c->nt / n_face : 1;
    for (int32_t t = 0, m = 0; t < c->nt; t += stride, m++) {
        const int32_t *f = c->t + 3 * t;
        const double *pp[3] = {c->v + 3 * f[0], c->v + 3 * f[1], c->v + 3 * f[2]};
        const double *b = bc[m % 4];
        for (int k = 0; k < 3; k++) pt[k] = b[0] * pp[0][k] + b[1] * pp[1][k] + b[2] * pp[2][k];
        point_t *p = add_point(cs, pt, CAT_FACE);
        p->exp_n = 3;
        for (int i = 0; i < 3; i++) p->exp_v[i] = f[i], p->exp_w[i] = b[i];
        p->exact = combo_exact(pt, pp, b, 3);
    }
    /* near (1e-9 and 1e-12 of the diagonal): vertices, edges, faces, both sides */
    for (int i = 0; i < n_near; i++) {
        double dir[3];
        /* vertex: towards the box centre (even i) or random, classified by
         * the exact inside test */
        int32_t j = (int32_t)((i * 7919) % c->nv);
        random_unit(dir);
        if (i % 2 == 0) {
            for (int k = 0; k < 3; k++) dir[k] = 0.3 * dir[k] + (c->lo[k] + c->hi[k]) / 2 - c->v[3 * j + k];
            normalize3(dir);
        }
        for (int k = 0; k < 3; k++) pt[k] = c->v[3 * j + k] + 1e-9 * diag * dir[k];
        int in = cage_inside(c, pt);
        if (in >= 0) add_point(cs, pt, in ? CAT_NEAR_VERTEX_IN : CAT_NEAR_VERTEX_OUT);
        /* edge: off the edge along +-(n1 + n2) */
        int e = (i * 104729) % ne;
        int32_t a = edges[4 * e], b = edges[4 * e + 1];
        double n1[3], n2[3];
        if (edges[4 * e + 3] < 0) continue; /* (closed cages: never) */
        tri_normal(c, edges[4 * e + 2], n1);
        tri_normal(c, edges[4 * e + 3], n2);
        for (int k = 0; k < 3; k++) dir[k] = n1[k] + n2[k];
        normalize3(dir);
        double t = fr[i % 6];
        for (int s = -1; s <= 1; s += 2) {
            for (int k = 0; k < 3; k++)
                pt[k] = c->v[3 * a + k] + t * (c->v[3 * b + k] - c->v[3 * a + k]) + s * 1e-9 * diag * dir[k];
            in = cage_inside(c, pt);
            if (in >= 0) add_point(cs, pt, in ? CAT_NEAR_EDGE_IN : CAT_NEAR_EDGE_OUT);
        }
        /* face: along -+ normal, at 1e-9 and 1e-12 */
        int32_t tt = (int32_t)((i * 15485863) % c->nt);
        const int32_t *f = c->t + 3 * tt;
        double nn[3];
        tri_normal(c, tt, nn);
        const double *bb = bc[i % 4];
        for (int s = -1; s <= 1; s += 2)
            for (int lv = 0; lv < 2; lv++) {
                double dist = lv ? 1e-12 : 1e-9;
                for (int k = 0; k < 3; k++)
                    pt[k] = bb[0] * c->v[3 * f[0] + k] + bb[1] * c->v[3 * f[1] + k] + bb[2] * c->v[3 * f[2] + k] +
                            s * dist * diag * nn[k];
                in = cage_inside(c, pt);
                if (in >= 0)
                    add_point(cs, pt,
                              lv ? (in ? CAT_VNEAR_FACE_IN : CAT_VNEAR_FACE_OUT)
                                 : (in ? CAT_NEAR_FACE_IN : CAT_NEAR_FACE_OUT));
            }
    }
    /* in the plane of a face, off the triangle: p0 + alpha e1 + beta e2 */
    const double ab[6][2] = {{-1.5, 0.75}, {2.5, -0.5}, {-0.25, 3}, {1.25, 1.25}, {-3, -2}, {0.5, -1.75}};
    stride = c->nt / 24 > 1 ? c->nt / 24 : 1;
    for (int32_t t = 0, m = 0; t < c->nt; t += stride, m++) {
        const int32_t *f = c->t + 3 * t;
        for (int k = 0; k < 3; k++)
            pt[k] = c->v[3 * f[0] + k] + ab[m % 6][0] * (c->v[3 * f[1] + k] - c->v[3 * f[0] + k]) +
                    ab[m % 6][1] * (c->v[3 * f[2] + k] - c->v[3 * f[0] + k]);
        int in = cage_inside(c, pt);
        if (in < 0 || cage_surface_dist(c, pt) < 1e-6 * diag) continue; /* landed on the surface */
        add_point(cs, pt, in ? CAT_PLANE_IN : CAT_PLANE_OUT);
    }
    /* at the heights where the library changes method (elevation over the
     * plane / distance to the nearest corner just above 1e-4, the double
     * formula's worst case, and just above 0.02, the float kernel's), above
     * a triangle and beside it in its plane */
    stride = c->nt / 8 > 1 ? c->nt / 8 : 1;
    for (int32_t t = 0; t < c->nt; t += stride) {
        const int32_t *f = c->t + 3 * t;
        double nn[3];
        tri_normal(c, t, nn);
        const double at[2][2] = {{0.25, 0.25}, {-0.75, 1.5}}; /* inside, beside (in the plane) */
        const double ratio[2] = {1.05e-4, 0.0205};
        for (int a = 0; a < 2; a++)
            for (int r = 0; r < 2; r++)
                for (int sgn = -1; sgn <= 1; sgn += 2) {
                    double base[3], dmin = INFINITY;
                    for (int k = 0; k < 3; k++)
                        base[k] = c->v[3 * f[0] + k] + at[a][0] * (c->v[3 * f[1] + k] - c->v[3 * f[0] + k]) +
                                  at[a][1] * (c->v[3 * f[2] + k] - c->v[3 * f[0] + k]);
                    for (int m = 0; m < 3; m++) {
                        double d[3];
                        sub3(base, c->v + 3 * f[m], d);
                        dmin = fmin(dmin, norm3(d));
                    }
                    for (int k = 0; k < 3; k++) pt[k] = base[k] + sgn * ratio[r] * dmin * nn[k];
                    if (cage_inside(c, pt) < 0) continue;
                    add_point(cs, pt, CAT_ELEV);
                }
    }
    free(edges);
}

/* Points of a wall made of coplanar triangles: on the edges they share
 * (diagonals and grid lines) and 1e-9 of the diagonal off them. */
static void add_wall_points(case_t *cs)
{
    const cage_t *c = &cs->cage;
    int ne;
    int32_t *edges = cage_edges(c, &ne);
    int got = 0;
    for (int i = 0; i < ne && got < 24; i++) {
        double n1[3], n2[3];
        if (edges[4 * i + 3] < 0) continue;
        tri_normal(c, edges[4 * i + 2], n1);
        tri_normal(c, edges[4 * i + 3], n2);
        if (dot3(n1, n2) < 1 - 1e-15) continue; /* not coplanar */
        int32_t a = edges[4 * i], b = edges[4 * i + 1];
        double t = got % 2 ? 0.25 : 0.5, pt[3];
        for (int k = 0; k < 3; k++) pt[k] = c->v[3 * a + k] + t * (c->v[3 * b + k] - c->v[3 * a + k]);
        point_t *p = add_point(cs, pt, CAT_WALL_EDGE);
        p->exp_n = 2, p->exp_v[0] = a, p->exp_v[1] = b, p->exp_w[0] = 1 - t, p->exp_w[1] = t;
        const double *pp[3] = {c->v + 3 * a, c->v + 3 * b, NULL};
        double bb[3] = {1 - t, t, 0};
        p->exact = combo_exact(pt, pp, bb, 2);
        for (int sgn = -1; sgn <= 1; sgn += 2) {
            double q[3];
            for (int k = 0; k < 3; k++) q[k] = pt[k] + sgn * 1e-9 * c->diag * n1[k];
            int in = cage_inside(c, q);
            if (in >= 0) add_point(cs, q, in ? CAT_WALL_NEAR_IN : CAT_WALL_NEAR_OUT);
        }
        got++;
    }
    free(edges);
}

static void finish_points(case_t *cs)
{
    cs->xyz = xmalloc(sizeof(double) * 3 * (size_t)cs->np);
    for (int i = 0; i < cs->np; i++) memcpy(cs->xyz + 3 * i, cs->p[i].x, sizeof cs->p[i].x);
}

/* ------------------------------------------------------------------ */
/* Backends, contexts, cases (built once, shared by the tests)          */

typedef struct backend_t {
    const char *name;
    cd_backend backend;
    cd_precision precision;
    double wtol; /* weights */
    double ptol; /* positions, relative to the diagonal */
} backend_t;

enum { B_REF = 0, B_CLF = 1, B_CLD = 2, B_COUNT = 3 };
static const backend_t backends[B_COUNT] = {
    {"ref_double", CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE, 1e-12, 1e-12},
    {"cl_float", CD_BACKEND_OPENCL, CD_PRECISION_SINGLE, 1e-5, 1e-5},
    {"cl_double", CD_BACKEND_OPENCL, CD_PRECISION_DOUBLE, 1e-11, 1e-11},
};

static cd_context *contexts[B_COUNT];
static int context_state[B_COUNT]; /* 0 untried, 1 ok, -1 unavailable */
static char context_why[B_COUNT][512];

static cd_context *make_context(cd_backend be, cd_precision pr)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = be;
    o.precision = pr;
    cd_context *ctx = NULL;
    char err[256];
    if (cd_context_create(&o, &ctx, err, sizeof err) != CD_OK) {
        fprintf(stderr, "cannot create a context: %s\n", err);
        exit(2);
    }
    return ctx;
}

/* Context of a backend, or NULL (and test_skip) when it is unavailable:
 * probed with a one-point bind on a tetrahedron. */
static cd_context *backend_context(int b)
{
    if (context_state[b] == 0) {
        cd_context *ctx = make_context(backends[b].backend, backends[b].precision);
        const double v[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
        const int32_t t[12] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
        cd_cage *cage = NULL;
        cd_binding *bind = NULL;
        const double x[3] = {0.1, 0.2, 0.3};
        cd_status st = cd_cage_create(ctx, v, 4, t, 4, &cage, NULL);
        if (st == CD_OK) st = cd_bind(ctx, cage, x, 1, &bind);
        if (st == CD_OK) {
            context_state[b] = 1;
            contexts[b] = ctx;
        } else {
            context_state[b] = -1;
            snprintf(context_why[b], sizeof context_why[b], "%s unavailable: %s", backends[b].name, cd_last_error(ctx));
            cd_context_destroy(ctx);
        }
        cd_binding_destroy(bind);
        cd_cage_destroy(cage);
    }
    if (context_state[b] < 0) {
        test_skip(context_why[b]);
        return NULL;
    }
    return contexts[b];
}

enum { C_CUBE, C_SUBCUBE, C_ICO80, C_ICO320, C_CSHAPE, C_THIN, C_COUNT };
static case_t cases[C_COUNT];
static int cases_built;
static cd_context *ref_ctx; /* for cages and loaders */

static void cleanup(void)
{
    for (int i = 0; i < C_COUNT; i++) {
        case_t *cs = &cases[i];
        for (int b = 0; b < B_COUNT; b++) {
            cd_binding_destroy(cs->bind[b]);
            free(cs->w[b]);
        }
        cd_cage_destroy(cs->cd);
        free(cs->p);
        free(cs->xyz);
        free(cs->indep);
        free(cs->indep_kind);
        free(cs->indep_residual);
        cage_free(&cs->cage);
    }
    for (int b = 0; b < B_COUNT; b++) cd_context_destroy(contexts[b]);
    cd_context_destroy(ref_ctx);
}

static cd_context *reference_ctx(void)
{
    if (!ref_ctx) ref_ctx = make_context(CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE);
    return ref_ctx;
}

static void independent_weights(case_t *cs);
static void build_cases(void)
{
    if (cases_built) return;
    cases_built = 1;
    rng_state = 0x9E3779B97F4A7C15ull;
    const double lo[3] = {-1, -0.75, -0.5}, hi[3] = {1, 1.25, 1.5};
    cases[C_CUBE].cage = make_box("cube", lo, hi, 1);
    cases[C_SUBCUBE].cage = make_box("subcube", lo, hi, 4);
    cases[C_ICO80].cage = make_icosphere("ico80", 1);
    cases[C_ICO320].cage = make_icosphere("ico320", 2);
    cases[C_CSHAPE].cage = make_cshape();
    const double tlo[3] = {-1, -1, -0.0078125}, thi[3] = {1, 1, 0.0078125}; /* 2 x 2 x 1/64: 128:1 */
    cases[C_THIN].cage = make_box("thinbox", tlo, thi, 1);
    cases[C_THIN].cage.name = "thinbox";
    /*                         interior outside vertex edge face near */
    build_points(&cases[C_CUBE], 60, 40, 8, 18, 12, 12);
    build_points(&cases[C_SUBCUBE], 40, 30, 30, 40, 40, 12);
    build_points(&cases[C_ICO80], 40, 30, 20, 30, 30, 12);
    build_points(&cases[C_ICO320], 30, 25, 20, 30, 30, 10);
    build_points(&cases[C_CSHAPE], 50, 40, 30, 40, 40, 14);
    build_points(&cases[C_THIN], 50, 30, 8, 18, 12, 12);
    add_wall_points(&cases[C_SUBCUBE]);
    add_wall_points(&cases[C_CSHAPE]);
    /* C: in the planes of the notch's walls, through the interior (inside)
     * and beyond the cage or inside the notch (outside) */
    const double cpts[][3] = {{-0.25, 0.5, 0.1}, {-0.25, -0.5, -0.3}, {-0.5, -0.25, 0.2}, {-0.625, 0.25, -0.125},
                              {1.0, -0.25, 0.2}, {0.25, 0.25, 0.7},   {-0.25, 0.0, 0.75}, {0.3, 0.0, 0.5},
                              {0.3, 0.0, -0.5},  {0.6, -0.25, -0.7},  {0.1, 0.0, 0.0}};
    for (size_t i = 0; i < sizeof cpts / sizeof cpts[0]; i++) {
        int in = cage_inside(&cases[C_CSHAPE].cage, cpts[i]);
        if (in >= 0) add_point(&cases[C_CSHAPE], cpts[i], in ? CAT_PLANE_IN : CAT_PLANE_OUT);
    }
    for (int i = 0; i < C_COUNT; i++) finish_points(&cases[i]);
    for (int i = 0; i < C_COUNT; i++) {
        cage_t *c = &cases[i].cage;
        cd_cage_report rep = {.struct_size = sizeof rep};
        cd_status st = cd_cage_create(reference_ctx(), c->v, c->nv, c->t, c->nt, &cases[i].cd, &rep);
        CHECK(st == CD_OK); /* a valid closed, consistently oriented cage */
        if (st != CD_OK)
            fprintf(stderr, "    generated cage %s refused: %s\n", c->name, cd_last_error(reference_ctx()));
        CHECK(st != CD_OK || rep.flipped == 0); /* generated outward */
        independent_weights(&cases[i]);
    }
    atexit(cleanup);
}

static void independent_weights(case_t *cs)
{
    if (cs->indep_done) return;
    cs->indep_done = 1;
    const cage_t *c = &cs->cage;
    cs->indep = xmalloc(sizeof(double) * (size_t)cs->np * (size_t)c->nv);
    cs->indep_kind = xmalloc(sizeof(int) * (size_t)cs->np);
    cs->indep_residual = xmalloc(sizeof(double) * (size_t)cs->np);
    for (int i = 0; i < cs->np; i++)
        cs->indep_kind[i] = mvcq_weights(c->v, c->nv, c->t, c->nt, cs->p[i].x, 0, cs->indep + (size_t)i * c->nv,
                                         &cs->indep_residual[i], NULL, &cs->p[i].cond);
}

/* Weights of the case's points with a backend (bound once). */
static const double *case_weights(case_t *cs, int b)
{
    if (cs->bind_state[b] == 0) {
        cd_context *ctx = backend_context(b);
        if (!ctx) {
            cs->bind_state[b] = -1;
            return NULL;
        }
        cd_status st = cd_bind(ctx, cs->cd, cs->xyz, cs->np, &cs->bind[b]);
        CHECK(st == CD_OK);
        if (st != CD_OK) {
            fprintf(stderr, "    bind %s on %s: %s\n", backends[b].name, cs->cage.name, cd_last_error(ctx));
            cs->bind_state[b] = -1;
            return NULL;
        }
        int32_t nv = cs->cage.nv;
        cs->w[b] = xmalloc(sizeof(double) * (size_t)cs->np * (size_t)nv);
        for (int i = 0; i < cs->np; i++)
            CHECK(cd_binding_weights(NULL, cs->bind[b], i, cs->w[b] + (size_t)i * nv, (size_t)nv) == CD_OK);
        cs->bind_state[b] = 1;
    }
    if (cs->bind_state[b] < 0) {
        if (context_state[b] < 0) test_skip(context_why[b]);
        return NULL;
    }
    return cs->w[b];
}

/* Error model behind the tolerances.  The normalised weights are sums of
 * per-triangle contributions divided by their total; a rounding error of
 * the contributions grows by the cancellation cond = sum |w_ti| / |sum w_ti|
 * (from the quad evaluation; 1 inside a convex cage, large outside).  For
 * points outside the cage the mean-vector form used by the library has a
 * second amplification per triangle, ~(distance / triangle size)^2 (m is
 * nearly parallel to the direction of the triangle, c_{i+1} nearly
 * perpendicular to it, so m . c_{i+1} cancels): growth(x) =
 * max(1, (R / l_min)^2) for points outside the cage (more than 1e-3 of
 * the diagonal from its surface), with R the distance from the cage centre and
 * l_min the shortest cage edge (measured: the errors of the far points of
 * every cage and backend are ~eps * cond * (R / l_min)^2).  Tolerance = backend tolerance * cond *
 * growth; points inside, on or near the surface have growth 1. */
static double growth(const case_t *cs, const point_t *p)
{
    /* outside the cage and not near its surface */
    if (p->inside != 0 || p->surf_dist < 1e-3 * cs->cage.diag) return 1;
    double r = p->far_ratio * cs->cage.diag / cs->cage.min_edge;
    return r * r > 1 ? r * r : 1;
}
static double tol_factor(const case_t *cs, const point_t *p) { return (p->cond > 1 ? p->cond : 1) * growth(cs, p); }

static double row_diff(const double *a, const double *b, int32_t n)
{
    double e = 0;
    for (int32_t j = 0; j < n; j++) {
        double d = fabs(a[j] - b[j]);
        if (d > e || isnan(d)) e = d;
    }
    return e;
}

/* Per-category maximum with the worst point, printed as a table row. */
typedef struct stat_t {
    double max[CAT_COUNT];
    int worst[CAT_COUNT];
    int count[CAT_COUNT];
} stat_t;
static void stat_init(stat_t *s)
{
    for (int k = 0; k < CAT_COUNT; k++) s->max[k] = 0, s->worst[k] = -1, s->count[k] = 0;
}
static void stat_add(stat_t *s, int cat, double v, int idx)
{
    s->count[cat]++;
    if (isnan(s->max[cat])) return;
    if (isnan(v) || v > s->max[cat] || s->worst[cat] < 0) {
        s->max[cat] = v;
        s->worst[cat] = idx;
    }
}
static void stat_print(const stat_t *s, const char *what, const char *backend, const char *cage)
{
    fprintf(stderr, "    [%s] %-8s %s:", backend, cage, what);
    for (int k = 0; k < CAT_COUNT; k++)
        if (s->count[k]) fprintf(stderr, " %s %.2g;", cat_names[k], s->max[k]);
    fprintf(stderr, "\n");
}

/* ------------------------------------------------------------------ */
/* 1-2. Linear precision and partition of unity                         */

static void check_linear_precision(int b)
{
    build_cases();
    for (int ci = 0; ci < C_COUNT; ci++) {
        case_t *cs = &cases[ci];
        const double *W = case_weights(cs, b);
        if (!W) return;
        const cage_t *c = &cs->cage;
        stat_t lin, pou;
        stat_init(&lin);
        stat_init(&pou);
        int bad = 0;
        for (int i = 0; i < cs->np; i++) {
            const double *w = W + (size_t)i * c->nv;
            double s[3] = {0, 0, 0}, sum = 0;
            for (int32_t j = 0; j < c->nv; j++) {
                sum += w[j];
                for (int k = 0; k < 3; k++) s[k] += w[j] * c->v[3 * j + k];
            }
            double r[3];
            sub3(s, cs->p[i].x, r);
            double e = norm3(r) / c->diag, eu = fabs(sum - 1);
            stat_add(&lin, cs->p[i].cat, e, i);
            stat_add(&pou, cs->p[i].cat, eu, i);
            double tol = backends[b].ptol * tol_factor(cs, &cs->p[i]);
            if (!(e <= tol) || !(eu <= tol)) {
                if (bad++ < 3)
                    fprintf(
                        stderr,
                        "    %s %s point %d (%s) %.17g %.17g %.17g: |sum w p - x|/diag %.3g, |sum w - 1| %.3g > %.1g\n",
                        backends[b].name, c->name, i, cat_names[cs->p[i].cat], cs->p[i].x[0], cs->p[i].x[1],
                        cs->p[i].x[2], e, eu, tol);
            }
        }
        CHECK(bad == 0);
        stat_print(&lin, "|sum w p - x|/diag", backends[b].name, c->name);
        stat_print(&pou, "|sum w - 1|", backends[b].name, c->name);
        /* cd_evaluate with the rest cage gives the points back */
        double *out = xmalloc(sizeof(double) * 3 * (size_t)cs->np);
        cd_context *ctx = backend_context(b);
        CHECK(cd_evaluate(ctx, cs->bind[b], c->v, CAGE_LEN(cs->bind[b]), out, 3 * (size_t)cs->np) == CD_OK);
        double emax = 0;
        for (int i = 0; i < cs->np; i++) {
            double r[3];
            sub3(out + 3 * i, cs->p[i].x, r);
            emax = fmax(emax, norm3(r) / c->diag / tol_factor(cs, &cs->p[i]));
        }
        CHECK(emax <= backends[b].ptol);
        free(out);
    }
}

static void test_linear_ref(void) { check_linear_precision(B_REF); }
static void test_linear_clf(void) { check_linear_precision(B_CLF); }
static void test_linear_cld(void) { check_linear_precision(B_CLD); }

/* ------------------------------------------------------------------ */
/* 3. Affine invariance through cd_evaluate                             */

static void check_affine(int b)
{
    build_cases();
    uint64_t saved = rng_state;
    rng_state = 0x243F6A8885A308D3ull + (uint64_t)b;
    for (int ci = 0; ci < C_COUNT; ci++) {
        case_t *cs = &cases[ci];
        if (!case_weights(cs, b)) break;
        const cage_t *c = &cs->cage;
        double A[9], t[3], det;
        do {
            for (int k = 0; k < 9; k++) A[k] = (k % 4 == 0 ? 1 : 0) + rnd(-0.4, 0.4);
            det = A[0] * (A[4] * A[8] - A[5] * A[7]) - A[1] * (A[3] * A[8] - A[5] * A[6]) +
                  A[2] * (A[3] * A[7] - A[4] * A[6]);
        } while (fabs(det) < 0.5);
        for (int k = 0; k < 3; k++) t[k] = rnd(-2, 2);
        double *P = xmalloc(sizeof(double) * 3 * (size_t)c->nv);
        for (int32_t j = 0; j < c->nv; j++)
            for (int r = 0; r < 3; r++)
                P[3 * j + r] = A[3 * r] * c->v[3 * j] + A[3 * r + 1] * c->v[3 * j + 1] +
                               A[3 * r + 2] * c->v[3 * j + 2] + t[r];
        double *out = xmalloc(sizeof(double) * 3 * (size_t)cs->np);
        cd_context *ctx = backend_context(b);
        cd_status st = cd_evaluate(ctx, cs->bind[b], P, CAGE_LEN(cs->bind[b]), out, 3 * (size_t)cs->np);
        CHECK(st == CD_OK);
        double emax = 0;
        int worst = -1;
        for (int i = 0; i < cs->np && st == CD_OK; i++) {
            const double *x = cs->p[i].x;
            double r[3];
            for (int k = 0; k < 3; k++)
                r[k] = out[3 * i + k] - (A[3 * k] * x[0] + A[3 * k + 1] * x[1] + A[3 * k + 2] * x[2] + t[k]);
            double e = norm3(r) / c->diag / tol_factor(cs, &cs->p[i]);
            if (e > emax || worst < 0) emax = e, worst = i;
        }
        fprintf(stderr, "    [%s] %-8s affine: max |out - (A x + t)|/diag/far %.2g (point %d, %s)\n", backends[b].name,
                c->name, emax, worst, worst >= 0 ? cat_names[cs->p[worst].cat] : "-");
        CHECK(emax <= backends[b].ptol * 4);
        free(P);
        free(out);
    }
    rng_state = saved;
}

static void test_affine_ref(void) { check_affine(B_REF); }
static void test_affine_clf(void) { check_affine(B_CLF); }
static void test_affine_cld(void) { check_affine(B_CLD); }

static double *bind_weights(int b, case_t *cs, const double *pts, int n);

/* 3b. Translation invariance of the bind: the cage and the points moved
 * far from the origin give the same weights, and cd_evaluate moves the
 * same way.  Dyadic cages and points rounded to multiples of 2^-40, so the
 * moved coordinates are exact and the true weights identical.  A backend
 * that converts absolute coordinates to float before forming p - x loses
 * ~|offset| * 6e-8 / (cage size) here. */
static void check_translation(int b)
{
    build_cases();
    const double offsets[2][3] = {{64, -32, 16}, {4096, -2048, 1024}};
    const int cids[3] = {C_CUBE, C_CSHAPE, C_THIN};
    cd_context *ctx = backend_context(b);
    if (!ctx) return;
    for (int cc = 0; cc < 3; cc++) {
        case_t *cs = &cases[cids[cc]];
        const cage_t *c = &cs->cage;
        CHECK(c->dyadic);
        double *P0 = xmalloc(sizeof(double) * 3 * (size_t)cs->np);
        for (int i = 0; i < 3 * cs->np; i++) P0[i] = nearbyint(cs->xyz[i] * 1099511627776.0) / 1099511627776.0;
        double *W0 = bind_weights(b, cs, P0, cs->np);
        if (!W0) {
            free(P0);
            return;
        }
        for (int oi = 0; oi < 2; oi++) {
            const double *t = offsets[oi];
            double *V = xmalloc(sizeof(double) * 3 * (size_t)c->nv), *P = xmalloc(sizeof(double) * 3 * (size_t)cs->np);
            for (int32_t j = 0; j < c->nv; j++)
                for (int k = 0; k < 3; k++) V[3 * j + k] = c->v[3 * j + k] + t[k];
            for (int i = 0; i < cs->np; i++)
                for (int k = 0; k < 3; k++) {
                    P[3 * i + k] = P0[3 * i + k] + t[k];
                    if (P[3 * i + k] - t[k] != P0[3 * i + k]) CHECK(!"translated point not exact");
                }
            cd_cage *cage = NULL;
            cd_binding *bind = NULL;
            CHECK(cd_cage_create(ctx, V, c->nv, c->t, c->nt, &cage, NULL) == CD_OK);
            CHECK(cd_bind(ctx, cage, P, cs->np, &bind) == CD_OK);
            double *row = xmalloc(sizeof(double) * (size_t)c->nv);
            double emax = 0, enorm = 0;
            int bad = 0, worst = -1;
            for (int i = 0; bind && i < cs->np; i++) {
                CHECK(cd_binding_weights(NULL, bind, i, row, (size_t)c->nv) == CD_OK);
                double e = row_diff(row, W0 + (size_t)i * c->nv, c->nv);
                double tol = backends[b].wtol * tol_factor(cs, &cs->p[i]);
                if (e / tol > enorm || worst < 0) enorm = e / tol, worst = i;
                if (growth(cs, &cs->p[i]) == 1) emax = fmax(emax, e);
                if (!(e <= tol)) bad++;
            }
            /* evaluate: the moved rest cage plus a small deformation */
            double *D = xmalloc(sizeof(double) * 3 * (size_t)c->nv), *D0 = xmalloc(sizeof(double) * 3 * (size_t)c->nv);
            for (int32_t j = 0; j < 3 * c->nv; j++) {
                double d = ldexp(nearbyint(ldexp(0.05 * c->diag * sin(1.7 * j), 20)), -20); /* exact after the move */
                D0[j] = c->v[j] + d;
                D[j] = V[j] + d;
            }
            double *out = xmalloc(sizeof(double) * 3 * (size_t)cs->np),
                   *out0 = xmalloc(sizeof(double) * 3 * (size_t)cs->np);
            double pe = 0;
            cd_binding *bind0 = NULL;
            CHECK(cd_bind(ctx, cs->cd, P0, cs->np, &bind0) == CD_OK);
            if (bind && bind0) {
                CHECK(cd_evaluate(ctx, bind, D, CAGE_LEN(bind), out, 3 * (size_t)cs->np) == CD_OK);
                CHECK(cd_evaluate(ctx, bind0, D0, CAGE_LEN(bind0), out0, 3 * (size_t)cs->np) == CD_OK);
                for (int i = 0; i < cs->np; i++) {
                    double r[3];
                    for (int k = 0; k < 3; k++) r[k] = out[3 * i + k] - t[k] - out0[3 * i + k];
                    pe = fmax(pe, norm3(r) / c->diag / tol_factor(cs, &cs->p[i]));
                }
            }
            fprintf(
                stderr,
                "    [%s] %-8s offset %5g: max |w(moved) - w| %.2g (inside/near points), worst |diff| / tolerance %.2g "
                "(point %d, %s); cd_evaluate |out - t - out0| / diag / tolerance factor %.2g\n",
                backends[b].name, c->name, t[0], emax, enorm, worst, worst >= 0 ? cat_names[cs->p[worst].cat] : "-",
                pe);
            CHECK(bad == 0);
            CHECK(pe <= backends[b].ptol);
            free(V), free(P), free(row), free(D), free(D0), free(out), free(out0);
            cd_binding_destroy(bind);
            cd_binding_destroy(bind0);
            cd_cage_destroy(cage);
        }
        free(P0);
        free(W0);
    }
}

static void test_translation_ref(void) { check_translation(B_REF); }
static void test_translation_clf(void) { check_translation(B_CLF); }
static void test_translation_cld(void) { check_translation(B_CLD); }

/* ------------------------------------------------------------------ */
/* 4. Agreement with the independent quad evaluation, per weight        */

static void check_independent(int b)
{
    build_cases();
    for (int ci = 0; ci < C_COUNT; ci++) {
        case_t *cs = &cases[ci];
        const double *W = case_weights(cs, b);
        if (!W) return;
        independent_weights(cs);
        const cage_t *c = &cs->cage;
        stat_t st, stc;
        stat_init(&st);
        stat_init(&stc);
        int bad = 0;
        for (int i = 0; i < cs->np; i++) {
            CHECK(cs->indep_kind[i] >= 0);
            const double *w = W + (size_t)i * c->nv, *q = cs->indep + (size_t)i * c->nv;
            double e = 0;
            int jw = 0;
            for (int32_t j = 0; j < c->nv; j++) {
                double d = fabs(w[j] - q[j]);
                if (d > e || isnan(d)) e = d, jw = j;
            }
            stat_add(&st, cs->p[i].cat, e, i);
            stat_add(&stc, cs->p[i].cat, e / tol_factor(cs, &cs->p[i]), i);
            double tol = backends[b].wtol * tol_factor(cs, &cs->p[i]);
            if (!(e <= tol)) {
                if (bad++ < 4)
                    fprintf(stderr,
                            "    %s %s point %d (%s) (%.17g, %.17g, %.17g): weight %d = %.17g, independent %.17g "
                            "(|diff| %.3g > %.1g)\n",
                            backends[b].name, c->name, i, cat_names[cs->p[i].cat], cs->p[i].x[0], cs->p[i].x[1],
                            cs->p[i].x[2], jw, w[jw], q[jw], e, tol);
            }
        }
        if (bad) fprintf(stderr, "    %s %s: %d points disagree\n", backends[b].name, c->name, bad);
        CHECK(bad == 0);
        stat_print(&st, "max |w - w_quad|", backends[b].name, c->name);
        stat_print(&stc, "max |w - w_quad| / (cond growth)", backends[b].name, c->name);
    }
}

static void test_indep_ref(void) { check_independent(B_REF); }
static void test_indep_clf(void) { check_independent(B_CLF); }
static void test_indep_cld(void) { check_independent(B_CLD); }

/* ------------------------------------------------------------------ */
/* 5. On the surface: the piecewise-linear interpolation, zero elsewhere */

static void check_surface(int b)
{
    build_cases();
    /* float weights are stored as float: rounding only */
    const double tol = backends[b].precision == CD_PRECISION_SINGLE ? 1e-7 : 1e-12;
    for (int ci = 0; ci < C_COUNT; ci++) {
        case_t *cs = &cases[ci];
        const double *W = case_weights(cs, b);
        if (!W) return;
        const cage_t *c = &cs->cage;
        double *expect = xmalloc(sizeof(double) * (size_t)c->nv);
        double emax[3] = {0, 0, 0};
        int n = 0, nexact = 0, bad = 0;
        for (int i = 0; i < cs->np; i++) {
            const point_t *p = &cs->p[i];
            if (!p->exp_n) continue;
            n++;
            nexact += p->exact;
            for (int32_t j = 0; j < c->nv; j++) expect[j] = 0;
            for (int k = 0; k < p->exp_n; k++) expect[p->exp_v[k]] += p->exp_w[k];
            const double *w = W + (size_t)i * c->nv;
            double e = 0;
            for (int32_t j = 0; j < c->nv; j++) e = fmax(e, fabs(w[j] - expect[j]));
            if (isnan(w[0])) e = NAN;
            int slot = p->exp_n - 1;
            emax[slot] = fmax(emax[slot], e);
            if (!(e <= tol) && bad++ < 4)
                fprintf(stderr, "    %s %s point %d (%s, exact %d) (%.17g, %.17g, %.17g): max |w - barycentric| %.3g\n",
                        backends[b].name, c->name, i, cat_names[p->cat], p->exact, p->x[0], p->x[1], p->x[2], e);
        }
        CHECK(bad == 0);
        CHECK(n > 0);
        if (c->dyadic) CHECK(nexact == n); /* the generator built them exactly */
        fprintf(
            stderr,
            "    [%s] %-8s surface (%d points, %d exact): max |w - piecewise linear| vertex %.2g edge %.2g face %.2g\n",
            backends[b].name, c->name, n, nexact, emax[0], emax[1], emax[2]);
        free(expect);
    }
}

static void test_surface_ref(void) { check_surface(B_REF); }
static void test_surface_clf(void) { check_surface(B_CLF); }
static void test_surface_cld(void) { check_surface(B_CLD); }

/* Points on a sliver (geom_sliver_cube's triangle 10) get its barycentric
 * weights: the snap test's closest point had come from products of dot
 * products, which lost eps |p - x|^4 / |N|^2, so a point on a sliver of
 * height 1e-6 was 3e-6 off it, not snapped, and got the long edge's weights
 * (0.5, 0.5 and 0 for the apex), in every backend. */
static void check_sliver_surface(int b)
{
    cd_context *ctx = backend_context(b);
    if (!ctx) return;
    const double heights[3] = {1e-4, 1e-6, 1e-8}, bary[3][3] = {{0.25, 0.25, 0.5}, {0.6, 0.3, 0.1}, {0.1, 0.1, 0.8}};
    double worst = 0;
    for (int k = 0; k < 3; k++) {
        test_mesh c = geom_sliver_cube(heights[k]);
        cd_cage *cage = NULL;
        CHECK(cd_cage_create(ctx, c.v, c.nv, c.t, c.nt, &cage, NULL) == CD_OK);
        const int32_t *tri = c.t + 3 * 10;
        double x[9];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                x[3 * i + j] = bary[i][0] * c.v[3 * tri[0] + j] + bary[i][1] * c.v[3 * tri[1] + j] +
                               bary[i][2] * c.v[3 * tri[2] + j];
        cd_binding *bind = NULL;
        CHECK(cage && cd_bind(ctx, cage, x, 3, &bind) == CD_OK);
        for (int i = 0; bind && i < 3; i++) {
            double w[9];
            CHECK(cd_binding_weights(NULL, bind, i, w, 9) == CD_OK);
            for (int v = 0; v < 9; v++) {
                double expect = 0;
                for (int q = 0; q < 3; q++) expect += tri[q] == v ? bary[i][q] : 0;
                worst = fmax(worst, fabs(w[v] - expect));
            }
        }
        cd_binding_destroy(bind);
        cd_cage_destroy(cage);
        geom_free(&c);
    }
    fprintf(stderr, "    [%s] points on slivers of height 1e-4 .. 1e-8: max |w - barycentric| %.2g\n", backends[b].name,
            worst);
    CHECK(worst < 1e-6);
}

static void test_sliver_surface_ref(void) { check_sliver_surface(B_REF); }
static void test_sliver_surface_clf(void) { check_sliver_surface(B_CLF); }
static void test_sliver_surface_cld(void) { check_sliver_surface(B_CLD); }

/* ------------------------------------------------------------------ */
/* 6. OpenCL float against the reference double                         */

static void test_float_vs_double(void)
{
    build_cases();
    double in_near = 0, outside = 0, far = 0; /* max |w_float - w_double| by kind of point */
    for (int ci = 0; ci < C_COUNT; ci++) {
        case_t *cs = &cases[ci];
        const double *Wf = case_weights(cs, B_CLF);
        if (!Wf) return;
        const double *Wd = case_weights(cs, B_REF);
        if (!Wd) return;
        const cage_t *c = &cs->cage;
        stat_t st;
        stat_init(&st);
        int bad = 0;
        for (int i = 0; i < cs->np; i++) {
            double e = row_diff(Wf + (size_t)i * c->nv, Wd + (size_t)i * c->nv, c->nv);
            stat_add(&st, cs->p[i].cat, e, i);
            if (!(e <= 1e-5 * tol_factor(cs, &cs->p[i]))) bad++;
            if (cs->p[i].cat == CAT_FAR) far = fmax(far, e);
            else if (growth(cs, &cs->p[i]) > 1) outside = fmax(outside, e);
            else in_near = fmax(in_near, e);
        }
        stat_print(&st, "max |w_float - w_double|", "cl_float vs ref", c->name);
        CHECK(bad == 0);
    }
    fprintf(stderr,
            "    max weight difference OpenCL float vs reference double: inside/on/near the surface %.3g; "
            "outside (> 1e-3 diag from the surface, not far) %.3g; far (2-20 diagonals) %.3g\n",
            in_near, outside, far);
}

/* ------------------------------------------------------------------ */
/* 7. Continuity near the surface and the library's switch thresholds   */

/* Binds points with backend b and returns their weights (n x nv). */
static double *bind_weights(int b, case_t *cs, const double *pts, int n)
{
    cd_context *ctx = backend_context(b);
    if (!ctx) return NULL;
    cd_binding *bind = NULL;
    cd_status st = cd_bind(ctx, cs->cd, pts, n, &bind);
    CHECK(st == CD_OK);
    if (st != CD_OK) {
        fprintf(stderr, "    bind: %s\n", cd_last_error(ctx));
        return NULL;
    }
    int32_t nv = cs->cage.nv;
    double *w = xmalloc(sizeof(double) * (size_t)n * (size_t)nv);
    for (int i = 0; i < n; i++) CHECK(cd_binding_weights(NULL, bind, i, w + (size_t)i * nv, (size_t)nv) == CD_OK);
    cd_binding_destroy(bind);
    return w;
}

static void check_continuity(int b)
{
    build_cases();
    const int dbl = backends[b].precision == CD_PRECISION_DOUBLE;
    const double floor_ = dbl ? (b == B_REF ? 2e-13 : 2e-12) : 3e-6; /* precision of the weights */
    const int cids[4] = {C_CUBE, C_SUBCUBE, C_ICO320, C_THIN};
    for (int cc = 0; cc < 4; cc++) {
        case_t *cs = &cases[cids[cc]];
        const cage_t *c = &cs->cage;
        const double diag = c->diag;
        /* a triangle, a point q on it (dyadic barycentric), an edge point e */
        int32_t t = c->nt / 3;
        const int32_t *f = c->t + 3 * t;
        double n[3];
        tri_normal(c, t, n);
        const double bq[3] = {0.25, 0.25, 0.5};
        double q[3], e[3], edir[3];
        for (int k = 0; k < 3; k++) {
            q[k] = bq[0] * c->v[3 * f[0] + k] + bq[1] * c->v[3 * f[1] + k] + bq[2] * c->v[3 * f[2] + k];
            e[k] = 0.5 * c->v[3 * f[0] + k] + 0.5 * c->v[3 * f[1] + k];
        }
        /* the other triangle at edge f0-f1, for the inward bisector */
        int32_t other = -1;
        for (int32_t s = 0; s < c->nt && other < 0; s++)
            for (int k = 0; k < 3; k++)
                if (c->t[3 * s + k] == f[1] && c->t[3 * s + (k + 1) % 3] == f[0]) other = s;
        CHECK(other >= 0);
        if (other < 0) continue;
        double n2[3];
        tri_normal(c, other, n2);
        for (int k = 0; k < 3; k++) edir[k] = -(n[k] + n2[k]);
        if (norm3(edir) < 1e-9)
            memcpy(edir, n, sizeof edir), edir[0] = -edir[0], edir[1] = -edir[1], edir[2] = -edir[2];
        normalize3(edir);

        /* (a) approach q and e from inside (and q from outside):
         * distances 1e-3, 1e-5, ..., 1e-13 of the diagonal, then 0 */
        enum { NA = 7 };
        const double dist[NA] = {1e-3, 1e-5, 1e-7, 1e-9, 1e-11, 1e-13, 0};
        double pts[3 * NA * 3];
        for (int s = 0; s < NA; s++)
            for (int k = 0; k < 3; k++) {
                pts[3 * s + k] = q[k] - dist[s] * diag * n[k];
                pts[3 * (NA + s) + k] = q[k] + dist[s] * diag * n[k];
                pts[3 * (2 * NA + s) + k] = e[k] + dist[s] * diag * edir[k];
            }
        double *W = bind_weights(b, cs, pts, 3 * NA);
        if (!W) return;
        double grad = 1; /* |dw/dd| scale (d in diagonals), from the first samples */
        for (int seq = 0; seq < 3; seq++) {
            double *expect_row = xcalloc((size_t)c->nv, sizeof(double));
            for (int32_t j = 0; j < c->nv; j++) expect_row[j] = 0;
            if (seq < 2)
                for (int k = 0; k < 3; k++) expect_row[f[k]] += bq[k];
            else expect_row[f[0]] += 0.5, expect_row[f[1]] += 0.5;
            double err[NA];
            for (int s = 0; s < NA; s++) err[s] = row_diff(W + (size_t)(seq * NA + s) * c->nv, expect_row, c->nv);
            /* error ~ C d (1 + log(d0 / d)), C from the first sample */
            double C = err[0] / dist[0];
            grad = fmax(grad, C);
            int ok = 1;
            for (int s = 1; s < NA; s++) {
                double bound = 2 * C * dist[s] * (1 + log(dist[0] / fmax(dist[s], 1e-300))) + floor_;
                if (dist[s] == 0) bound = floor_;
                if (!(err[s] <= bound) || !(err[s] <= 1.5 * err[s - 1] + floor_)) { /* bound, monotone enough */
                    ok = 0;
                    fprintf(stderr, "    d = %g: |w - linear| %.3g (bound %.3g, previous %.3g)\n", dist[s], err[s],
                            bound, err[s - 1]);
                }
            }
            CHECK(ok);
            fprintf(stderr, "    [%s] %-8s approach %-11s: |w - linear| at d = 1e-3..1e-13, 0:", backends[b].name,
                    c->name,
                    seq == 0   ? "face inside"
                    : seq == 1 ? "face outside"
                               : "edge inside");
            for (int s = 0; s < NA; s++) fprintf(stderr, " %.2g", err[s]);
            fprintf(stderr, "%s\n", ok ? "" : "  <- not converging like O(d log d)");
            free(expect_row);
        }
        free(W);

        /* (b) steps of 1e-7 diag away from the face (across the surface snap),
         * and pairs straddling the heights where the library changes method
         * (elevation over the plane / distance to the nearest corner = 1e-4,
         * 0.02; surface snap 1e-13 diag), plus generic heights. */
        double dmin = INFINITY;
        for (int k = 0; k < 3; k++) {
            double r[3];
            sub3(q, c->v + 3 * f[k], r);
            dmin = fmin(dmin, norm3(r));
        }
        enum { NS = 12 };
        double heights[NS] = {1e-13 * diag, 1e-4 * dmin, 0.02 * dmin, 1e-12 * diag, 1e-10 * diag, 1e-8 * diag,
                              1e-6 * diag,  1e-5 * diag, 1e-3 * diag, 0.015 * dmin, 0.03 * dmin,  2e-4 * dmin};
        const int nstep = 8;
        double *P = xmalloc(sizeof(double) * 3 * (size_t)(nstep + 2 * NS));
        for (int s = 0; s < nstep; s++)
            for (int k = 0; k < 3; k++) P[3 * s + k] = q[k] - s * 1e-7 * diag * n[k];
        for (int s = 0; s < NS; s++)
            for (int side = 0; side < 2; side++) {
                double h = heights[s] * (side ? 1 + 1e-6 : 1 - 1e-6);
                for (int k = 0; k < 3; k++) P[3 * (nstep + 2 * s + side) + k] = q[k] - h * n[k];
            }
        W = bind_weights(b, cs, P, nstep + 2 * NS);
        if (!W) {
            free(P);
            return;
        }
        double jmax = 0, smax = 0;
        int ok = 1;
        for (int s = 0; s + 1 < nstep; s++) {
            double d = row_diff(W + (size_t)s * c->nv, W + (size_t)(s + 1) * c->nv, c->nv);
            smax = fmax(smax, d);
            /* O(1e-7): the gradient (grad / diag, measured above) times the step */
            if (!(d <= 4 * grad * 1e-7 + floor_)) {
                ok = 0;
                fprintf(stderr, "    step %d -> %d (1e-7 diag each): |dw| = %.3g > %.3g\n", s, s + 1, d,
                        4 * grad * 1e-7 + floor_);
            }
        }
        for (int s = 0; s < NS; s++) {
            double d = row_diff(W + (size_t)(nstep + 2 * s) * c->nv, W + (size_t)(nstep + 2 * s + 1) * c->nv, c->nv);
            double step = 2e-6 * heights[s] / diag;
            jmax = fmax(jmax, d);
            if (!(d <= 4 * grad * step * (1 + fabs(log(heights[s] / diag))) + floor_)) {
                ok = 0;
                fprintf(stderr, "    jump at height %.3g diag: |dw| = %.3g\n", heights[s] / diag, d);
            }
        }
        CHECK(ok);
        fprintf(stderr, "    [%s] %-8s steps of 1e-7 diag: max |dw| %.2g; straddling thresholds: max |dw| %.2g\n",
                backends[b].name, c->name, smax, jmax);
        free(W);
        free(P);
    }
}

static void test_continuity_ref(void) { check_continuity(B_REF); }
static void test_continuity_clf(void) { check_continuity(B_CLF); }
static void test_continuity_cld(void) { check_continuity(B_CLD); }

/* ------------------------------------------------------------------ */
/* 8. Winding numbers                                                   */

static void check_winding(int b)
{
    build_cases();
    cd_context *ctx = backend_context(b);
    if (!ctx) return;
    const double tol = backends[b].precision == CD_PRECISION_SINGLE || backends[b].backend == CD_BACKEND_OPENCL ? 1e-4
                                                                                                                : 1e-10;
    for (int ci = 0; ci < C_COUNT; ci++) {
        case_t *cs = &cases[ci];
        const cage_t *c = &cs->cage;
        /* points with a margin from the surface (float winding near the surface is not meaningful) */
        int n = 0, nout = 0;
        double *pts = xmalloc(sizeof(double) * 3 * (size_t)cs->np);
        int *in = xmalloc(sizeof(int) * (size_t)cs->np);
        for (int i = 0; i < cs->np; i++) {
            const point_t *p = &cs->p[i];
            if (p->inside < 0 || cage_surface_dist(c, p->x) < 1e-3 * c->diag) continue;
            memcpy(pts + 3 * n, p->x, sizeof p->x);
            in[n] = p->inside;
            nout += !p->inside;
            n++;
        }
        double *wn = xmalloc(sizeof(double) * (size_t)n);
        int64_t outside = -1;
        CHECK(cd_cage_winding(ctx, cs->cd, pts, n, wn, &outside) == CD_OK);
        double emax = 0;
        int bad = 0;
        for (int i = 0; i < n; i++) {
            double e = fabs(wn[i] - in[i]);
            emax = fmax(emax, e);
            if (!(e <= tol) && bad++ < 3)
                fprintf(stderr, "    %s %s: winding at (%g, %g, %g) = %.9g, expected %d\n", backends[b].name, c->name,
                        pts[3 * i], pts[3 * i + 1], pts[3 * i + 2], wn[i], in[i]);
        }
        CHECK(bad == 0);
        CHECK(outside == nout);
        CHECK(n > 20 && nout > 5 && nout < n - 5);
        /* outside_count without the array */
        int64_t outside2 = -1;
        CHECK(cd_cage_winding(ctx, cs->cd, pts, n, NULL, &outside2) == CD_OK);
        CHECK(outside2 == nout);
        fprintf(stderr, "    [%s] %-8s winding: %d points (%d outside), max |w - expected| %.2g, outside_count %lld\n",
                backends[b].name, c->name, n, nout, emax, (long long)outside);
        free(pts);
        free(in);
        free(wn);
    }
    /* an inward-oriented cube is flipped by cd_cage_create: still 1 inside */
    cage_t *cube = &cases[C_CUBE].cage;
    int32_t *tf = xmalloc(sizeof(int32_t) * 3 * (size_t)cube->nt);
    for (int32_t t = 0; t < cube->nt; t++)
        tf[3 * t] = cube->t[3 * t], tf[3 * t + 1] = cube->t[3 * t + 2], tf[3 * t + 2] = cube->t[3 * t + 1];
    cd_cage *inward = NULL;
    cd_cage_report rep = {.struct_size = sizeof rep};
    CHECK(cd_cage_create(ctx, cube->v, cube->nv, tf, cube->nt, &inward, &rep) == CD_OK);
    CHECK(rep.flipped == 1);
    const double pts[6] = {0.1, 0.2, 0.3, 3, 0.2, 0.3};
    double wn[2];
    int64_t outside = -1;
    CHECK(cd_cage_winding(ctx, inward, pts, 2, wn, &outside) == CD_OK);
    CHECK_NEAR(wn[0], 1, tol);
    CHECK_NEAR(wn[1], 0, tol);
    CHECK(outside == 1);
    cd_cage_destroy(inward);
    free(tf);
}

static void test_winding_ref(void) { check_winding(B_REF); }
static void test_winding_cl(void) { check_winding(B_CLF); }

/* ------------------------------------------------------------------ */
/* The independent evaluation itself                                    */

static void test_independent_self(void)
{
    build_cases();
    /* regular octahedron: by symmetry 1/6 each at the centre */
    const double ov[18] = {1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1};
    const int32_t ot[24] = {0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5};
    double w[8], res;
    const double o[3] = {0, 0, 0};
    CHECK(mvcq_weights(ov, 6, ot, 8, o, 0, w, &res, NULL, NULL) == MVCQ_REGULAR);
    for (int j = 0; j < 6; j++) CHECK_NEAR(w[j], 1.0 / 6, 1e-16);
    /* regular tetrahedron: 1/4 at the centroid */
    const double tv[12] = {1, 1, 1, 1, -1, -1, -1, 1, -1, -1, -1, 1};
    const int32_t tt[12] = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2};
    CHECK(mvcq_weights(tv, 4, tt, 4, o, 0, w, &res, NULL, NULL) == MVCQ_REGULAR);
    for (int j = 0; j < 4; j++) CHECK_NEAR(w[j], 0.25, 1e-16);
    /* linear precision of the quad evaluation (residual in quad) over all points */
    double rmax = 0, rplane = 0, rraw = 0;
    int rworst = 0, rcase = 0;
    int counts[5] = {0, 0, 0, 0, 0};
    for (int ci = 0; ci < C_COUNT; ci++) {
        case_t *cs = &cases[ci];
        independent_weights(cs);
        for (int i = 0; i < cs->np; i++) {
            int k = cs->indep_kind[i];
            if (k == MVCQ_REGULAR) {
                /* in a triangle's plane up to rounding (1e-17) the paper's
                 * formula is 0/0 for that triangle: ~1e-17 absolute there */
                int plane = cs->p[i].cat == CAT_PLANE_OUT || cs->p[i].cat == CAT_PLANE_IN;
                /* relative to the conditioning (cancellation, and for far
                 * points the paper's numerator cancels like (size / R)^2 too) */
                double r = cs->indep_residual[i] / tol_factor(cs, &cs->p[i]);
                if (plane) rplane = fmax(rplane, r);
                else if (r > rmax) rmax = r, rworst = cs->p[i].cat, rcase = ci;
                rraw = fmax(rraw, cs->indep_residual[i]);
            }
            CHECK(k >= 0);
            if (k >= 0) counts[k]++;
            /* exact surface points are recognised as such */
            if (cs->p[i].exact && cs->p[i].cat == CAT_VERTEX) CHECK(k == MVCQ_ON_VERTEX);
            if (cs->p[i].exact && (cs->p[i].cat == CAT_EDGE || cs->p[i].cat == CAT_WALL_EDGE)) CHECK(k == MVCQ_ON_EDGE);
            if (cs->p[i].exact && cs->p[i].cat == CAT_FACE) CHECK(k == MVCQ_ON_FACE);
            if (!cs->p[i].exp_n) CHECK(k == MVCQ_REGULAR);
        }
    }
    fprintf(stderr,
            "    quad linear-precision residual |sum w p - x| / diag / conditioning: max %.2g (points in a face's "
            "plane: %.2g; raw max over all %.2g; worst: %s, %s); kinds regular %d vertex %d edge %d face %d\n",
            rmax, rplane, rraw, cases[rcase].cage.name, cat_names[rworst], counts[0], counts[1], counts[2], counts[3]);
    /* near a face the paper's sin(h) ~ (distance / size)^2 keeps only
     * eps_q / sin(h) relative digits (a factor common to the triangle's
     * three weights, so mostly cancelling): 1e-22 at 1e-12 of a thin box */
    CHECK(rmax <= 1e-22);
    CHECK(rplane <= 1e-15);
    /* the on-edge rule and the paper's on-face rule give the same weights on edges */
    double emax = 0;
    int nedge = 0;
    for (int ci = 0; ci < C_COUNT; ci++) {
        case_t *cs = &cases[ci];
        const cage_t *c = &cs->cage;
        double *w2 = xmalloc(sizeof(double) * (size_t)c->nv);
        for (int i = 0; i < cs->np; i++) {
            if (cs->p[i].exp_n != 2) continue;
            int k = mvcq_weights(c->v, c->nv, c->t, c->nt, cs->p[i].x, MVCQ_NO_EDGE_RULE, w2, NULL, NULL, NULL);
            CHECK(k == MVCQ_ON_FACE || k == MVCQ_REGULAR);
            emax = fmax(emax, row_diff(w2, cs->indep + (size_t)i * c->nv, c->nv));
            nedge++;
        }
        free(w2);
    }
    fprintf(stderr, "    on-edge rule vs on-face rule on %d edge points: max difference %.2g\n", nedge, emax);
    CHECK(emax <= 1e-15);
    /* invariance of the quad evaluation under a similarity (scale 3, shift) */
    case_t *cs = &cases[C_CSHAPE];
    const cage_t *c = &cs->cage;
    double *v2 = xmalloc(sizeof(double) * 3 * (size_t)c->nv), *w2 = xmalloc(sizeof(double) * (size_t)c->nv);
    for (int32_t j = 0; j < 3 * c->nv; j++) v2[j] = 3 * c->v[j] + (j % 3 == 1 ? 8 : -4);
    double smax = 0;
    for (int i = 0; i < cs->np; i += 3) {
        double x2[3];
        for (int k = 0; k < 3; k++) x2[k] = 3 * cs->p[i].x[k] + (k == 1 ? 8 : -4);
        CHECK(mvcq_weights(v2, c->nv, c->t, c->nt, x2, 0, w2, NULL, NULL, NULL) >= 0);
        smax = fmax(smax, row_diff(w2, cs->indep + (size_t)i * c->nv, c->nv) / (cs->p[i].cond > 1 ? cs->p[i].cond : 1));
    }
    fprintf(stderr, "    quad evaluation under x -> 3x + (-4, 8, -4): max weight change %.2g\n", smax);
    CHECK(smax <= 1e-14);
    free(v2);
    free(w2);
}

/* ------------------------------------------------------------------ */
/* 9. Real data: published cages with deformed poses                    */

static void test_shared_pairs(void)
{
    const char *root = test_shared_data();
    if (!root) {
        test_skip("no shared data (../shared/data)");
        return;
    }
    static const char *pairs[3][2] = {
        {"qmvc_bench", "cage_qmvc"}, {"qmvc_spikybox", "cage_qmvc"}, {"cactus", "cage_qmvc"}};
    cd_context *ref = backend_context(B_REF);
    if (!ref) return;
    int done = 0;
    for (int pi = 0; pi < 3; pi++) {
        char mp[1024], cp[1024], dp[1024];
        snprintf(mp, sizeof mp, "%s/pairs/%s/model.obj", root, pairs[pi][0]);
        snprintf(cp, sizeof cp, "%s/pairs/%s/%s.obj", root, pairs[pi][0], pairs[pi][1]);
        snprintf(dp, sizeof dp, "%s/pairs/%s/%s_deformed.obj", root, pairs[pi][0], pairs[pi][1]);
        FILE *probe = fopen(dp, "r");
        if (!probe) continue;
        fclose(probe);
        cd_mesh *model = NULL, *cagem = NULL, *defm = NULL;
        cd_status st = cd_mesh_load_obj(ref, mp, &model);
        if (st == CD_OK) st = cd_mesh_load_obj(ref, cp, &cagem);
        if (st == CD_OK) st = cd_mesh_load_obj(ref, dp, &defm);
        CHECK(st == CD_OK);
        if (st != CD_OK) {
            fprintf(stderr, "    %s: %s\n", pairs[pi][0], cd_last_error(ref));
            cd_mesh_destroy(model), cd_mesh_destroy(cagem), cd_mesh_destroy(defm);
            continue;
        }
        int32_t nmv = cd_mesh_vertex_count(model), ncv = cd_mesh_vertex_count(cagem);
        CHECK(cd_mesh_vertex_count(defm) == ncv);
        CHECK(cd_mesh_triangle_count(defm) == cd_mesh_triangle_count(cagem));
        cd_cage *cage = NULL;
        cd_cage_report rep = {.struct_size = sizeof rep};
        st = cd_cage_create(ref, cd_mesh_vertices(cagem), ncv, cd_mesh_triangles(cagem), cd_mesh_triangle_count(cagem),
                            &cage, &rep);
        CHECK(st == CD_OK);
        if (st != CD_OK) {
            fprintf(stderr, "    %s cage: %s\n", pairs[pi][0], cd_last_error(ref));
            cd_mesh_destroy(model), cd_mesh_destroy(cagem), cd_mesh_destroy(defm);
            continue;
        }
        /* subsample of up to 3000 model vertices */
        int n = nmv < 3000 ? nmv : 3000;
        double *pts = xmalloc(sizeof(double) * 3 * (size_t)n);
        const double *mv = cd_mesh_vertices(model);
        double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (int32_t i = 0; i < nmv; i++)
            for (int k = 0; k < 3; k++) lo[k] = fmin(lo[k], mv[3 * i + k]), hi[k] = fmax(hi[k], mv[3 * i + k]);
        double ext[3] = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]}, mdiag = norm3(ext);
        for (int i = 0; i < n; i++) memcpy(pts + 3 * i, mv + 3 * (int64_t)((double)i * nmv / n), 3 * sizeof(double));
        int64_t outside = -1;
        CHECK(cd_cage_winding(ref, cage, pts, n, NULL, &outside) == CD_OK);
        CHECK(outside == 0);
        cd_context *clf = backend_context(B_CLF);
        cd_binding *bd = NULL, *bf = NULL;
        CHECK(cd_bind(ref, cage, pts, n, &bd) == CD_OK);
        if (clf) CHECK(cd_bind(clf, cage, pts, n, &bf) == CD_OK);
        const double *cv = cd_cage_vertices(cage);
        double *row = xmalloc(sizeof(double) * (size_t)ncv), *rowf = xmalloc(sizeof(double) * (size_t)ncv);
        double rep_d = 0, rep_f = 0, wdiff = 0, qdiff = 0;
        for (int i = 0; bd && i < n; i++) {
            CHECK(cd_binding_weights(NULL, bd, i, row, (size_t)ncv) == CD_OK);
            double s[3] = {0, 0, 0};
            for (int32_t j = 0; j < ncv; j++)
                for (int k = 0; k < 3; k++) s[k] += row[j] * cv[3 * j + k];
            double r[3];
            sub3(s, pts + 3 * i, r);
            rep_d = fmax(rep_d, norm3(r) / mdiag);
            if (bf) {
                CHECK(cd_binding_weights(NULL, bf, i, rowf, (size_t)ncv) == CD_OK);
                for (int k = 0; k < 3; k++) s[k] = 0;
                for (int32_t j = 0; j < ncv; j++)
                    for (int k = 0; k < 3; k++) s[k] += rowf[j] * cv[3 * j + k];
                sub3(s, pts + 3 * i, r);
                rep_f = fmax(rep_f, norm3(r) / mdiag);
                wdiff = fmax(wdiff, row_diff(row, rowf, ncv));
            }
            if (i % 150 == 0) { /* a few against the quad evaluation */
                double *wq = xmalloc(sizeof(double) * (size_t)ncv);
                CHECK(mvcq_weights(cv, ncv, cd_cage_triangles(cage), cd_cage_triangle_count(cage), pts + 3 * i, 0, wq,
                                   NULL, NULL, NULL) >= 0);
                qdiff = fmax(qdiff, row_diff(row, wq, ncv));
                free(wq);
            }
        }
        CHECK(rep_d <= 1e-12);
        CHECK(qdiff <= 1e-12);
        if (bf) CHECK(rep_f <= 1e-5);
        /* both agree on the published deformed pose */
        double *od = xmalloc(sizeof(double) * 3 * (size_t)n), *of = xmalloc(sizeof(double) * 3 * (size_t)n);
        double ddiff = 0, moved = 0;
        if (bd) CHECK(cd_evaluate(ref, bd, cd_mesh_vertices(defm), CAGE_LEN(bd), od, 3 * (size_t)n) == CD_OK);
        if (bd && bf) {
            CHECK(cd_evaluate(clf, bf, cd_mesh_vertices(defm), CAGE_LEN(bf), of, 3 * (size_t)n) == CD_OK);
            for (int i = 0; i < n; i++) {
                double r[3];
                sub3(od + 3 * i, of + 3 * i, r);
                ddiff = fmax(ddiff, norm3(r) / mdiag);
                sub3(od + 3 * i, pts + 3 * i, r);
                moved = fmax(moved, norm3(r) / mdiag);
            }
            CHECK(ddiff <= 1e-5);
        }
        fprintf(stderr,
                "    %s (%d of %d vertices, cage %d/%d): reproduction double %.2g float %.2g; |w_f - w_d| %.2g; "
                "vs quad %.2g; deformed pose: float vs double %.2g of the diagonal (points moved up to %.2g)\n",
                pairs[pi][0], n, nmv, ncv, (int)cd_cage_triangle_count(cage), rep_d, rep_f, wdiff, qdiff, ddiff, moved);
        done++;
        free(od), free(of), free(row), free(rowf), free(pts);
        cd_binding_destroy(bd);
        cd_binding_destroy(bf);
        cd_cage_destroy(cage);
        cd_mesh_destroy(model), cd_mesh_destroy(cagem), cd_mesh_destroy(defm);
    }
    if (!done) test_skip("no published deformed cage pairs found in the shared data");
}

/* ------------------------------------------------------------------ */

void register_mvc_tests(void)
{
    test_register("mvc/independent/self_check", test_independent_self);
    test_register("mvc/ref_double/linear_precision_partition_of_unity", test_linear_ref);
    test_register("mvc/cl_float/linear_precision_partition_of_unity", test_linear_clf);
    test_register("mvc/cl_double/linear_precision_partition_of_unity", test_linear_cld);
    test_register("mvc/ref_double/affine_invariance", test_affine_ref);
    test_register("mvc/cl_float/affine_invariance", test_affine_clf);
    test_register("mvc/cl_double/affine_invariance", test_affine_cld);
    test_register("mvc/ref_double/translation_invariance", test_translation_ref);
    test_register("mvc/cl_float/translation_invariance", test_translation_clf);
    test_register("mvc/cl_double/translation_invariance", test_translation_cld);
    test_register("mvc/ref_double/independent_quad_agreement", test_indep_ref);
    test_register("mvc/cl_float/independent_quad_agreement", test_indep_clf);
    test_register("mvc/cl_double/independent_quad_agreement", test_indep_cld);
    test_register("mvc/ref_double/surface_is_piecewise_linear", test_surface_ref);
    test_register("mvc/cl_float/surface_is_piecewise_linear", test_surface_clf);
    test_register("mvc/cl_double/surface_is_piecewise_linear", test_surface_cld);
    test_register("mvc/ref_double/sliver_surface_points", test_sliver_surface_ref);
    test_register("mvc/cl_float/sliver_surface_points", test_sliver_surface_clf);
    test_register("mvc/cl_double/sliver_surface_points", test_sliver_surface_cld);
    test_register("mvc/cl_float_vs_ref_double", test_float_vs_double);
    test_register("mvc/ref_double/continuity", test_continuity_ref);
    test_register("mvc/cl_float/continuity", test_continuity_clf);
    test_register("mvc/cl_double/continuity", test_continuity_cld);
    test_register("mvc/ref_double/winding", test_winding_ref);
    test_register("mvc/cl_float/winding", test_winding_cl);
    test_register("mvc/shared_data_pairs", test_shared_pairs);
}
