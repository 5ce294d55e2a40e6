/* Benchmark of the cage solver: analysis, factorisation, per-frame solve and
 * ARAP iteration times for cages of 20, 88 and 11,264 triangles with a
 * dozen handles.  Usage: bench_solver [quick]
 *
 * Cages are built here and filled into struct cd_cage directly (src/
 * internal.h), so the benchmark needs only the solver and context objects. */
#include "solver/solver_internal.h"
#define TARGETS_LEN(s) (3 * (size_t)cd_solver_handle_count(s))
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void die(const char *what, cd_context *ctx)
{
    fprintf(stderr, "bench_solver: %s: %s\n", what, ctx ? cd_last_error(ctx) : "");
    exit(1);
}

static void *xmalloc(size_t bytes)
{
    void *p = malloc(bytes ? bytes : 1);
    if (!p) die("out of memory", NULL);
    return p;
}

/* ------------------------------------------------------------------ */
/* Cages                                                                */

static cd_cage *cage_new(double *v, int nv, int32_t *t, int nt)
{
    cd_cage *c = calloc(1, sizeof *c);
    if (!c) die("out of memory", NULL);
    c->vertex_count = nv;
    c->triangle_count = nt;
    c->vertices = v; /* takes ownership */
    c->triangles = t;
    return c;
}

static void cage_free(cd_cage *c)
{
    if (!c) return;
    free(c->vertices);
    free(c->triangles);
    free(c);
}

static cd_cage *icosahedron(void)
{
    const double p = (1.0 + sqrt(5.0)) / 2.0;
    static const int32_t tri[60] = {0, 11, 5,  0, 5,  1, 0, 1, 7, 0, 7,  10, 0, 10, 11, 1, 5, 9, 5, 11,
                                    4, 11, 10, 2, 10, 7, 6, 7, 1, 8, 3,  9,  4, 3,  4,  2, 3, 2, 6, 3,
                                    6, 8,  3,  8, 9,  4, 9, 5, 2, 4, 11, 6,  2, 10, 8,  6, 7, 9, 8, 1};
    const double v0[36] = {-1, p,  0,  1, p, 0,  -1, -p, 0,  1, -p, 0, 0,  -1, p,  0,  1, p,
                           0,  -1, -p, 0, 1, -p, p,  0,  -1, p, 0,  1, -p, 0,  -1, -p, 0, 1};
    double *v = xmalloc(sizeof v0);
    int32_t *t = xmalloc(sizeof tri);
    memcpy(v, v0, sizeof v0);
    memcpy(t, tri, sizeof tri);
    return cage_new(v, 12, t, 20);
}

/* Closed cylinder, seg segments, rings rings, cap centres: 2 seg rings triangles. */
static cd_cage *cylinder(int seg, int rings, double r, double h)
{
    int nv = seg * rings + 2, nt = 2 * seg * rings, q = 0;
    double *v = xmalloc(sizeof(double) * 3 * (size_t)nv);
    int32_t *t = xmalloc(sizeof(int32_t) * 3 * (size_t)nt);
    for (int i = 0; i < rings; i++)
        for (int j = 0; j < seg; j++) {
            double a = 2 * M_PI * j / seg;
            double *p = v + 3 * (i * seg + j);
            p[0] = r * cos(a);
            p[1] = r * sin(a);
            p[2] = h * i / (rings - 1);
        }
    int bottom = seg * rings, top = bottom + 1;
    memset(v + 3 * bottom, 0, 6 * sizeof(double));
    v[3 * top + 2] = h;
    for (int i = 0; i + 1 < rings; i++)
        for (int j = 0; j < seg; j++) {
            int a = i * seg + j, b = i * seg + (j + 1) % seg, c = (i + 1) * seg + (j + 1) % seg, d = (i + 1) * seg + j;
            int32_t tr[6] = {a, b, c, a, c, d};
            memcpy(t + 3 * q, tr, sizeof tr);
            q += 2;
        }
    for (int j = 0; j < seg; j++) {
        int32_t tr[6] = {bottom, (j + 1) % seg, j, top, (rings - 1) * seg + j, (rings - 1) * seg + (j + 1) % seg};
        memcpy(t + 3 * q, tr, sizeof tr);
        q += 2;
    }
    return cage_new(v, nv, t, nt);
}

/* 1-to-4 midpoint subdivision (positions stay on the flat faces). */
static cd_cage *subdivide(cd_cage *c)
{
    int nv = c->vertex_count, nt = c->triangle_count, ne = 3 * nt / 2, edges = 0, count = nv;
    double *v = xmalloc(sizeof(double) * 3 * (size_t)(nv + ne));
    int32_t *t = xmalloc(sizeof(int32_t) * 12 * (size_t)nt);
    int *head = xmalloc(sizeof(int) * (size_t)nv), *next = xmalloc(sizeof(int) * 3 * (size_t)nt);
    int *other = xmalloc(sizeof(int) * 3 * (size_t)nt), *mid = xmalloc(sizeof(int) * 3 * (size_t)nt);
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
                for (int q = 0; q < 3; q++) v[3 * count + q] = 0.5 * (v[3 * a + q] + v[3 * b + q]);
                count++;
            }
            m[k] = mid[e];
        }
        int a = c->triangles[3 * f], b = c->triangles[3 * f + 1], d = c->triangles[3 * f + 2];
        int32_t quad[12] = {a, m[0], m[2], m[0], b, m[1], m[2], m[1], d, m[0], m[1], m[2]};
        memcpy(t + 12 * f, quad, sizeof quad);
    }
    free(head);
    free(next);
    free(other);
    free(mid);
    cage_free(c);
    return cage_new(v, count, t, 4 * nt);
}

/* Farthest-point sampling from vertex 0: h well spread handles. */
static void spread_handles(const cd_cage *c, int h, int32_t *handles)
{
    int n = c->vertex_count;
    double *d = xmalloc(sizeof(double) * (size_t)n);
    for (int i = 0; i < n; i++) d[i] = INFINITY;
    int cur = 0;
    for (int k = 0; k < h; k++) {
        handles[k] = cur;
        const double *p = c->vertices + 3 * cur;
        int best = 0;
        for (int i = 0; i < n; i++) {
            const double *q = c->vertices + 3 * i;
            double dd = (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) + (p[2] - q[2]) * (p[2] - q[2]);
            if (dd < d[i]) d[i] = dd;
            if (d[i] > d[best]) best = i;
        }
        cur = best;
    }
    free(d);
}

/* Targets of frame f: rest positions plus a smooth swirl. */
static void frame_targets(const cd_cage *c, const int32_t *handles, int h, int f, double *u)
{
    for (int k = 0; k < h; k++) {
        const double *p = c->vertices + 3 * handles[k];
        double ph = 0.05 * f + 0.7 * k;
        u[3 * k] = p[0] + 0.15 * sin(ph);
        u[3 * k + 1] = p[1] + 0.15 * cos(1.3 * ph);
        u[3 * k + 2] = p[2] + 0.10 * sin(0.7 * ph + 1.0);
    }
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

typedef struct {
    double median, min, max;
} timing;

static timing summarize(double *t, int count)
{
    qsort(t, (size_t)count, sizeof *t, cmp_double);
    timing r = {count % 2 ? t[count / 2] : 0.5 * (t[count / 2 - 1] + t[count / 2]), t[0], t[count - 1]};
    return r;
}

/* Times `frames` solves; returns ms statistics. */
static timing time_solves(cd_context *ctx, cd_solver *s, const cd_cage *c, const int32_t *handles, int h, int frames,
                          double *out)
{
    double *u = xmalloc(sizeof(double) * 3 * (size_t)h), *t = xmalloc(sizeof(double) * (size_t)frames);
    size_t cap = 3 * (size_t)c->vertex_count;
    for (int f = 0; f < 3; f++) { /* warm-up */
        frame_targets(c, handles, h, f, u);
        if (cd_solver_solve(ctx, s, u, TARGETS_LEN(s), out, cap) != CD_OK) die("solve", ctx);
    }
    for (int f = 0; f < frames; f++) {
        frame_targets(c, handles, h, f, u);
        double t0 = now();
        if (cd_solver_solve(ctx, s, u, TARGETS_LEN(s), out, cap) != CD_OK) die("solve", ctx);
        t[f] = 1e3 * (now() - t0);
    }
    timing r = summarize(t, frames);
    free(u);
    free(t);
    return r;
}

static void bench_cage(const char *name, const cd_cage *c, int h, int quick)
{
    int n = c->vertex_count;
    int32_t *handles = xmalloc(sizeof(int32_t) * (size_t)h), *other = xmalloc(sizeof(int32_t) * (size_t)h);
    spread_handles(c, h, handles);
    for (int k = 0; k < h; k++) other[k] = (handles[k] + 1) % n; /* a second set, for refactoring */
    double *out = xmalloc(sizeof(double) * 3 * (size_t)n);
    int frames = quick ? 50 : (n > 1000 ? 500 : 5000);
    int arap_frames = quick ? 10 : (n > 1000 ? 50 : 1000);
    cd_context *ctx = NULL;
    if (cd_context_create(NULL, &ctx, NULL, 0) != CD_OK) die("context", NULL);

    struct {
        const char *label;
        cd_method method;
        cd_laplacian lap;
        int exact;
    } configs[] = {
        {"laplacian uniform penalty", CD_METHOD_LAPLACIAN, CD_LAPLACIAN_UNIFORM, 0},
        {"laplacian cotan exact", CD_METHOD_LAPLACIAN, CD_LAPLACIAN_COTAN, 1},
        {"arap cotan exact", CD_METHOD_ARAP, CD_LAPLACIAN_COTAN, 1},
        {"arap uniform penalty", CD_METHOD_ARAP, CD_LAPLACIAN_UNIFORM, 0},
    };
    for (size_t ci = 0; ci < sizeof configs / sizeof configs[0]; ci++) {
        cd_solver_options o;
        cd_solver_options_init(&o);
        o.method = configs[ci].method;
        o.laplacian = configs[ci].lap;
        o.exact = configs[ci].exact;
        o.arap_iterations = 0; /* ARAP: the initial (R = I) solve only */
        o.arap_tolerance = 0;
        cd_solver *s = NULL;
        double t0 = now();
        if (cd_solver_create(ctx, c, handles, h, &o, &s) != CD_OK) die("create", ctx);
        double create_ms = 1e3 * (now() - t0);
        cd_solver_stats st;
        cd_solver_get_stats(s, &st);
        /* refactorisation: alternate two handle sets */
        int reps = quick ? 4 : 20; /* even: ends on `handles` */
        double *rt = xmalloc(sizeof(double) * (size_t)reps);
        for (int r = 0; r < reps; r++) {
            t0 = now();
            if (cd_solver_set_handles(ctx, s, r % 2 ? handles : other, h) != CD_OK) die("set_handles", ctx);
            rt[r] = 1e3 * (now() - t0);
        }
        timing refactor = summarize(rt, reps);
        free(rt);
        timing solve = time_solves(ctx, s, c, handles, h, frames, out);
        char arap[96] = "-";
        if (o.method == CD_METHOD_ARAP) {
            cd_solver *s10 = NULL;
            o.arap_iterations = 10;
            if (cd_solver_create(ctx, c, handles, h, &o, &s10) != CD_OK) die("create", ctx);
            timing a = time_solves(ctx, s10, c, handles, h, arap_frames, out);
            if (cd_solver_last_iterations(s10) != 10) die("ARAP iterations", ctx);
            snprintf(arap, sizeof arap, "%7.3f (frame of 10: %.3f)", (a.median - solve.median) / 10, a.median);
            cd_solver_destroy(s10);
        }
        printf("%-8s %6d %6d  %-26s %8ld %9ld %-5s %8.3f %8.3f %8.3f %8.3f  %7.4f %7.4f %7.4f  %s\n", name,
               c->triangle_count, n, configs[ci].label, st.matrix_nnz, st.factor_nnz, st.supernodal ? "super" : "simpl",
               create_ms, 1e3 * st.analyse_seconds, 1e3 * st.factor_seconds, refactor.median, solve.median, solve.min,
               solve.max, arap);
        cd_solver_destroy(s);
    }
    cd_context_destroy(ctx);
    free(handles);
    free(other);
    free(out);
}

int main(int argc, char **argv)
{
    int quick = argc > 1 && strcmp(argv[1], "quick") == 0;
    cd_cage *ico = icosahedron();
    cd_cage *cyl88 = cylinder(11, 4, 1.0, 2.0);
    cd_cage *big = cylinder(11, 2, 1.0, 2.0);         /* 44 triangles */
    for (int k = 0; k < 4; k++) big = subdivide(big); /* 44 * 256 = 11264 */
    printf("cage solver benchmark%s: times in ms; solve = one frame (new targets, one "
           "cholmod_solve2 of 3 columns);\n"
           "refactor = cd_solver_set_handles with a new set (numeric only); ARAP iter = (ARAP frame "
           "with 10 iterations - initial solve) / 10\n\n",
           quick ? " (quick)" : "");
    printf("%-8s %6s %6s  %-26s %8s %9s %-5s %8s %8s %8s %8s  %7s %7s %7s  %s\n", "cage", "tris", "verts", "method",
           "nnz(A)", "nnz(L)", "kind", "create", "analyse", "factor", "refactor", "solve", "min", "max", "ARAP iter");
    bench_cage("ico", ico, 8, quick);
    bench_cage("cyl88", cyl88, 12, quick);
    bench_cage("cyl11k", big, 12, quick);
    cage_free(ico);
    cage_free(cyl88);
    cage_free(big);
    return 0;
}
