/* Tests of the cage solver (src/cage_solver.c, src/cage_laplacian.c).
 * Cages are built here and filled into struct cd_cage directly, so these
 * tests do not depend on cd_cage_create. */
#include "test.h"
#include "solver/solver_internal.h"
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ------------------------------------------------------------------ */
/* Cages                                                                */

static cd_cage *cage_new(const double *v, int nv, const int32_t *t, int nt)
{
    cd_cage *c = calloc(1, sizeof *c);
    c->vertex_count = nv;
    c->triangle_count = nt;
    c->vertices = malloc(sizeof(double) * 3 * (size_t)(nv ? nv : 1));
    c->triangles = malloc(sizeof(int32_t) * 3 * (size_t)(nt ? nt : 1));
    if (nv) memcpy(c->vertices, v, sizeof(double) * 3 * (size_t)nv);
    if (nt) memcpy(c->triangles, t, sizeof(int32_t) * 3 * (size_t)nt);
    double lo[3], hi[3];
    for (int k = 0; k < 3; k++) lo[k] = hi[k] = nv ? v[k] : 0;
    for (int i = 0; i < nv; i++)
        for (int k = 0; k < 3; k++) {
            if (v[3 * i + k] < lo[k]) lo[k] = v[3 * i + k];
            if (v[3 * i + k] > hi[k]) hi[k] = v[3 * i + k];
        }
    c->diagonal = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                       (hi[2] - lo[2]) * (hi[2] - lo[2]));
    double vol = 0;
    for (int f = 0; f < nt; f++) {
        const double *a = v + 3 * t[3 * f], *b = v + 3 * t[3 * f + 1], *d = v + 3 * t[3 * f + 2];
        vol += (a[0] * (b[1] * d[2] - b[2] * d[1]) - a[1] * (b[0] * d[2] - b[2] * d[0]) +
                a[2] * (b[0] * d[1] - b[1] * d[0])) /
               6.0;
    }
    if (vol < 0) { /* make it outward */
        for (int f = 0; f < nt; f++) {
            int32_t x = c->triangles[3 * f + 1];
            c->triangles[3 * f + 1] = c->triangles[3 * f + 2];
            c->triangles[3 * f + 2] = x;
        }
        vol = -vol;
    }
    c->volume = vol;
    return c;
}

static void cage_free(cd_cage *c)
{
    if (!c) return;
    free(c->vertices);
    free(c->triangles);
    free(c);
}

/* 1 if every directed edge appears once and its reverse once (closed,
 * edge-manifold, consistently oriented). */
static int closed_oriented(const cd_cage *c)
{
    int nt = c->triangle_count;
    for (int f = 0; f < nt; f++)
        for (int k = 0; k < 3; k++) {
            int a = c->triangles[3 * f + k], b = c->triangles[3 * f + (k + 1) % 3];
            int same = 0, rev = 0;
            for (int g = 0; g < nt; g++)
                for (int q = 0; q < 3; q++) {
                    int x = c->triangles[3 * g + q], y = c->triangles[3 * g + (q + 1) % 3];
                    same += x == a && y == b;
                    rev += x == b && y == a;
                }
            if (same != 1 || rev != 1) return 0;
        }
    return 1;
}

static cd_cage *make_icosahedron(void)
{
    const double p = (1.0 + sqrt(5.0)) / 2.0;
    double v[12 * 3] = {-1, p,  0,  1, p, 0,  -1, -p, 0,  1, -p, 0, 0,  -1, p,  0,  1, p,
                        0,  -1, -p, 0, 1, -p, p,  0,  -1, p, 0,  1, -p, 0,  -1, -p, 0, 1};
    static const int32_t t[20 * 3] = {0, 11, 5,  0, 5,  1, 0, 1, 7, 0, 7,  10, 0, 10, 11, 1, 5, 9, 5, 11,
                                      4, 11, 10, 2, 10, 7, 6, 7, 1, 8, 3,  9,  4, 3,  4,  2, 3, 2, 6, 3,
                                      6, 8,  3,  8, 9,  4, 9, 5, 2, 4, 11, 6,  2, 10, 8,  6, 7, 9, 8, 1};
    for (int i = 0; i < 12; i++) {
        double r = sqrt(v[3 * i] * v[3 * i] + v[3 * i + 1] * v[3 * i + 1] + v[3 * i + 2] * v[3 * i + 2]);
        for (int k = 0; k < 3; k++) v[3 * i + k] /= r;
    }
    return cage_new(v, 12, t, 20);
}

/* 1-to-4 midpoint subdivision; project != 0 puts new points on the unit sphere. */
static cd_cage *subdivide(const cd_cage *c, int project)
{
    int nv = c->vertex_count, nt = c->triangle_count, ne = 3 * nt / 2;
    double *v = malloc(sizeof(double) * 3 * (size_t)(nv + ne));
    int32_t *t = malloc(sizeof(int32_t) * 12 * (size_t)nt);
    int *head = malloc(sizeof(int) * (size_t)nv), *next = malloc(sizeof(int) * 3 * (size_t)nt);
    int *other = malloc(sizeof(int) * 3 * (size_t)nt), *mid = malloc(sizeof(int) * 3 * (size_t)nt);
    int edges = 0, count = nv;
    memcpy(v, c->vertices, sizeof(double) * 3 * (size_t)nv);
    for (int i = 0; i < nv; i++) head[i] = -1;
    for (int f = 0; f < nt; f++) {
        int m[3];
        for (int k = 0; k < 3; k++) {
            int a = c->triangles[3 * f + k], b = c->triangles[3 * f + (k + 1) % 3];
            int lo = a < b ? a : b, hi = a < b ? b : a, e;
            for (e = head[lo]; e >= 0 && other[e] != hi; e = next[e]) {}
            if (e < 0) {
                e = edges++;
                other[e] = hi;
                next[e] = head[lo];
                head[lo] = e;
                mid[e] = count;
                double *p = v + 3 * count;
                for (int q = 0; q < 3; q++) p[q] = 0.5 * (v[3 * a + q] + v[3 * b + q]);
                if (project) {
                    double r = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
                    for (int q = 0; q < 3; q++) p[q] /= r;
                }
                count++;
            }
            m[k] = mid[e];
        }
        int a = c->triangles[3 * f], b = c->triangles[3 * f + 1], d = c->triangles[3 * f + 2];
        int32_t quad[12] = {a, m[0], m[2], m[0], b, m[1], m[2], m[1], d, m[0], m[1], m[2]};
        memcpy(t + 12 * f, quad, sizeof quad);
    }
    cd_cage *out = cage_new(v, count, t, 4 * nt);
    free(v);
    free(t);
    free(head);
    free(next);
    free(other);
    free(mid);
    return out;
}

static cd_cage *make_icosphere(int levels)
{
    cd_cage *c = make_icosahedron();
    for (int l = 0; l < levels; l++) {
        cd_cage *d = subdivide(c, 1);
        cage_free(c);
        c = d;
    }
    return c;
}

/* Box [0,sx]x[0,sy]x[0,sz] with an m x m grid (two triangles a cell) per face. */
static cd_cage *make_box(int m, double sx, double sy, double sz)
{
    int g = m + 1;
    int *id = malloc(sizeof(int) * (size_t)(g * g * g));
    for (int i = 0; i < g * g * g; i++) id[i] = -1;
    double *v = malloc(sizeof(double) * 3 * (size_t)(g * g * g));
    int32_t *t = malloc(sizeof(int32_t) * 3 * (size_t)(12 * m * m));
    int nv = 0, nt = 0;
    /* origin, axis a, axis b with a x b outward */
    static const int faces[6][9] = {{0, 0, 0, 0, 1, 0, 1, 0, 0}, {0, 0, 1, 1, 0, 0, 0, 1, 0},
                                    {0, 0, 0, 1, 0, 0, 0, 0, 1}, {0, 1, 0, 0, 0, 1, 1, 0, 0},
                                    {0, 0, 0, 0, 0, 1, 0, 1, 0}, {1, 0, 0, 0, 1, 0, 0, 0, 1}};
    for (int f = 0; f < 6; f++) {
        int idx[2][2];
        for (int i = 0; i < m; i++)
            for (int j = 0; j < m; j++) {
                for (int di = 0; di < 2; di++)
                    for (int dj = 0; dj < 2; dj++) {
                        int p[3];
                        for (int q = 0; q < 3; q++)
                            p[q] = faces[f][q] * m + (i + di) * faces[f][3 + q] + (j + dj) * faces[f][6 + q];
                        int key = (p[0] * g + p[1]) * g + p[2];
                        if (id[key] < 0) {
                            id[key] = nv;
                            v[3 * nv] = sx * p[0] / m;
                            v[3 * nv + 1] = sy * p[1] / m;
                            v[3 * nv + 2] = sz * p[2] / m;
                            nv++;
                        }
                        idx[di][dj] = id[key];
                    }
                int32_t tri[6] = {idx[0][0], idx[1][0], idx[1][1], idx[0][0], idx[1][1], idx[0][1]};
                memcpy(t + 3 * nt, tri, sizeof tri);
                nt += 2;
            }
    }
    cd_cage *c = cage_new(v, nv, t, nt);
    free(id);
    free(v);
    free(t);
    return c;
}

/* Closed cylinder: seg segments, rings rings (>= 2), cap centres. */
static cd_cage *make_cylinder(int seg, int rings, double r, double h)
{
    int nv = seg * rings + 2, nt = 2 * seg * rings;
    double *v = malloc(sizeof(double) * 3 * (size_t)nv);
    int32_t *t = malloc(sizeof(int32_t) * 3 * (size_t)nt);
    for (int i = 0; i < rings; i++)
        for (int j = 0; j < seg; j++) {
            double a = 2 * M_PI * j / seg;
            v[3 * (i * seg + j)] = r * cos(a);
            v[3 * (i * seg + j) + 1] = r * sin(a);
            v[3 * (i * seg + j) + 2] = h * i / (rings - 1);
        }
    int bottom = seg * rings, top = bottom + 1, q = 0;
    v[3 * bottom] = v[3 * bottom + 1] = v[3 * bottom + 2] = 0;
    v[3 * top] = v[3 * top + 1] = 0;
    v[3 * top + 2] = h;
    for (int i = 0; i + 1 < rings; i++)
        for (int j = 0; j < seg; j++) {
            int a = i * seg + j, b = i * seg + (j + 1) % seg, c = (i + 1) * seg + (j + 1) % seg, d = (i + 1) * seg + j;
            int32_t tri[6] = {a, b, c, a, c, d};
            memcpy(t + 3 * q, tri, sizeof tri);
            q += 2;
        }
    for (int j = 0; j < seg; j++) {
        int32_t tri[6] = {bottom, (j + 1) % seg, j, top, (rings - 1) * seg + j, (rings - 1) * seg + (j + 1) % seg};
        memcpy(t + 3 * q, tri, sizeof tri);
        q += 2;
    }
    cd_cage *c = cage_new(v, nv, t, nt);
    free(v);
    free(t);
    return c;
}

/* ------------------------------------------------------------------ */
/* Helpers                                                              */

static uint64_t rng_state = 88172645463325252ull;
static double rnd(void) /* uniform in [-1, 1) */
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (double)(rng_state >> 11) / 4503599627370496.0 - 1.0;
}

static void axis_angle(const double axis[3], double angle, double R[9])
{
    double l = sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    double x = axis[0] / l, y = axis[1] / l, z = axis[2] / l, c = cos(angle), s = sin(angle), C = 1 - c;
    double M[9] = {c + x * x * C,     x * y * C - z * s, x * z * C + y * s, y * x * C + z * s, c + y * y * C,
                   y * z * C - x * s, z * x * C - y * s, z * y * C + x * s, c + z * z * C};
    memcpy(R, M, sizeof M);
}

static void apply(const double R[9], const double t[3], const double *p, double *q)
{
    for (int r = 0; r < 3; r++) q[r] = R[3 * r] * p[0] + R[3 * r + 1] * p[1] + R[3 * r + 2] * p[2] + t[r];
}

static double max_diff(const double *a, const double *b, size_t count)
{
    double m = 0;
    for (size_t k = 0; k < count; k++) {
        double d = fabs(a[k] - b[k]);
        if (!(d <= m)) m = d; /* NaN propagates as NaN */
    }
    return m;
}

static int all_finite(const double *a, size_t count)
{
    for (size_t k = 0; k < count; k++)
        if (!isfinite(a[k])) return 0;
    return 1;
}

/* Evenly spread handles: vertex indices i * n / h, made unique. */
static void pick_handles(int n, int h, int32_t *handles)
{
    for (int k = 0; k < h; k++) handles[k] = (int32_t)((long)k * n / h);
}

static void rest_targets(const cd_cage *c, const int32_t *handles, int h, double *targets)
{
    for (int k = 0; k < h; k++)
        for (int q = 0; q < 3; q++) targets[3 * k + q] = c->vertices[3 * handles[k] + q];
}

static void random_targets(const cd_cage *c, const int32_t *handles, int h, double amp, double *targets)
{
    rest_targets(c, handles, h, targets);
    for (int k = 0; k < 3 * h; k++) targets[k] += amp * rnd();
}

static cd_context *new_context(void)
{
    cd_context *ctx = NULL;
    cd_status st = cd_context_create(NULL, &ctx, NULL, 0);
    CHECK(st == CD_OK && ctx);
    return ctx;
}

static cd_solver_options options(cd_method method, cd_laplacian lap, int exact, double weight)
{
    cd_solver_options o;
    cd_solver_options_init(&o);
    o.method = method;
    o.laplacian = lap;
    o.exact = exact;
    o.weight = weight;
    return o;
}

/* Solves once; returns a malloc'd n x 3 result or NULL (after CHECK failed). */
static double *solve_once(const cd_cage *c, const int32_t *handles, int h, const double *targets,
                          const cd_solver_options *o)
{
    cd_context *ctx = new_context();
    cd_solver *s = NULL;
    double *out = malloc(sizeof(double) * 3 * (size_t)c->vertex_count);
    cd_status st = cd_solver_create(ctx, c, handles, h, o, &s);
    if (st != CD_OK) fprintf(stderr, "    create: %s\n", cd_last_error(ctx));
    CHECK(st == CD_OK);
    if (st == CD_OK) {
        st = cd_solver_solve(ctx, s, targets, TARGETS_LEN(s), out, 3 * (size_t)c->vertex_count);
        if (st != CD_OK) fprintf(stderr, "    solve: %s\n", cd_last_error(ctx));
        CHECK(st == CD_OK);
    }
    cd_solver_destroy(s);
    cd_context_destroy(ctx);
    if (st != CD_OK) {
        free(out);
        return NULL;
    }
    return out;
}

/* ------------------------------------------------------------------ */
/* Dense reference                                                      */

/* Dense n x n normalised Laplacian, written independently of the library:
 * uniform 1/|N(i)|, or the plain cotangent formula (no guards). */
static double *dense_laplacian(const cd_cage *c, int cotan)
{
    int n = c->vertex_count;
    double *L = calloc((size_t)n * n, sizeof *L);
    double *W = calloc((size_t)n * n, sizeof *W);
    for (int f = 0; f < c->triangle_count; f++)
        for (int k = 0; k < 3; k++) {
            int a = c->triangles[3 * f + k], b = c->triangles[3 * f + (k + 1) % 3],
                d = c->triangles[3 * f + (k + 2) % 3];
            double w = 1.0;
            if (cotan) {
                const double *pa = c->vertices + 3 * a, *pb = c->vertices + 3 * b, *pd = c->vertices + 3 * d;
                double u[3] = {pa[0] - pd[0], pa[1] - pd[1], pa[2] - pd[2]};
                double v[3] = {pb[0] - pd[0], pb[1] - pd[1], pb[2] - pd[2]};
                double x = u[1] * v[2] - u[2] * v[1], y = u[2] * v[0] - u[0] * v[2], z = u[0] * v[1] - u[1] * v[0];
                w = 0.5 * (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]) / sqrt(x * x + y * y + z * z);
                W[(size_t)a * n + b] += w;
                W[(size_t)b * n + a] += w;
            } else {
                W[(size_t)a * n + b] = 1;
                W[(size_t)b * n + a] = 1;
            }
        }
    for (int i = 0; i < n; i++) {
        double s = 0;
        for (int j = 0; j < n; j++) s += W[(size_t)i * n + j];
        L[(size_t)i * n + i] = 1.0;
        for (int j = 0; j < n; j++)
            if (W[(size_t)i * n + j] != 0) L[(size_t)i * n + j] -= W[(size_t)i * n + j] / s;
    }
    free(W);
    return L;
}

/* Least squares min |M x - b| (rows x cols, row-major, 3 right-hand sides,
 * rows x 3) by Householder QR.  M and b are overwritten. */
static void dense_lstsq(int rows, int cols, double *M, double *b, double *x)
{
    for (int k = 0; k < cols; k++) {
        double norm = 0;
        for (int i = k; i < rows; i++) norm += M[(size_t)i * cols + k] * M[(size_t)i * cols + k];
        norm = sqrt(norm);
        double alpha = M[(size_t)k * cols + k] > 0 ? -norm : norm;
        double *v = malloc(sizeof(double) * (size_t)rows);
        for (int i = 0; i < rows; i++) v[i] = i < k ? 0 : M[(size_t)i * cols + k];
        v[k] -= alpha;
        double vv = 0;
        for (int i = k; i < rows; i++) vv += v[i] * v[i];
        if (vv > 0) {
            for (int j = k; j < cols; j++) {
                double d = 0;
                for (int i = k; i < rows; i++) d += v[i] * M[(size_t)i * cols + j];
                d = 2 * d / vv;
                for (int i = k; i < rows; i++) M[(size_t)i * cols + j] -= d * v[i];
            }
            for (int q = 0; q < 3; q++) {
                double d = 0;
                for (int i = k; i < rows; i++) d += v[i] * b[(size_t)i * 3 + q];
                d = 2 * d / vv;
                for (int i = k; i < rows; i++) b[(size_t)i * 3 + q] -= d * v[i];
            }
        }
        free(v);
    }
    for (int q = 0; q < 3; q++)
        for (int k = cols - 1; k >= 0; k--) {
            double s = b[(size_t)k * 3 + q];
            for (int j = k + 1; j < cols; j++) s -= M[(size_t)k * cols + j] * x[(size_t)j * 3 + q];
            x[(size_t)k * 3 + q] = s / M[(size_t)k * cols + k];
        }
}

/* Penalty solution: min |L x - L P|^2 + w^2 sum |x_h - u|^2. */
static double *dense_penalty(const cd_cage *c, const double *L, const int32_t *handles, int h, double w,
                             const double *targets)
{
    int n = c->vertex_count, rows = n + h;
    double *M = calloc((size_t)rows * n, sizeof *M), *b = calloc((size_t)rows * 3, sizeof *b);
    double *x = calloc((size_t)n * 3, sizeof *x);
    memcpy(M, L, sizeof(double) * (size_t)n * n);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++)
            for (int q = 0; q < 3; q++) b[3 * i + q] += L[(size_t)i * n + j] * c->vertices[3 * j + q];
    for (int k = 0; k < h; k++) {
        M[(size_t)(n + k) * n + handles[k]] = w;
        for (int q = 0; q < 3; q++) b[3 * (n + k) + q] = w * targets[3 * k + q];
    }
    dense_lstsq(rows, n, M, b, x);
    free(M);
    free(b);
    return x;
}

/* Exact solution: min |L_F x_F + L_H u - L P|, x_H = u. */
static double *dense_exact(const cd_cage *c, const double *L, const int32_t *handles, int h, const double *targets)
{
    int n = c->vertex_count;
    int *hp = malloc(sizeof(int) * (size_t)n), *fidx = malloc(sizeof(int) * (size_t)n), nf = 0;
    for (int i = 0; i < n; i++) hp[i] = -1;
    for (int k = 0; k < h; k++) hp[handles[k]] = k;
    for (int i = 0; i < n; i++)
        if (hp[i] < 0) fidx[nf++] = i;
    double *M = calloc((size_t)n * (nf ? nf : 1), sizeof *M), *b = calloc((size_t)n * 3, sizeof *b);
    double *xf = calloc((size_t)(nf ? nf : 1) * 3, sizeof *xf), *x = calloc((size_t)n * 3, sizeof *x);
    for (int i = 0; i < n; i++) {
        for (int f = 0; f < nf; f++) M[(size_t)i * nf + f] = L[(size_t)i * n + fidx[f]];
        for (int j = 0; j < n; j++)
            for (int q = 0; q < 3; q++) {
                double pj = c->vertices[3 * j + q];
                b[3 * i + q] += L[(size_t)i * n + j] * pj;
                if (hp[j] >= 0) b[3 * i + q] -= L[(size_t)i * n + j] * targets[3 * hp[j] + q];
            }
    }
    dense_lstsq(n, nf, M, b, xf);
    for (int f = 0; f < nf; f++)
        for (int q = 0; q < 3; q++) x[3 * fidx[f] + q] = xf[3 * f + q];
    for (int k = 0; k < h; k++)
        for (int q = 0; q < 3; q++) x[3 * handles[k] + q] = targets[3 * k + q];
    free(hp);
    free(fidx);
    free(M);
    free(b);
    free(xf);
    return x;
}

/* ------------------------------------------------------------------ */
/* Tests                                                                */

static void test_options_default(void)
{
    cd_solver_options o;
    memset(&o, 0x5a, sizeof o);
    cd_solver_options_init(&o);
    CHECK(o.method == CD_METHOD_LAPLACIAN);
    CHECK(o.laplacian == CD_LAPLACIAN_UNIFORM);
    CHECK(o.weight == 1.0);
    CHECK(o.exact == 0);
    CHECK(o.arap_iterations == 10);
    CHECK(o.arap_tolerance == 1e-6);
    cd_solver_options_init(NULL); /* no crash */
}

static void test_generators(void)
{
    cd_cage *c[5] = {make_icosahedron(), make_icosphere(2), make_box(3, 1, 2, 3), make_cylinder(11, 4, 1, 2),
                     make_cylinder(11, 2, 1, 2)};
    int expect[5] = {20, 320, 108, 88, 44};
    for (int i = 0; i < 5; i++) {
        CHECK(c[i]->triangle_count == expect[i]);
        CHECK(c[i]->vertex_count == c[i]->triangle_count / 2 + 2);
        CHECK(closed_oriented(c[i]));
        CHECK(c[i]->volume > 0);
        cage_free(c[i]);
    }
    cd_cage *box = make_box(3, 1, 2, 3);
    CHECK_NEAR(box->volume, 6.0, 1e-12);
    cage_free(box);
}

static void test_rest(void)
{
    cd_cage *cages[3] = {make_icosphere(1), make_box(3, 1, 1.5, 2), make_cylinder(9, 4, 1, 3)};
    for (int ci = 0; ci < 3; ci++) {
        cd_cage *c = cages[ci];
        int n = c->vertex_count, h = 5;
        int32_t handles[5];
        double targets[15];
        pick_handles(n, h, handles);
        rest_targets(c, handles, h, targets);
        for (int m = 0; m < 2; m++)
            for (int lap = 0; lap < 2; lap++)
                for (int ex = 0; ex < 2; ex++) {
                    cd_solver_options o = options((cd_method)m, (cd_laplacian)lap, ex, 1.0);
                    double *x = solve_once(c, handles, h, targets, &o);
                    if (!x) continue;
                    double e = max_diff(x, c->vertices, 3 * (size_t)n);
                    if (!(e <= 1e-10))
                        fprintf(stderr, "    cage %d method %d lap %d exact %d: %g\n", ci, m, lap, ex, e);
                    CHECK(e <= 1e-10);
                    free(x);
                }
        cage_free(c);
    }
}

static void test_translation(void)
{
    cd_cage *c = make_box(4, 2, 1, 1);
    int n = c->vertex_count, h = 7;
    int32_t handles[7];
    double targets[21], t[3] = {0.3, -1.7, 2.25};
    pick_handles(n, h, handles);
    rest_targets(c, handles, h, targets);
    for (int k = 0; k < h; k++)
        for (int q = 0; q < 3; q++) targets[3 * k + q] += t[q];
    double *expect = malloc(sizeof(double) * 3 * (size_t)n);
    for (int i = 0; i < n; i++)
        for (int q = 0; q < 3; q++) expect[3 * i + q] = c->vertices[3 * i + q] + t[q];
    for (int m = 0; m < 2; m++)
        for (int lap = 0; lap < 2; lap++)
            for (int ex = 0; ex < 2; ex++) {
                cd_solver_options o = options((cd_method)m, (cd_laplacian)lap, ex, 1.0);
                double *x = solve_once(c, handles, h, targets, &o);
                if (!x) continue;
                double e = max_diff(x, expect, 3 * (size_t)n);
                if (!(e <= 1e-9)) fprintf(stderr, "    method %d lap %d exact %d: %g\n", m, lap, ex, e);
                CHECK(e <= 1e-9);
                free(x);
            }
    free(expect);
    cage_free(c);
}

static void test_dense_penalty(void)
{
    cd_cage *cages[3] = {make_icosphere(1), make_box(3, 1, 2, 1.5), make_cylinder(7, 3, 1, 2)};
    for (int ci = 0; ci < 3; ci++) {
        cd_cage *c = cages[ci];
        int n = c->vertex_count, h = 4;
        int32_t handles[4];
        double targets[12];
        pick_handles(n, h, handles);
        random_targets(c, handles, h, 0.4, targets);
        double *L = dense_laplacian(c, 0);
        double ws[3] = {1.0, 3.0, 0.25};
        for (int wi = 0; wi < 3; wi++) {
            cd_solver_options o = options(CD_METHOD_LAPLACIAN, CD_LAPLACIAN_UNIFORM, 0, ws[wi]);
            double *x = solve_once(c, handles, h, targets, &o);
            double *ref = dense_penalty(c, L, handles, h, ws[wi], targets);
            if (x) {
                double e = max_diff(x, ref, 3 * (size_t)n);
                if (!(e <= 1e-9)) fprintf(stderr, "    cage %d w %g: %g\n", ci, ws[wi], e);
                CHECK(e <= 1e-9);
                /* and it really moved */
                CHECK(max_diff(x, c->vertices, 3 * (size_t)n) > 1e-3);
            }
            free(x);
            free(ref);
        }
        free(L);
        cage_free(c);
    }
}

static void test_exact_dense(void)
{
    cd_cage *cages[2] = {make_icosphere(1), make_cylinder(8, 4, 1, 2.5)};
    for (int ci = 0; ci < 2; ci++) {
        cd_cage *c = cages[ci];
        int n = c->vertex_count, h = 6;
        int32_t handles[6];
        double targets[18];
        pick_handles(n, h, handles);
        random_targets(c, handles, h, 0.5, targets);
        for (int lap = 0; lap < 2; lap++) {
            double *L = dense_laplacian(c, lap);
            cd_solver_options o = options(CD_METHOD_LAPLACIAN, (cd_laplacian)lap, 1, 1.0);
            double *x = solve_once(c, handles, h, targets, &o);
            double *ref = dense_exact(c, L, handles, h, targets);
            if (x) {
                int exact = 1;
                for (int k = 0; k < h; k++)
                    for (int q = 0; q < 3; q++) exact &= x[3 * handles[k] + q] == targets[3 * k + q];
                CHECK(exact);
                double e = max_diff(x, ref, 3 * (size_t)n);
                if (!(e <= 1e-9)) fprintf(stderr, "    cage %d lap %d: %g\n", ci, lap, e);
                CHECK(e <= 1e-9);
            }
            free(x);
            free(ref);
            free(L);
        }
        cage_free(c);
    }
}

static void test_penalty_converges(void)
{
    cd_cage *c = make_icosphere(2);
    int n = c->vertex_count, h = 8;
    int32_t handles[8];
    double targets[24];
    pick_handles(n, h, handles);
    random_targets(c, handles, h, 0.3, targets);
    for (int lap = 0; lap < 2; lap++) {
        cd_solver_options o = options(CD_METHOD_LAPLACIAN, (cd_laplacian)lap, 1, 1.0);
        double *exact = solve_once(c, handles, h, targets, &o);
        double ws[4] = {1, 10, 100, 1000}, err[4] = {0};
        for (int wi = 0; wi < 4; wi++) {
            o = options(CD_METHOD_LAPLACIAN, (cd_laplacian)lap, 0, ws[wi]);
            double *x = solve_once(c, handles, h, targets, &o);
            err[wi] = x && exact ? max_diff(x, exact, 3 * (size_t)n) : NAN;
            free(x);
        }
        for (int wi = 1; wi < 4; wi++) CHECK(err[wi] < 0.5 * err[wi - 1]);
        CHECK(err[0] > 1e-3); /* the penalty form really differs at w = 1 */
        CHECK(err[3] < 1e-5);
        fprintf(stderr, "    lap %d: |penalty - exact| for w = 1, 10, 100, 1000: %.3g %.3g %.3g %.3g\n", lap, err[0],
                err[1], err[2], err[3]);
        free(exact);
    }
    cage_free(c);
}

static int count_obtuse(const cd_cage *c, double *min_angle_deg, double *max_angle_deg)
{
    int obtuse = 0;
    *min_angle_deg = 180;
    *max_angle_deg = 0;
    for (int f = 0; f < c->triangle_count; f++)
        for (int k = 0; k < 3; k++) {
            const double *a = c->vertices + 3 * c->triangles[3 * f + k],
                         *b = c->vertices + 3 * c->triangles[3 * f + (k + 1) % 3],
                         *d = c->vertices + 3 * c->triangles[3 * f + (k + 2) % 3];
            double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
            double cs = (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]) /
                        sqrt((u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]));
            double ang = acos(cs > 1 ? 1 : cs < -1 ? -1 : cs) * 180 / M_PI;
            if (ang > 90) obtuse++;
            if (ang < *min_angle_deg) *min_angle_deg = ang;
            if (ang > *max_angle_deg) *max_angle_deg = ang;
        }
    return obtuse;
}

static void test_cotan_obtuse(void)
{
    /* A flattened icosphere: obtuse triangles near the rim, thin ones. */
    cd_cage *c = make_icosphere(2);
    int n = c->vertex_count;
    for (int i = 0; i < n; i++) c->vertices[3 * i + 2] *= 0.08;
    double amin, amax;
    int obtuse = count_obtuse(c, &amin, &amax);
    CHECK(obtuse > 20);
    CHECK(amax > 150);
    CHECK(amin < 10);
    int h = 6;
    int32_t handles[6];
    double targets[18];
    pick_handles(n, h, handles);
    random_targets(c, handles, h, 0.2, targets);
    double *L = dense_laplacian(c, 1);
    CHECK(all_finite(L, (size_t)n * n));
    for (int ex = 0; ex < 2; ex++) {
        cd_solver_options o = options(CD_METHOD_LAPLACIAN, CD_LAPLACIAN_COTAN, ex, 1.0);
        double *x = solve_once(c, handles, h, targets, &o);
        double *ref = ex ? dense_exact(c, L, handles, h, targets) : dense_penalty(c, L, handles, h, 1.0, targets);
        if (x) {
            CHECK(all_finite(x, 3 * (size_t)n));
            double e = max_diff(x, ref, 3 * (size_t)n);
            if (!(e <= 1e-9)) fprintf(stderr, "    exact %d: %g\n", ex, e);
            CHECK(e <= 1e-9);
        }
        free(x);
        free(ref);
    }
    free(L);
    cage_free(c);
}

static void test_cotan_degenerate(void)
{
    /* Squashed until the rim angles are within ~1e-5 degrees of 180: the
     * plain cotangents reach ~1e7 and the guard clamps them.  The solution
     * must stay finite and solve its normal equations. */
    cd_cage *c = make_icosphere(2);
    int n = c->vertex_count;
    for (int i = 0; i < n; i++) c->vertices[3 * i + 2] *= 1e-7;
    int h = 6;
    int32_t handles[6];
    double targets[18];
    pick_handles(n, h, handles);
    random_targets(c, handles, h, 0.2, targets);
    cd_context *ctx = new_context();
    cd_adjacency adj;
    CHECK(cd_adjacency_build(ctx, n, c->triangles, c->triangle_count, &adj) == CD_OK);
    double *w = malloc(sizeof(double) * (size_t)adj.start[n]);
    int fallback = -1;
    CHECK(cd_laplacian_weights(ctx, &adj, c->vertices, c->triangles, c->triangle_count, CD_LAPLACIAN_COTAN, w,
                               &fallback) == CD_OK);
    CHECK(all_finite(w, (size_t)adj.start[n]));
    int bounded = 1;
    for (int i = 0; i < n; i++) {
        double s = 0;
        for (int k = adj.start[i]; k < adj.start[i + 1]; k++) {
            s += w[k];
            bounded &= fabs(w[k]) < 1e4;
        }
        CHECK_NEAR(s, 1.0, 1e-12);
    }
    CHECK(bounded);
    fprintf(stderr, "    rows falling back to uniform: %d of %d\n", fallback, n);
    /* Dense L from the library's weights, then the normal-equation residual. */
    double *L = calloc((size_t)n * n, sizeof *L);
    for (int i = 0; i < n; i++) {
        L[(size_t)i * n + i] = 1;
        for (int k = adj.start[i]; k < adj.start[i + 1]; k++) L[(size_t)i * n + adj.nbr[k]] = -w[k];
    }
    for (int ex = 0; ex < 2; ex++) {
        cd_solver_options o = options(CD_METHOD_LAPLACIAN, CD_LAPLACIAN_COTAN, ex, 1.0);
        double *x = solve_once(c, handles, h, targets, &o);
        if (!x) continue;
        CHECK(all_finite(x, 3 * (size_t)n));
        if (!ex) {
            /* residual of (L^T L + C^T C) x = L^T L P + C^T u, relative */
            double rmax = 0, bmax = 0;
            double *Lx = calloc((size_t)n * 3, sizeof *Lx), *LP = calloc((size_t)n * 3, sizeof *LP);
            for (int i = 0; i < n; i++)
                for (int j = 0; j < n; j++)
                    for (int q = 0; q < 3; q++) {
                        Lx[3 * i + q] += L[(size_t)i * n + j] * x[3 * j + q];
                        LP[3 * i + q] += L[(size_t)i * n + j] * c->vertices[3 * j + q];
                    }
            for (int j = 0; j < n; j++)
                for (int q = 0; q < 3; q++) {
                    double r = 0, b = 0;
                    for (int i = 0; i < n; i++) {
                        r += L[(size_t)i * n + j] * (Lx[3 * i + q] - LP[3 * i + q]);
                        b += fabs(L[(size_t)i * n + j] * LP[3 * i + q]);
                    }
                    for (int k = 0; k < h; k++)
                        if (handles[k] == j) {
                            r += x[3 * j + q] - targets[3 * k + q];
                            b += fabs(targets[3 * k + q]);
                        }
                    if (fabs(r) > rmax) rmax = fabs(r);
                    if (b > bmax) bmax = b;
                }
            fprintf(stderr, "    normal-equation residual %.3g (scale %.3g)\n", rmax, bmax);
            CHECK(rmax <= 1e-8 * (bmax > 1 ? bmax : 1));
            free(Lx);
            free(LP);
        } else {
            int exact = 1;
            for (int k = 0; k < h; k++)
                for (int q = 0; q < 3; q++) exact &= x[3 * handles[k] + q] == targets[3 * k + q];
            CHECK(exact);
        }
        free(x);
    }
    free(L);
    free(w);
    cd_adjacency_free(&adj);
    cd_context_destroy(ctx);
    cage_free(c);
}

static void test_guarded_cot(void)
{
    double a[3] = {0, 0, 0}, b[3] = {1, 0, 0}, c[3] = {0, 1, 0}, mid[3] = {0.5, 1e-12, 0};
    CHECK_NEAR(cd_guarded_cot(b, c, a), 0.0, 1e-15); /* right angle */
    CHECK_NEAR(cd_guarded_cot(a, c, b), 1.0, 1e-15); /* 45 degrees */
    double big = cd_guarded_cot(a, b, mid);          /* ~180 degrees */
    CHECK(isfinite(big) && big <= -1000 && big >= -0.5 / CD_COT_FLOOR);
    double small = cd_guarded_cot(mid, b, a); /* ~0 degrees */
    CHECK(isfinite(small) && small >= 1000 && small <= 0.5 / CD_COT_FLOOR);
    CHECK(cd_guarded_cot(a, a, a) == 0.0);
    double nan3[3] = {NAN, 0, 0};
    CHECK(cd_guarded_cot(nan3, b, a) == 0.0);
}

/* R is a rotation (orthonormal, det +1) within tol. */
static int is_rotation(const double R[9], double tol)
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double d = 0;
            for (int k = 0; k < 3; k++) d += R[3 * k + i] * R[3 * k + j];
            if (fabs(d - (i == j)) > tol) return 0;
        }
    double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
                 R[2] * (R[3] * R[7] - R[4] * R[6]);
    return fabs(det - 1) <= tol;
}

static double trace_RS(const double R[9], const double S[9])
{
    double t = 0;
    for (int i = 0; i < 3; i++)
        for (int k = 0; k < 3; k++) t += R[3 * i + k] * S[3 * k + i];
    return t;
}

static void random_rotation(double R[9])
{
    double axis[3] = {rnd(), rnd(), rnd() + 0.01};
    axis_angle(axis, M_PI * rnd(), R);
}

static void test_rotation_fit(void)
{
    double R[9], Q[9];
    /* S = M Q^T with M symmetric positive definite gives R = Q. */
    for (int trial = 0; trial < 50; trial++) {
        random_rotation(Q);
        double G[9], M[9], S[9];
        for (int k = 0; k < 9; k++) G[k] = rnd();
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                M[3 * i + j] = (i == j) * 0.5;
                for (int k = 0; k < 3; k++) M[3 * i + j] += G[3 * k + i] * G[3 * k + j];
            }
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                S[3 * i + j] = 0;
                for (int k = 0; k < 3; k++) S[3 * i + j] += M[3 * i + k] * Q[3 * j + k];
            }
        cd_rotation_fit(S, R);
        CHECK(max_diff(R, Q, 9) < 1e-10);
    }
    /* Random, rank-2 (planar 1-ring), rank-1, reflected: a rotation that
     * beats random rotations on tr(R S). */
    for (int trial = 0; trial < 200; trial++) {
        double S[9];
        for (int k = 0; k < 9; k++) S[k] = rnd();
        int kind = trial % 4;
        if (kind == 1) /* planar: third row zero (edges e in the xy plane) */
            S[6] = S[7] = S[8] = 0;
        if (kind == 2) { /* rank 1 */
            double a[3] = {rnd(), rnd(), rnd()}, b[3] = {rnd(), rnd(), rnd()};
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++) S[3 * i + j] = a[i] * b[j];
        }
        if (kind == 3) { /* a mirror image: S = M F with det F = -1 */
            for (int i = 0; i < 3; i++) S[3 * i + 2] = -S[3 * i + 2];
        }
        cd_rotation_fit(S, R);
        CHECK(is_rotation(R, 1e-12));
        double best = trace_RS(R, S);
        int beaten = 0;
        for (int q = 0; q < 200; q++) {
            random_rotation(Q);
            if (trace_RS(Q, S) > best + 1e-12) beaten++;
        }
        CHECK(beaten == 0);
    }
    /* Planar with a mirrored target: e' = F e, F = diag(1, 1, -1) on e in
     * the xy plane is a rotation-free copy: R must be the identity. */
    {
        double S[9] = {2, 0.3, 0, 0.3, 1, 0, 0, 0, 0};
        cd_rotation_fit(S, R);
        double I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
        CHECK(max_diff(R, I, 9) < 1e-12);
    }
    /* Zero and non-finite S give the identity; tiny and huge scales work. */
    {
        double Z[9] = {0}, I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, S[9];
        cd_rotation_fit(Z, R);
        CHECK(max_diff(R, I, 9) == 0);
        Z[4] = NAN;
        cd_rotation_fit(Z, R);
        CHECK(max_diff(R, I, 9) == 0);
        random_rotation(Q);
        for (double scale = 1e-300; scale < 1e301; scale *= 1e100) {
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++) S[3 * i + j] = scale * Q[3 * j + i]; /* S = Q^T */
            cd_rotation_fit(S, R);
            CHECK(max_diff(R, Q, 9) < 1e-12);
        }
    }
}

static void test_arap_rigid(void)
{
    cd_cage *cages[2] = {make_icosphere(2), make_box(4, 1, 2, 1.5)};
    double axis[3] = {1, 2, -3}, R[9], t[3] = {0.5, -0.25, 1.5};
    axis_angle(axis, 70 * M_PI / 180, R);
    for (int ci = 0; ci < 2; ci++) {
        cd_cage *c = cages[ci];
        int n = c->vertex_count, h = 8;
        int32_t handles[8];
        double targets[24];
        pick_handles(n, h, handles);
        for (int k = 0; k < h; k++) apply(R, t, c->vertices + 3 * handles[k], targets + 3 * k);
        double *expect = malloc(sizeof(double) * 3 * (size_t)n);
        for (int i = 0; i < n; i++) apply(R, t, c->vertices + 3 * i, expect + 3 * i);
        for (int lap = 0; lap < 2; lap++)
            for (int ex = 0; ex < 2; ex++) {
                cd_solver_options o = options(CD_METHOD_ARAP, (cd_laplacian)lap, ex, 1.0);
                o.arap_iterations = 3000;
                o.arap_tolerance = 1e-13;
                cd_context *ctx = new_context();
                cd_solver *s = NULL;
                double *x = malloc(sizeof(double) * 3 * (size_t)n);
                CHECK(cd_solver_create(ctx, c, handles, h, &o, &s) == CD_OK);
                CHECK(cd_solver_solve(ctx, s, targets, TARGETS_LEN(s), x, 3 * (size_t)n) == CD_OK);
                double e = max_diff(x, expect, 3 * (size_t)n);
                int its = cd_solver_last_iterations(s);
                fprintf(stderr, "    cage %d lap %d exact %d: %d iterations, error %.3g\n", ci, lap, ex, its, e);
                CHECK(e <= 1e-6);
                CHECK(its > 1 && its < 3000);
                /* The Laplacian method is not rotation invariant: it fails this. */
                if (lap == 0 && ex == 1) {
                    cd_solver_options lo = options(CD_METHOD_LAPLACIAN, CD_LAPLACIAN_UNIFORM, 1, 1.0);
                    double *y = solve_once(c, handles, h, targets, &lo);
                    if (y) CHECK(max_diff(y, expect, 3 * (size_t)n) > 1e-2);
                    free(y);
                }
                free(x);
                cd_solver_destroy(s);
                cd_context_destroy(ctx);
            }
        free(expect);
        cage_free(c);
    }
}

static double volume_of(const cd_cage *c, const double *x)
{
    double vol = 0;
    for (int f = 0; f < c->triangle_count; f++) {
        const double *a = x + 3 * c->triangles[3 * f], *b = x + 3 * c->triangles[3 * f + 1],
                     *d = x + 3 * c->triangles[3 * f + 2];
        vol += (a[0] * (b[1] * d[2] - b[2] * d[1]) - a[1] * (b[0] * d[2] - b[2] * d[0]) +
                a[2] * (b[0] * d[1] - b[1] * d[0])) /
               6.0;
    }
    return vol;
}

/* Mean relative edge-length change and the ARAP energy (edge weights as
 * the solver's for `lap`, optimal rotations) of a deformed cage. */
static void distortion(const cd_cage *c, const double *x, cd_laplacian lap, double *edge_err, double *energy)
{
    int n = c->vertex_count;
    cd_adjacency adj;
    cd_adjacency_build(NULL, n, c->triangles, c->triangle_count, &adj);
    double *w = malloc(sizeof(double) * (size_t)adj.start[n]);
    cd_arap_weights(NULL, &adj, c->vertices, c->triangles, c->triangle_count, lap, w);
    double sum = 0, E = 0;
    int count = 0;
    for (int i = 0; i < n; i++) {
        double S[9] = {0}, R[9];
        for (int k = adj.start[i]; k < adj.start[i + 1]; k++) {
            int j = adj.nbr[k];
            double e[3], f[3];
            for (int q = 0; q < 3; q++) {
                e[q] = c->vertices[3 * i + q] - c->vertices[3 * j + q];
                f[q] = x[3 * i + q] - x[3 * j + q];
            }
            double le = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]),
                   lf = sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
            sum += fabs(lf - le) / le;
            count++;
            for (int r = 0; r < 3; r++)
                for (int q = 0; q < 3; q++) S[3 * r + q] += w[k] * e[r] * f[q];
        }
        cd_rotation_fit(S, R);
        for (int k = adj.start[i]; k < adj.start[i + 1]; k++) {
            int j = adj.nbr[k];
            double e[3], f[3], Re[3], zero[3] = {0, 0, 0};
            for (int q = 0; q < 3; q++) {
                e[q] = c->vertices[3 * i + q] - c->vertices[3 * j + q];
                f[q] = x[3 * i + q] - x[3 * j + q];
            }
            apply(R, zero, e, Re);
            for (int q = 0; q < 3; q++) E += 0.5 * w[k] * (f[q] - Re[q]) * (f[q] - Re[q]);
        }
    }
    *edge_err = sum / count;
    *energy = E;
    free(w);
    cd_adjacency_free(&adj);
}

static void twist_targets(const cd_cage *c, const int32_t *handles, int h, double height, double angle, double *targets)
{
    double axis[3] = {0, 0, 1}, R[9], zero[3] = {0, 0, 0};
    axis_angle(axis, angle, R);
    for (int k = 0; k < h; k++) {
        const double *p = c->vertices + 3 * handles[k];
        if (p[2] > 0.5 * height) apply(R, zero, p, targets + 3 * k);
        else memcpy(targets + 3 * k, p, 3 * sizeof(double));
    }
}

static void test_arap_less_distortion(void)
{
    /* A cylinder twisted by 120 degrees from 4 + 4 ring handles and the two
     * cap centres. */
    int seg = 12, rings = 7;
    double height = 3;
    cd_cage *c = make_cylinder(seg, rings, 0.6, height);
    int h = 0;
    int32_t handles[10];
    for (int j = 0; j < seg; j += 3) handles[h++] = j;
    for (int j = 0; j < seg; j += 3) handles[h++] = (rings - 1) * seg + j;
    handles[h++] = seg * rings;
    handles[h++] = seg * rings + 1;
    double targets[30];
    twist_targets(c, handles, h, height, 120 * M_PI / 180, targets);
    for (int lap = 0; lap < 2; lap++) {
        cd_solver_options lo = options(CD_METHOD_LAPLACIAN, (cd_laplacian)lap, 1, 1.0);
        cd_solver_options ao = options(CD_METHOD_ARAP, (cd_laplacian)lap, 1, 1.0);
        ao.arap_iterations = 50;
        double *xl = solve_once(c, handles, h, targets, &lo);
        double *xa = solve_once(c, handles, h, targets, &ao);
        if (xl && xa) {
            double el, ea, El, Ea;
            distortion(c, xl, (cd_laplacian)lap, &el, &El);
            distortion(c, xa, (cd_laplacian)lap, &ea, &Ea);
            double vl = volume_of(c, xl) / c->volume, va = volume_of(c, xa) / c->volume;
            fprintf(stderr,
                    "    lap %d: edge-length error Laplacian %.4f ARAP %.4f; ARAP energy %.4f vs %.4f; volume ratio "
                    "%.4f vs %.4f\n",
                    lap, el, ea, El, Ea, vl, va);
            /* ARAP: lower energy, edge lengths and volume kept better */
            CHECK(Ea < (lap ? 0.8 : 0.5) * El);
            CHECK(ea < (lap ? 0.9 : 0.6) * el);
            CHECK(fabs(1 - va) < 0.8 * fabs(1 - vl));
        }
        free(xl);
        free(xa);
    }
    cage_free(c);
}

static void test_arap_energy_decreases(void)
{
    cd_cage *c = make_cylinder(10, 6, 0.7, 2.5);
    int h = 0;
    int32_t handles[12];
    for (int j = 0; j < 10; j += 2) handles[h++] = j;
    for (int j = 0; j < 10; j += 2) handles[h++] = 5 * 10 + j;
    double targets[36];
    twist_targets(c, handles, h, 2.5, 100 * M_PI / 180, targets);
    for (int lap = 0; lap < 2; lap++)
        for (int ex = 0; ex < 2; ex++) {
            double prev = INFINITY, e0 = 0, elast = 0;
            int monotone = 1;
            for (int k = 0; k <= 12; k++) {
                cd_solver_options o = options(CD_METHOD_ARAP, (cd_laplacian)lap, ex, 2.0);
                o.arap_iterations = k;
                o.arap_tolerance = 0;
                double *x = solve_once(c, handles, h, targets, &o);
                if (!x) break;
                double el, E;
                distortion(c, x, (cd_laplacian)lap, &el, &E);
                if (!ex) /* the penalty term, as in the solver's energy */
                    for (int q = 0; q < h; q++)
                        for (int r = 0; r < 3; r++) {
                            double d = x[3 * handles[q] + r] - targets[3 * q + r];
                            E += o.weight * o.weight * d * d;
                        }
                if (k == 0) e0 = E;
                elast = E;
                if (E > prev * (1 + 1e-12) + 1e-14) monotone = 0;
                prev = E;
                free(x);
            }
            fprintf(stderr, "    lap %d exact %d: ARAP energy %.5f after 0 iterations, %.5f after 12\n", lap, ex, e0,
                    elast);
            CHECK(monotone);
            CHECK(elast < 0.7 * e0);
        }
    cage_free(c);
}

static void test_factor_counts(void)
{
    cd_cage *c = make_icosphere(2);
    int n = c->vertex_count, h = 8;
    int32_t handles[8], other[9];
    double targets[27];
    double *x = malloc(sizeof(double) * 3 * (size_t)n);
    pick_handles(n, h, handles);
    for (int m = 0; m < 2; m++)
        for (int ex = 0; ex < 2; ex++) {
            cd_context *ctx = new_context();
            cd_solver *s = NULL;
            cd_solver_options o = options((cd_method)m, CD_LAPLACIAN_COTAN, ex, 2.0);
            CHECK(cd_solver_create(ctx, c, handles, h, &o, &s) == CD_OK);
            CHECK(cd_solver_factorization_count(s) == 1);
            CHECK(cd_solver_analysis_count(s) == 1);
            int ok = 1;
            for (int frame = 0; frame < 100; frame++) {
                random_targets(c, handles, h, 0.3, targets);
                ok &= cd_solver_solve(ctx, s, targets, TARGETS_LEN(s), x, 3 * (size_t)n) == CD_OK;
                ok &= all_finite(x, 3 * (size_t)n);
                if (m == 1) ok &= cd_solver_last_iterations(s) >= 1 && cd_solver_last_iterations(s) <= 10;
                else ok &= cd_solver_last_iterations(s) == 0;
            }
            CHECK(ok);
            CHECK(cd_solver_factorization_count(s) == 1);
            CHECK(cd_solver_analysis_count(s) == 1);
            /* a new handle set: one more factorisation, no new analysis */
            for (int k = 0; k < 9; k++) other[k] = (int32_t)(3 + 17 * k);
            CHECK(cd_solver_set_handles(ctx, s, other, 9) == CD_OK);
            CHECK(cd_solver_factorization_count(s) == 2);
            CHECK(cd_solver_analysis_count(s) == 1);
            /* the same set in another order keeps the factorisation */
            int32_t rev[9];
            for (int k = 0; k < 9; k++) rev[k] = other[8 - k];
            CHECK(cd_solver_set_handles(ctx, s, rev, 9) == CD_OK);
            CHECK(cd_solver_factorization_count(s) == 2);
            /* back to the first set, then solves: still no analysis */
            CHECK(cd_solver_set_handles(ctx, s, handles, h) == CD_OK);
            random_targets(c, handles, h, 0.3, targets);
            CHECK(cd_solver_solve(ctx, s, targets, TARGETS_LEN(s), x, 3 * (size_t)n) == CD_OK);
            CHECK(cd_solver_factorization_count(s) == 3);
            CHECK(cd_solver_analysis_count(s) == 1);
            cd_solver_destroy(s);
            cd_context_destroy(ctx);
        }
    CHECK(cd_solver_factorization_count(NULL) == 0);
    CHECK(cd_solver_analysis_count(NULL) == 0);
    CHECK(cd_solver_last_iterations(NULL) == 0);
    free(x);
    cage_free(c);
}

static void test_set_handles(void)
{
    cd_cage *c = make_box(4, 1.5, 1, 2);
    int n = c->vertex_count;
    int32_t first[5], second[7];
    double t1[15], t2[21];
    pick_handles(n, 5, first);
    for (int k = 0; k < 7; k++) second[k] = (int32_t)(n - 1 - 11 * k);
    random_targets(c, first, 5, 0.3, t1);
    random_targets(c, second, 7, 0.3, t2);
    double *x = malloc(sizeof(double) * 3 * (size_t)n), *y = malloc(sizeof(double) * 3 * (size_t)n);
    for (int m = 0; m < 2; m++)
        for (int ex = 0; ex < 2; ex++) {
            cd_solver_options o = options((cd_method)m, CD_LAPLACIAN_UNIFORM, ex, 1.5);
            cd_context *ctx = new_context();
            cd_solver *s = NULL;
            CHECK(cd_solver_create(ctx, c, first, 5, &o, &s) == CD_OK);
            CHECK(cd_solver_set_handles(ctx, s, second, 7) == CD_OK);
            CHECK(cd_solver_solve(ctx, s, t2, TARGETS_LEN(s), x, 3 * (size_t)n) == CD_OK);
            double *fresh = solve_once(c, second, 7, t2, &o);
            if (fresh) CHECK(max_diff(x, fresh, 3 * (size_t)n) < 1e-11);
            free(fresh);
            /* a refused handle set leaves the solver as it was */
            int32_t bad[3] = {1, 2, 1};
            CHECK(cd_solver_set_handles(ctx, s, bad, 3) == CD_ERR_INPUT);
            CHECK(cd_solver_solve(ctx, s, t2, TARGETS_LEN(s), y, 3 * (size_t)n) == CD_OK);
            CHECK(max_diff(x, y, 3 * (size_t)n) == 0);
            CHECK(cd_solver_factorization_count(s) == 2);
            cd_solver_destroy(s);
            cd_context_destroy(ctx);
        }
    free(x);
    free(y);
    cage_free(c);
}

static int has_text(const cd_context *ctx, const char *a, const char *b)
{
    const char *msg = cd_last_error(ctx);
    int ok = msg && msg[0] && (!a || strstr(msg, a)) && (!b || strstr(msg, b));
    if (!ok) fprintf(stderr, "    message: \"%s\" (wanted \"%s\" \"%s\")\n", msg, a ? a : "", b ? b : "");
    return ok;
}

static void test_errors(void)
{
    cd_cage *c = make_icosahedron();
    int n = c->vertex_count;
    cd_context *ctx = new_context();
    cd_solver *s = (cd_solver *)&s; /* must be reset to NULL on failure */
    int32_t handles[3] = {0, 5, 9};
    cd_solver_options o;
    cd_solver_options_init(&o);

    CHECK(cd_solver_create(ctx, c, handles, 0, &o, &s) == CD_ERR_ARGUMENT);
    CHECK(s == NULL);
    CHECK(has_text(ctx, "at least one handle is needed", "singular"));
    CHECK(cd_solver_create(ctx, c, NULL, 3, &o, &s) == CD_ERR_ARGUMENT);
    CHECK(has_text(ctx, "handles", NULL));
    CHECK(cd_solver_create(ctx, NULL, handles, 3, &o, &s) == CD_ERR_ARGUMENT);
    CHECK(has_text(ctx, "cage", NULL));
    CHECK(cd_solver_create(ctx, c, handles, 3, &o, NULL) == CD_ERR_ARGUMENT);
    CHECK(has_text(ctx, "out", NULL));

    int32_t range[3] = {0, 12, 3};
    CHECK(cd_solver_create(ctx, c, range, 3, &o, &s) == CD_ERR_INPUT);
    CHECK(has_text(ctx, "handle 1 is vertex 12", "out of range"));
    range[1] = -1;
    CHECK(cd_solver_create(ctx, c, range, 3, &o, &s) == CD_ERR_INPUT);
    CHECK(has_text(ctx, "vertex -1", "out of range"));
    int32_t rep[4] = {4, 7, 2, 7};
    CHECK(cd_solver_create(ctx, c, rep, 4, &o, &s) == CD_ERR_INPUT);
    CHECK(has_text(ctx, "vertex 7 is repeated", "handles 1 and 3"));
    CHECK(s == NULL);

    double bad_w[4] = {0.0, -1.0, NAN, INFINITY};
    for (int k = 0; k < 4; k++) {
        cd_solver_options b = o;
        b.weight = bad_w[k];
        CHECK(cd_solver_create(ctx, c, handles, 3, &b, &s) == CD_ERR_ARGUMENT);
        CHECK(has_text(ctx, "weight", NULL));
    }
    {
        cd_solver_options b = o;
        b.weight = 1e200; /* its square overflows */
        CHECK(cd_solver_create(ctx, c, handles, 3, &b, &s) == CD_ERR_ARGUMENT);
        b = o;
        b.method = (cd_method)7;
        CHECK(cd_solver_create(ctx, c, handles, 3, &b, &s) == CD_ERR_ARGUMENT);
        CHECK(has_text(ctx, "method", NULL));
        b = o;
        b.laplacian = (cd_laplacian)-1;
        CHECK(cd_solver_create(ctx, c, handles, 3, &b, &s) == CD_ERR_ARGUMENT);
        CHECK(has_text(ctx, "Laplacian", NULL));
        b = o;
        b.arap_iterations = -1;
        CHECK(cd_solver_create(ctx, c, handles, 3, &b, &s) == CD_ERR_ARGUMENT);
        CHECK(has_text(ctx, "arap_iterations", NULL));
        b = o;
        b.arap_tolerance = NAN;
        CHECK(cd_solver_create(ctx, c, handles, 3, &b, &s) == CD_ERR_ARGUMENT);
        CHECK(has_text(ctx, "arap_tolerance", NULL));
        b = o;
        b.exact = 2;
        CHECK(cd_solver_create(ctx, c, handles, 3, &b, &s) == CD_ERR_ARGUMENT);
        CHECK(has_text(ctx, "exact", NULL));
    }

    /* Options NULL means defaults. */
    CHECK(cd_solver_create(ctx, c, handles, 3, NULL, &s) == CD_OK);
    double targets[9], *out = malloc(sizeof(double) * 3 * (size_t)n);
    rest_targets(c, handles, 3, targets);
    for (int k = 0; k < 3 * n; k++) out[k] = 42.0;
    CHECK(cd_solver_solve(ctx, s, targets, TARGETS_LEN(s), out, 3 * (size_t)n - 1) == CD_ERR_ARGUMENT);
    CHECK(has_text(ctx, "out_capacity", "too small"));
    CHECK(cd_solver_solve(ctx, s, NULL, TARGETS_LEN(s), out, 3 * (size_t)n) == CD_ERR_ARGUMENT);
    CHECK(cd_solver_solve(ctx, s, targets, TARGETS_LEN(s), NULL, 3 * (size_t)n) == CD_ERR_ARGUMENT);
    CHECK(cd_solver_solve(ctx, NULL, targets, TARGETS_LEN(NULL), out, 3 * (size_t)n) == CD_ERR_ARGUMENT);
    targets[4] = NAN;
    CHECK(cd_solver_solve(ctx, s, targets, TARGETS_LEN(s), out, 3 * (size_t)n) == CD_ERR_INPUT);
    CHECK(has_text(ctx, "handle 1 (vertex 5)", "not finite"));
    targets[4] = c->vertices[3 * 5 + 1];
    targets[8] = -INFINITY;
    CHECK(cd_solver_solve(ctx, s, targets, TARGETS_LEN(s), out, 3 * (size_t)n) == CD_ERR_INPUT);
    CHECK(has_text(ctx, "handle 2 (vertex 9)", "not finite"));
    int untouched = 1;
    for (int k = 0; k < 3 * n; k++) untouched &= out[k] == 42.0;
    CHECK(untouched);
    /* set_handles errors */
    CHECK(cd_solver_set_handles(ctx, s, handles, 0) == CD_ERR_ARGUMENT);
    CHECK(has_text(ctx, "at least one handle", NULL));
    CHECK(cd_solver_set_handles(ctx, s, range, 3) == CD_ERR_INPUT);
    CHECK(has_text(ctx, "out of range", NULL));
    CHECK(cd_solver_set_handles(ctx, s, rep, 4) == CD_ERR_INPUT);
    CHECK(has_text(ctx, "repeated", NULL));
    CHECK(cd_solver_set_handles(ctx, NULL, handles, 3) == CD_ERR_ARGUMENT);
    CHECK(cd_solver_set_handles(ctx, s, NULL, 3) == CD_ERR_ARGUMENT);
    /* still works with its old handles */
    targets[8] = c->vertices[3 * 9 + 2];
    CHECK(cd_solver_solve(ctx, s, targets, TARGETS_LEN(s), out, 3 * (size_t)n) == CD_OK);
    CHECK(max_diff(out, c->vertices, 3 * (size_t)n) < 1e-10);
    cd_solver_destroy(s);
    cd_solver_destroy(NULL);
    /* a NULL context is accepted (no message to record) */
    s = NULL;
    CHECK(cd_solver_create(NULL, c, handles, 0, &o, &s) == CD_ERR_ARGUMENT);
    free(out);
    cd_context_destroy(ctx);
    cage_free(c);
}

static void test_components(void)
{
    /* Two disjoint icosahedra in one cage, and an unused vertex. */
    cd_cage *a = make_icosahedron();
    double v[25 * 3];
    int32_t t[40 * 3];
    for (int i = 0; i < 12; i++)
        for (int q = 0; q < 3; q++) {
            v[3 * i + q] = a->vertices[3 * i + q];
            v[3 * (12 + i) + q] = a->vertices[3 * i + q] + (q == 0 ? 5.0 : 0.0);
        }
    v[72] = v[73] = v[74] = 9.0;
    for (int f = 0; f < 20; f++)
        for (int q = 0; q < 3; q++) {
            t[3 * f + q] = a->triangles[3 * f + q];
            t[3 * (20 + f) + q] = a->triangles[3 * f + q] + 12;
        }
    cd_cage *two = cage_new(v, 24, t, 40), *loose = cage_new(v, 25, t, 40);
    cd_context *ctx = new_context();
    cd_solver *s = NULL;
    int32_t one_side[3] = {0, 3, 7}, both[4] = {0, 3, 14, 20};
    for (int m = 0; m < 2; m++)
        for (int ex = 0; ex < 2; ex++) {
            cd_solver_options o = options((cd_method)m, CD_LAPLACIAN_UNIFORM, ex, 1.0);
            CHECK(cd_solver_create(ctx, two, one_side, 3, &o, &s) == CD_ERR_INPUT);
            CHECK(has_text(ctx, "2 separate parts", "vertex 12 has no handle"));
            CHECK(cd_solver_create(ctx, loose, both, 4, &o, &s) == CD_ERR_INPUT);
            CHECK(has_text(ctx, "vertex 24 is used by no triangle", NULL));
            CHECK(cd_solver_create(ctx, two, both, 4, &o, &s) == CD_OK);
            /* each part follows its own handles */
            double targets[12], shift[2] = {1.0, -2.0};
            double *out = malloc(sizeof(double) * 72);
            for (int k = 0; k < 4; k++)
                for (int q = 0; q < 3; q++) targets[3 * k + q] = v[3 * both[k] + q] + (q == 1 ? shift[k >= 2] : 0.0);
            CHECK(cd_solver_solve(ctx, s, targets, TARGETS_LEN(s), out, 72) == CD_OK);
            double e = 0;
            for (int i = 0; i < 24; i++)
                for (int q = 0; q < 3; q++) {
                    double d = fabs(out[3 * i + q] - v[3 * i + q] - (q == 1 ? shift[i >= 12] : 0.0));
                    if (d > e) e = d;
                }
            CHECK(e < 1e-9);
            CHECK(cd_solver_set_handles(ctx, s, one_side, 3) == CD_ERR_INPUT);
            cd_solver_destroy(s);
            s = NULL;
            /* the loose vertex as a handle is placed at its target */
            int32_t with_loose[5] = {0, 3, 14, 20, 24};
            CHECK(cd_solver_create(ctx, loose, with_loose, 5, &o, &s) == CD_OK);
            double t5[15], *out5 = malloc(sizeof(double) * 75);
            for (int k = 0; k < 5; k++)
                for (int q = 0; q < 3; q++) t5[3 * k + q] = v[3 * with_loose[k] + q];
            t5[14] += 1.0;
            CHECK(cd_solver_solve(ctx, s, t5, TARGETS_LEN(s), out5, 75) == CD_OK);
            CHECK_NEAR(out5[74], 10.0, 1e-9);
            CHECK(max_diff(out5, v, 72) < 1e-9);
            cd_solver_destroy(s);
            s = NULL;
            free(out);
            free(out5);
        }
    cd_context_destroy(ctx);
    cage_free(a);
    cage_free(two);
    cage_free(loose);
}

static void test_cholmod_failure(void)
{
    cd_context *ctx = new_context();
    cholmod_common cm;
    CHECK(cd_cholmod_start(&cm));
    /* [[1 2] [2 1]] is indefinite; upper triangle stored. */
    cholmod_sparse *A = cholmod_allocate_sparse(2, 2, 3, 1, 1, 1, CHOLMOD_REAL, &cm);
    int *Ap = A->p, *Ai = A->i;
    double *Ax = A->x;
    Ap[0] = 0, Ap[1] = 1, Ap[2] = 3;
    Ai[0] = 0, Ai[1] = 0, Ai[2] = 1;
    Ax[0] = 1, Ax[1] = 2, Ax[2] = 1;
    cholmod_factor *F = NULL;
    int analyses = 0, factorizations = 0;
    cd_status st = cd_cholmod_factor(ctx, &cm, A, &F, &analyses, &factorizations, "the test matrix", NULL, NULL);
    CHECK(st == CD_ERR_SOLVER);
    CHECK(F == NULL);
    CHECK(has_text(ctx, "status 1", "not positive definite"));
    CHECK(has_text(ctx, "the test matrix", NULL));
    CHECK(analyses == 1 && factorizations == 0);
    /* a good matrix, then a bad refactorisation keeps the good factor */
    Ax[1] = 0.5;
    st = cd_cholmod_factor(ctx, &cm, A, &F, &analyses, &factorizations, "the test matrix", NULL, NULL);
    CHECK(st == CD_OK && F != NULL);
    CHECK(analyses == 2 && factorizations == 1);
    cholmod_factor *kept = F;
    Ax[1] = 3;
    st = cd_cholmod_factor(ctx, &cm, A, &F, &analyses, &factorizations, "the test matrix", NULL, NULL);
    CHECK(st == CD_ERR_SOLVER);
    CHECK(F == kept);
    CHECK(analyses == 2 && factorizations == 1);
    /* the kept factor still solves [[1 .5] [.5 1]] x = [1.5 1.5] -> x = [1 1] */
    cholmod_dense *B = cholmod_ones(2, 1, CHOLMOD_REAL, &cm);
    ((double *)B->x)[0] = ((double *)B->x)[1] = 1.5;
    cholmod_dense *X = cholmod_solve(CHOLMOD_A, F, B, &cm);
    CHECK(X != NULL);
    if (X) {
        CHECK_NEAR(((double *)X->x)[0], 1.0, 1e-14);
        CHECK_NEAR(((double *)X->x)[1], 1.0, 1e-14);
    }
    /* positive pivots but numerically singular: refused, factor kept */
    Ax[0] = 1e10, Ax[1] = 1e5, Ax[2] = 1 + 1e-9;
    st = cd_cholmod_factor(ctx, &cm, A, &F, &analyses, &factorizations, "the test matrix", NULL, NULL);
    CHECK(st == CD_ERR_SOLVER);
    CHECK(has_text(ctx, "numerically singular", NULL));
    CHECK(F == kept);
    CHECK(strcmp(cd_cholmod_status_text(CHOLMOD_OUT_OF_MEMORY), "CHOLMOD_OUT_OF_MEMORY: out of memory") == 0);
    CHECK(strstr(cd_cholmod_status_text(12345), "unknown") != NULL);
    cholmod_free_dense(&X, &cm);
    cholmod_free_dense(&B, &cm);
    cholmod_free_factor(&F, &cm);
    cholmod_free_sparse(&A, &cm);
    cholmod_finish(&cm);
    cd_context_destroy(ctx);
}

static void test_normal_matrix(void)
{
    /* K = L^T L from the sparse builder equals the dense product. */
    cd_cage *c = make_cylinder(7, 3, 1, 2);
    int n = c->vertex_count;
    cd_adjacency adj;
    CHECK(cd_adjacency_build(NULL, n, c->triangles, c->triangle_count, &adj) == CD_OK);
    double *w = malloc(sizeof(double) * (size_t)adj.start[n]);
    CHECK(cd_laplacian_weights(NULL, &adj, c->vertices, c->triangles, c->triangle_count, CD_LAPLACIAN_COTAN, w, NULL) ==
          CD_OK);
    cd_symmetric K;
    CHECK(cd_normal_matrix(NULL, &adj, w, &K) == CD_OK);
    double *L = dense_laplacian(c, 1);
    double e = 0;
    int sorted = 1, diag = 1;
    for (int j = 0; j < n; j++) {
        int has_diag = 0;
        for (int t = K.colptr[j]; t < K.colptr[j + 1]; t++) {
            int i = K.rowind[t];
            if (t > K.colptr[j] && K.rowind[t - 1] >= i) sorted = 0;
            has_diag |= i == j;
            double d = 0;
            for (int k = 0; k < n; k++) d += L[(size_t)k * n + i] * L[(size_t)k * n + j];
            if (fabs(d - K.val[t]) > e) e = fabs(d - K.val[t]);
        }
        diag &= has_diag;
    }
    CHECK(e < 1e-13);
    CHECK(sorted && diag);
    cd_symmetric_free(&K);
    free(L);
    free(w);
    cd_adjacency_free(&adj);
    cage_free(c);
}

void register_solver_tests(void)
{
    test_register("solver/options_default", test_options_default);
    test_register("solver/generators", test_generators);
    test_register("solver/rest", test_rest);
    test_register("solver/translation", test_translation);
    test_register("solver/dense_penalty", test_dense_penalty);
    test_register("solver/exact_dense", test_exact_dense);
    test_register("solver/penalty_converges", test_penalty_converges);
    test_register("solver/cotan_obtuse", test_cotan_obtuse);
    test_register("solver/cotan_degenerate", test_cotan_degenerate);
    test_register("solver/guarded_cot", test_guarded_cot);
    test_register("solver/normal_matrix", test_normal_matrix);
    test_register("solver/rotation_fit", test_rotation_fit);
    test_register("solver/arap_rigid", test_arap_rigid);
    test_register("solver/arap_less_distortion", test_arap_less_distortion);
    test_register("solver/arap_energy_decreases", test_arap_energy_decreases);
    test_register("solver/factor_counts", test_factor_counts);
    test_register("solver/set_handles", test_set_handles);
    test_register("solver/errors", test_errors);
    test_register("solver/components", test_components);
    test_register("solver/cholmod_failure", test_cholmod_failure);
}
