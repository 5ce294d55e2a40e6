/* The host bind kernel (src/host/bind_kernel.c) against the OpenCL kernel it
 * replaces on CPU devices and against the double reference: every ISA
 * variant this CPU has (forced with CAGEDEFORM_HOST_BIND_ISA), on points
 * inside, on and near the surface, far away and on the degenerate
 * configurations the kernel hands to the careful path (a face's plane, an
 * edge's line); partition of unity and linear precision; the same pairs
 * taken to the careful path; CAGEDEFORM_HOST_KERNELS=0 and =none give the
 * OpenCL kernel (the library's log says which ran).  The kernel's plan of
 * a cage (edges shared within chunks of triangles) is checked on its own:
 * every triangle's edges found in its chunk with the right direction. */
#include "test.h"
#include "cagedeform.h"
#include "geometry.h"
#include "host/bind_plan.h"
#include "host/host.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    int host_runs; /* the log said the host kernel ran */
    char isa[64];
} bind_log;

static void note_log(void *user, cd_log_level level, const char *message)
{
    bind_log *l = user;
    (void)level;
    const char *tag = "bind: host kernel (";
    if (!strncmp(message, tag, strlen(tag))) {
        l->host_runs++;
        snprintf(l->isa, sizeof l->isa, "%.*s", (int)strcspn(message + strlen(tag), ")"), message + strlen(tag));
    }
}

static cd_context *make_context(cd_backend backend, cd_precision precision, const char *host_kernels, bind_log *log)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    o.precision = precision;
    o.log = note_log;
    o.log_user = log;
    if (host_kernels) setenv("CAGEDEFORM_HOST_KERNELS", host_kernels, 1);
    cd_context *ctx = NULL;
    char dev[256];
    if (cd_context_create(&o, &ctx, NULL, 0) != CD_OK ||
        (backend == CD_BACKEND_OPENCL && cd_device_name(ctx, dev, sizeof dev, NULL) != CD_OK)) {
        cd_context_destroy(ctx);
        ctx = NULL;
    }
    unsetenv("CAGEDEFORM_HOST_KERNELS");
    return ctx;
}

enum { KIND_INSIDE, KIND_NEAR, KIND_ON, KIND_FAR, KIND_PLANE, KIND_NEAR_VERTEX, KIND_COUNT };
static const char *kind_names[KIND_COUNT] = {"inside", "near surface",           "on surface",
                                             "far",    "face plane / edge line", "near a vertex"};

/* Points of every kind around the cage (an icosphere or cube of radius
 * about size). */
static int make_points(const test_mesh *c, double size, double **out, int **kind)
{
    const int per = 1200, n = KIND_COUNT * per;
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    int *k = malloc(sizeof(int) * (size_t)n);
    unsigned s = 77;
    for (int i = 0; i < n; i++) {
        const int kd = i / per, t = (int)geom_random(&s, 0, c->nt - 1e-9);
        const double *a = c->v + 3 * c->t[3 * t], *b = c->v + 3 * c->t[3 * t + 1], *d = c->v + 3 * c->t[3 * t + 2];
        double u = geom_random(&s, 0, 1), v = geom_random(&s, 0, 1);
        if (u + v > 1) u = 1 - u, v = 1 - v;
        double q[3], e[3], f[3], nrm[3];
        for (int j = 0; j < 3; j++) {
            q[j] = a[j] + u * (b[j] - a[j]) + v * (d[j] - a[j]);
            e[j] = b[j] - a[j];
            f[j] = d[j] - a[j];
        }
        nrm[0] = e[1] * f[2] - e[2] * f[1], nrm[1] = e[2] * f[0] - e[0] * f[2], nrm[2] = e[0] * f[1] - e[1] * f[0];
        const double nl = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
        double off = 0, scale = 1;
        if (kd == KIND_INSIDE) scale = geom_random(&s, 0.05, 0.9);
        else if (kd == KIND_NEAR) off = (i % 2 ? 1 : -1) * pow(10, -geom_random(&s, 3, 9)) * size;
        else if (kd == KIND_FAR) scale = geom_random(&s, 2, 6);
        for (int j = 0; j < 3; j++) p[3 * i + j] = q[j] * scale + off * nrm[j] / nl;
        if (kd == KIND_ON && i % 3 == 0)
            for (int j = 0; j < 3; j++) p[3 * i + j] = a[j]; /* a cage vertex */
        if (kd == KIND_NEAR_VERTEX) { /* 1e-3 .. 1e-9 of size from a corner, any direction (the near-surface
                                         distance is 1e-6 of the diagonal) */
            double dir[3], len = 0;
            for (int j = 0; j < 3; j++) {
                dir[j] = geom_random(&s, -1, 1);
                len += dir[j] * dir[j];
            }
            const double r = pow(10, -geom_random(&s, 3, 9)) * size / sqrt(len);
            for (int j = 0; j < 3; j++) p[3 * i + j] = a[j] + r * dir[j];
        }
        if (kd == KIND_PLANE) {
            /* outside the cage in a face's plane, or on the line of an edge */
            const double g = geom_random(&s, 1.2, 3);
            for (int j = 0; j < 3; j++)
                p[3 * i + j] = i % 2 ? a[j] + g * (u * e[j] + v * f[j]) / (u + v + 1e-3) : a[j] + g * e[j];
        }
        k[i] = kd;
    }
    *out = p;
    *kind = k;
    return n;
}

/* Largest |w - w_ref| per kind of point, and the weights' partition of unity
 * and linear precision (|sum w - 1|, |sum w v - x| / diagonal, the
 * diagonal about 2 scale) at the points inside. */
static void compare(const cd_binding *b, const cd_binding *ref, const test_mesh *c, double scale, const double *p,
                    const int *kind, int n, double err[KIND_COUNT], double *unity, double *linear)
{
    double *w = malloc(sizeof(double) * (size_t)c->nv), *wr = malloc(sizeof(double) * (size_t)c->nv);
    memset(err, 0, sizeof(double) * KIND_COUNT);
    *unity = *linear = 0;
    for (int i = 0; i < n; i++) {
        CHECK(cd_binding_weights(NULL, b, i, w, (size_t)c->nv) == CD_OK);
        CHECK(cd_binding_weights(NULL, ref, i, wr, (size_t)c->nv) == CD_OK);
        double sum = 0, x[3] = {0, 0, 0};
        for (int v = 0; v < c->nv; v++) {
            err[kind[i]] = fmax(err[kind[i]], fabs(w[v] - wr[v]));
            sum += w[v];
            for (int j = 0; j < 3; j++) x[j] += w[v] * c->v[3 * v + j];
        }
        if (kind[i] == KIND_INSIDE) {
            *unity = fmax(*unity, fabs(sum - 1));
            for (int j = 0; j < 3; j++) *linear = fmax(*linear, fabs(x[j] - p[3 * i + j]) / (2 * scale));
        }
    }
    free(w);
    free(wr);
}

static int64_t careful_pairs(cd_context *ctx, const cd_binding *b)
{
    cd_bind_timings t;
    memset(&t, 0, sizeof t);
    t.struct_size = sizeof t;
    if (cd_binding_timings(ctx, b, &t) != CD_OK) return -1;
    return t.careful_pairs;
}

/* One cage, scaled by scale about the origin: every variant against the
 * OpenCL kernel and the reference.  Returns the host variants that ran.
 * All kinds of points within 1e-5, also those outside (far ones were 3e-4
 * off, 2e-3 allowed, before points whose float sum cancels went to double:
 * CD_CANCEL_RATIO). */
static int check_cage(test_mesh c, const char *name, double scale)
{
    for (int i = 0; i < 3 * c.nv; i++) c.v[i] *= scale;
    bind_log hlog = {0}, olog = {0};
    cd_context *ref = make_context(CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE, NULL, NULL);
    cd_context *host = make_context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE, NULL, &hlog);
    cd_context *ocl = make_context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE, "0", &olog);
    int variants = 0;
    if (!host || !ocl) {
        test_skip("no OpenCL device");
        goto out;
    }
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ref, c.v, c.nv, c.t, c.nt, &cage, NULL) == CD_OK);
    double *p;
    int *kind;
    const int n = make_points(&c, scale, &p, &kind);
    cd_binding *bref = NULL, *bocl = NULL;
    CHECK(cd_bind(ref, cage, p, n, &bref) == CD_OK);
    CHECK(cd_bind(ocl, cage, p, n, &bocl) == CD_OK);
    CHECK(olog.host_runs == 0); /* CAGEDEFORM_HOST_KERNELS=0: the OpenCL kernel */
    double eo[KIND_COUNT], uo, lo;
    compare(bocl, bref, &c, scale, p, kind, n, eo, &uo, &lo);
    for (int k = 0; k < KIND_COUNT; k++) CHECK(eo[k] <= 1e-5);
    if (cd_binding_near_surface_count(bocl) != cd_binding_near_surface_count(bref))
        fprintf(stderr, "    %s: near the surface: OpenCL kernel %lld, reference %lld\n", name,
                (long long)cd_binding_near_surface_count(bocl), (long long)cd_binding_near_surface_count(bref));
    CHECK(cd_binding_near_surface_count(bocl) == cd_binding_near_surface_count(bref));
    const char *isas[2] = {"avx2", "avx512"};
    const cd_host_isa ids[2] = {CD_HOST_ISA_AVX2, CD_HOST_ISA_AVX512};
    for (int v = 0; v < 2; v++) {
        setenv("CAGEDEFORM_HOST_BIND_ISA", isas[v], 1);
        const int supported = cd_host_bind_isa() == ids[v];
        hlog.host_runs = 0;
        cd_binding *b = NULL;
        CHECK(cd_bind(host, cage, p, n, &b) == CD_OK);
        unsetenv("CAGEDEFORM_HOST_BIND_ISA");
        if (!supported || !b) {
            CHECK(hlog.host_runs == 0); /* a variant the CPU lacks: the OpenCL kernel */
            fprintf(stderr, "    [host bind] %s: %s not on this CPU (OpenCL kernel ran)\n", name, isas[v]);
            cd_binding_destroy(b);
            continue;
        }
        if (hlog.host_runs == 0) { /* a device that is not this CPU: no host kernels */
            cd_binding_destroy(b);
            continue;
        }
        variants++;
        double e[KIND_COUNT], unity, linear;
        compare(b, bref, &c, scale, p, kind, n, e, &unity, &linear);
        fprintf(stderr, "    [host bind %s] %s (%d points): |w - w_double| host / opencl:", hlog.isa, name, n);
        for (int k = 0; k < KIND_COUNT; k++) fprintf(stderr, " %s %.2g / %.2g;", kind_names[k], e[k], eo[k]);
        fprintf(stderr, " |sum w - 1| %.2g; |sum w v - x|/diag %.2g; careful pairs %lld / %lld\n", unity, linear,
                (long long)careful_pairs(host, b), (long long)careful_pairs(ocl, bocl));
        /* the float kernel's accuracy: within 4x the OpenCL kernel's error, and
         * 1e-5 (the cl_float tests' tolerance) */
        for (int k = 0; k < KIND_COUNT; k++) {
            CHECK(e[k] <= 4 * eo[k] + 1e-7);
            CHECK(e[k] <= 1e-5);
        }
        CHECK(unity < 1e-5);
        CHECK(linear < 1e-5);
        CHECK(careful_pairs(host, b) == careful_pairs(ocl, bocl));
        CHECK(cd_binding_near_surface_count(b) == cd_binding_near_surface_count(bocl));
        CHECK(cd_binding_near_surface_count(b) == cd_binding_near_surface_count(bref));
        cd_binding_destroy(b);
    }
    if (variants == 0) test_skip("no host bind variant on this CPU and device");
    free(p);
    free(kind);
    cd_binding_destroy(bref);
    cd_binding_destroy(bocl);
    cd_cage_destroy(cage);
out:
    cd_context_destroy(ref);
    cd_context_destroy(host);
    cd_context_destroy(ocl);
    geom_free(&c);
    return variants;
}

static void test_host_bind_icosphere(void) { check_cage(geom_icosphere(2), "icosphere(2)", 1); }

/* Huge and tiny cages: the kernels work in coordinates scaled to the cage
 * (cd_cage_geometry.kernel_scale), so float squares such as det^2 ~ size^6
 * neither overflow (they did from sizes of ~1e7 on: the elevation test
 * failed and far weights were off by 0.03-0.13) nor underflow; every
 * variant runs and agrees as at unit scale. */
static void test_host_bind_cage_scale(void)
{
    const int unit = check_cage(geom_icosphere(1), "icosphere(1)", 1);
    const double scales[3] = {1.5e8, 3e15, 2e-12};
    const char *names[3] = {"icosphere(1) x 1.5e8", "icosphere(1) x 3e15", "icosphere(1) x 2e-12"};
    for (int i = 0; i < 3; i++) {
        const int ran = check_cage(geom_icosphere(1), names[i], scales[i]);
        if (unit > 0) CHECK(ran == unit);
    }
}
static void test_host_bind_cube(void)
{
    test_mesh cube = geom_cube();
    check_cage(geom_subdivide(cube, 2), "cube/4", 1);
    geom_free(&cube);
}

/* A sliver (geom_sliver_cube): single precision cannot resolve its
 * spherical triangle, whose edge terms cancel to its area below a float's
 * rounding of them, and the kernels sent it nothing careful (the point is far
 * from its plane); interior weights came out 0.8 off at h = 1e-8 (1.6e-5 at
 * h = 2e-3).  Such triangles have every pair taken carefully (cd_is_sliver). */
static void test_host_bind_slivers(void)
{
    const double heights[3] = {2e-3, 2e-5, 2e-7};
    const char *names[3] = {"cube with a 2e-3 sliver", "cube with a 2e-5 sliver", "cube with a 2e-7 sliver"};
    for (int i = 0; i < 3; i++) check_cage(geom_sliver_cube(heights[i]), names[i], 1);
}

/* CAGEDEFORM_HOST_BIND_ISA=none: the OpenCL kernel, with the host kernels on. */
static void test_host_bind_none(void)
{
    bind_log log = {0};
    cd_context *ctx = make_context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE, NULL, &log);
    if (!ctx) {
        test_skip("no OpenCL device");
        return;
    }
    test_mesh c = geom_icosphere(1);
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ctx, c.v, c.nv, c.t, c.nt, &cage, NULL) == CD_OK);
    double p[3 * 40];
    unsigned s = 3;
    for (int i = 0; i < 120; i++) p[i] = geom_random(&s, -0.4, 0.4);
    cd_binding *b = NULL;
    setenv("CAGEDEFORM_HOST_BIND_ISA", "none", 1);
    CHECK(cd_bind(ctx, cage, p, 40, &b) == CD_OK);
    unsetenv("CAGEDEFORM_HOST_BIND_ISA");
    CHECK(log.host_runs == 0);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&c);
}

/* The same cage with its triangles in a scrambled order: neighbours no
 * longer come one after another, so the plan shares few edges and a chunk
 * holds triangles whose edges run every which way. */
static test_mesh scrambled(test_mesh c)
{
    unsigned s = 11;
    for (int t = c.nt - 1; t > 0; t--) {
        const int u = (int)geom_random(&s, 0, t + 0.999);
        for (int k = 0; k < 3; k++) {
            const int x = c.t[3 * t + k];
            c.t[3 * t + k] = c.t[3 * u + k], c.t[3 * u + k] = x;
        }
        const int r = (int)geom_random(&s, 0, 2.999); /* rotate the corners: the same orientation */
        for (int i = 0; i < r; i++) {
            const int x = c.t[3 * t];
            c.t[3 * t] = c.t[3 * t + 1], c.t[3 * t + 1] = c.t[3 * t + 2], c.t[3 * t + 2] = x;
        }
    }
    return c;
}
static void test_host_bind_scrambled(void) { check_cage(scrambled(geom_icosphere(3)), "icosphere(3) scrambled", 1); }

/* Slot offset -> slot (below `slots`), or -1 (a failed check). */
static int slot_of(int32_t offset, int32_t slots)
{
    const int slot = offset / (CD_BIND_SLOT_ROWS * CD_TILE);
    CHECK(offset % (CD_BIND_SLOT_ROWS * CD_TILE) == 0 && slot >= 0 && slot < slots);
    return offset % (CD_BIND_SLOT_ROWS * CD_TILE) == 0 && slot >= 0 && slot < slots ? slot : -1;
}

/* The plan of triangles with corners v (nt triangles; vertex i at (i, i^2,
 * 1)) with `slots` slots (0: the default), replayed pass by pass as the
 * kernel runs it: each chunk's vertex records, then its edge records, then
 * its triangles.  Each record goes to a slot of the plan's, one record a
 * slot and chunk; an edge record's corners are in their slots when it is
 * computed, its vector theirs; when a chunk's triangles run, the slots
 * each names hold its corners and its edges (from corner k to k+1, or back
 * with the sign set), whatever chunk computed them; its corner rows are
 * right.  Returns the number of edge records. */
static int64_t check_plan(const int32_t *v, int32_t nt, int32_t slots)
{
    float *tris = calloc((size_t)nt * CD_TRI_STRIDE, sizeof(float));
    for (int32_t t = 0; t < nt; t++) {
        float *T = tris + (size_t)t * CD_TRI_STRIDE;
        for (int k = 0; k < 3; k++) {
            const float i = (float)v[3 * t + k];
            T[3 * k] = i, T[3 * k + 1] = i * i, T[3 * k + 2] = 1.0f;
        }
        for (int k = 0; k < 3; k++)
            for (int j = 0; j < 3; j++) T[9 + 3 * k + j] = T[3 * ((k + 1) % 3) + j] - T[3 * k + j];
    }
    cd_host_bind_plan *plan = slots ? cd_host_bind_plan_create_with(tris, v, nt, slots)
                                    : cd_host_bind_plan_create(tris, v, nt);
    CHECK(plan != NULL);
    if (!plan) {
        free(tris);
        return -1;
    }
    CHECK(plan->slots >= 6 && plan->slots <= CD_BIND_SLOTS && (!slots || plan->slots == slots));
    CHECK(plan->chunk_tri[0] == 0 && plan->chunk_tri[plan->chunk_count] == nt);
    /* per slot: what it holds (a vertex's position, or an edge's two) and the chunk that wrote it */
    float held[CD_BIND_SLOTS][6];
    int kind[CD_BIND_SLOTS], written[CD_BIND_SLOTS]; /* kind 0: nothing, 1: a vertex, 2: an edge */
    for (int i = 0; i < CD_BIND_SLOTS; i++) kind[i] = 0, written[i] = -1;
    for (int32_t c = 0; c < plan->chunk_count; c++) {
        CHECK(plan->chunk_tri[c + 1] > plan->chunk_tri[c]);
        for (int32_t i = plan->chunk_vertex[c]; i < plan->chunk_vertex[c + 1]; i++) {
            const int slot = slot_of(plan->vertices[i].slot, plan->slots);
            if (slot < 0) continue;
            CHECK(written[slot] != c);
            memcpy(held[slot], plan->vertices[i].p, 3 * sizeof(float));
            kind[slot] = 1, written[slot] = c;
        }
        for (int32_t e = plan->chunk_edge[c]; e < plan->chunk_edge[c + 1]; e++) {
            const cd_host_edge *E = &plan->edges[e];
            const int slot = slot_of(E->slot, plan->slots);
            const int a = slot_of(E->a, plan->slots), b = slot_of(E->b, plan->slots);
            if (slot < 0 || a < 0 || b < 0) continue;
            CHECK(written[slot] != c && kind[a] == 1 && kind[b] == 1);
            for (int j = 0; j < 3; j++) CHECK(E->e[j] == held[b][j] - held[a][j]);
            float ends[6];
            memcpy(ends, held[a], 3 * sizeof(float));
            memcpy(ends + 3, held[b], 3 * sizeof(float));
            memcpy(held[slot], ends, sizeof ends);
            kind[slot] = 2, written[slot] = c;
        }
        for (int32_t t = plan->chunk_tri[c]; t < plan->chunk_tri[c + 1]; t++) {
            const cd_host_tri *r = &plan->tris[t];
            const float *T = tris + (size_t)t * CD_TRI_STRIDE;
            for (int k = 0; k < 3; k++) {
                CHECK(r->row[k] == v[3 * t + k] * CD_TILE);
                const int corner = slot_of(r->vslot[k], plan->slots);
                CHECK(corner >= 0 && kind[corner] == 1);
                if (corner >= 0) CHECK(!memcmp(held[corner], T + 3 * k, 3 * sizeof(float)));
            }
            for (int k = 0; k < 3; k++) {
                const int slot = slot_of(r->slot[k], plan->slots);
                CHECK(slot >= 0 && kind[slot] == 2);
                if (slot < 0) continue;
                const int back = signbit(r->sign[k]) != 0;
                const float *from = T + 3 * (back ? (k + 1) % 3 : k), *to = T + 3 * (back ? k : (k + 1) % 3);
                CHECK(!memcmp(held[slot], from, 3 * sizeof(float)) && !memcmp(held[slot] + 3, to, 3 * sizeof(float)));
            }
        }
    }
    const int64_t records = plan->edge_records;
    cd_host_bind_plan_destroy(plan);
    free(tris);
    return records;
}

static void test_host_bind_plan(void)
{
    /* an icosphere in its own order shares most edges (1.5 records per
     * triangle when every edge is computed once) */
    test_mesh c = geom_icosphere(4);
    const int64_t shared = check_plan(c.t, c.nt, 0);
    fprintf(stderr, "    [host bind plan] icosphere(4), %d triangles, %d slots: %.2f edge records per triangle\n", c.nt,
            CD_BIND_PLAN_SLOTS, (double)shared / c.nt);
    CHECK(shared >= 3 * (int64_t)c.nt / 2 && shared < 2 * (int64_t)c.nt);
    /* more slots keep more records: never more edges computed */
    CHECK(check_plan(c.t, c.nt, CD_BIND_SLOTS) <= shared);
    /* the fewest slots (one triangle's records): every edge of every triangle */
    CHECK(check_plan(c.t, c.nt, 6) <= 3 * (int64_t)c.nt);
    c = scrambled(c);
    const int64_t mixed = check_plan(c.t, c.nt, 0);
    CHECK(mixed >= shared && mixed <= 3 * (int64_t)c.nt);
    CHECK(check_plan(c.t, c.nt, 7) <= 3 * (int64_t)c.nt);
    geom_free(&c);
    /* degenerate and repeated triangles: a corner twice, an edge used by
     * three triangles, both directions of an edge in one chunk */
    const int32_t odd[] = {0, 1, 1, 0, 1, 2, 1, 0, 3, 0, 1, 4, 2, 2, 2, 5, 6, 7, 7, 6, 5};
    for (int32_t slots = 6; slots <= 12; slots++) CHECK(check_plan(odd, 7, slots) >= 7);
    CHECK(check_plan(odd, 7, 0) >= 7);
    /* a fan around one vertex: its record and each spoke's are computed once */
    enum { FAN = 2000 };
    int32_t *fan = malloc(sizeof(int32_t) * 3 * FAN);
    for (int32_t t = 0; t < FAN; t++) fan[3 * t] = 0, fan[3 * t + 1] = t + 1, fan[3 * t + 2] = (t + 1) % FAN + 1;
    CHECK(check_plan(fan, FAN, 0) <= 2 * FAN + 1);
    CHECK(check_plan(fan, FAN, 6) <= 3 * FAN);
    free(fan);
}

/* The points packed into float tiles for the bind kernels by the vector
 * variants (whole tiles deinterleaved in registers) and by the scalar loop:
 * the same bits and the same largest |coordinate|, for a partial last tile,
 * large and tiny coordinates and negative zeros, on every variant this CPU
 * has; a NaN coordinate is left out of the largest by all of them. */
static void test_packed_points(void)
{
    const int64_t n = 1000, tiles = (n + CD_TILE - 1) / CD_TILE;
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    unsigned s = 17;
    for (int64_t i = 0; i < 3 * n; i++)
        p[i] = i % 97 == 0 ? -0.0 : i % 89 == 0 ? 1e30 * geom_random(&s, -1, 1) : geom_random(&s, -3, 3);
    const double center[3] = {0.25, -1.5, 3}, scale = 0.125;
    int differ = 0;
    for (int nan = 0; nan < 2; nan++) {
        if (nan) p[3 * 517 + 1] = NAN;
        double want_largest = 0;
        float *want = cd_cl_pack_points_on(0, NULL, p, n, tiles, 0, center, scale, &want_largest);
        for (int isa = 1; isa <= 2 && want; isa++) {
            double largest = -1;
            float *got = cd_cl_pack_points_on(isa, NULL, p, n, tiles, 0, center, scale, &largest);
            differ += !got || memcmp(got, want, sizeof(float) * 3 * CD_TILE * (size_t)tiles) != 0 ||
                      largest != want_largest;
            free(got);
        }
        CHECK(want && isfinite(want_largest) && want_largest > 1e28 * scale);
        free(want);
    }
    fprintf(stderr, "    packed points: %d variants differ from the scalar loop\n", differ);
    CHECK(differ == 0);
    free(p);
}

void register_host_bind_tests(void)
{
    test_register("host_bind/icosphere_matches_opencl_and_double", test_host_bind_icosphere);
    test_register("host_bind/cube_matches_opencl_and_double", test_host_bind_cube);
    test_register("host_bind/slivers_match_double", test_host_bind_slivers);
    test_register("host_bind/huge_and_tiny_cages_match_opencl", test_host_bind_cage_scale);
    test_register("host_bind/isa_none_runs_opencl", test_host_bind_none);
    test_register("host_bind/scrambled_cage_matches_opencl", test_host_bind_scrambled);
    test_register("host_bind/plan_shares_edges_within_chunks", test_host_bind_plan);
    test_register("host_bind/packed_points_same_bits", test_packed_points);
}
