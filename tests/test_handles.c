/* Handle-space bindings: a pose equals the cage solve + dense bind +
 * evaluation, for every linear solver; the handle set is checked; the bind
 * file (format version 2) round-trips and is told apart from version 1. */
#include "cagedeform.h"
#include "bind/handle_binding.h"
#include "geometry.h"
#include "test.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef struct handles_case {
    test_mesh m;
    cd_context *ctx;
    cd_cage *cage;
    double *p;
    int n;
    int32_t handles[6];
    double targets[18];
} handles_case;

static int case_open(handles_case *c, cd_backend backend)
{
    memset(c, 0, sizeof *c);
    c->m = geom_icosphere(2);
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    o.memory_limit = 300000; /* several tiles */
    CHECK(cd_context_create(&o, &c->ctx, NULL, 0) == CD_OK);
    CHECK(cd_cage_create(c->ctx, c->m.v, c->m.nv, c->m.t, c->m.nt, &c->cage, NULL) == CD_OK);
    c->n = 2500;
    unsigned s = 11;
    c->p = malloc(sizeof(double) * 3 * (size_t)c->n);
    for (int i = 0; i < 3 * c->n; i++) c->p[i] = geom_random(&s, -0.8, 0.8);
    const int32_t h[6] = {0, 5, 17, 30, 41, 60};
    for (int i = 0; i < 6; i++) {
        c->handles[i] = h[i];
        for (int k = 0; k < 3; k++)
            c->targets[3 * i + k] = c->m.v[3 * h[i] + k] * 1.1 + (i == 2 ? 0.3 : 0) + geom_random(&s, -0.05, 0.05);
    }
    return 1;
}

static void case_close(handles_case *c)
{
    free(c->p);
    cd_cage_destroy(c->cage);
    cd_context_destroy(c->ctx);
    geom_free(&c->m);
}

/* Largest difference between the pose and solve + bind + evaluate. */
static double pose_vs_dense(handles_case *c, const cd_solver_options *so, cd_handle_binding *hb)
{
    size_t n3 = 3 * (size_t)c->n, m3 = 3 * (size_t)c->m.nv;
    double *pose = malloc(sizeof(double) * n3), *dense = malloc(sizeof(double) * n3);
    double *cage = malloc(sizeof(double) * m3);
    cd_solver *solver = NULL;
    cd_binding *b = NULL;
    /* targets in another order than bound */
    int32_t order[6] = {5, 3, 0, 1, 4, 2}, hs[6];
    double ts[18];
    for (int i = 0; i < 6; i++) {
        hs[i] = c->handles[order[i]];
        memcpy(ts + 3 * i, c->targets + 3 * order[i], sizeof(double) * 3);
    }
    CHECK(cd_handle_binding_pose(c->ctx, hb, hs, ts, 6, pose, n3) == CD_OK);
    CHECK(cd_solver_create(c->ctx, c->cage, c->handles, 6, so, &solver) == CD_OK);
    CHECK(cd_solver_solve(c->ctx, solver, c->targets, 18, cage, m3) == CD_OK);
    CHECK(cd_bind(c->ctx, c->cage, c->p, c->n, &b) == CD_ERR_MEMORY); /* the limit is below the dense weights */
    cd_context_options big;
    cd_context_options_init(&big);
    cd_context *dctx;
    CHECK(cd_context_create(&big, &dctx, NULL, 0) == CD_OK);
    CHECK(cd_bind(dctx, c->cage, c->p, c->n, &b) == CD_OK);
    CHECK(cd_evaluate(dctx, b, cage, m3, dense, n3) == CD_OK);
    double e = 0;
    for (size_t i = 0; i < n3; i++) e = fmax(e, fabs(pose[i] - dense[i]));
    cd_binding_destroy(b);
    cd_context_destroy(dctx);
    cd_solver_destroy(solver);
    free(pose);
    free(dense);
    free(cage);
    return e;
}

static void solvers_case(cd_backend backend)
{
    handles_case c;
    case_open(&c, backend);
    double diag = 2 * sqrt(3.0); /* the icosphere's bounding box, about */
    for (int variant = 0; variant < 4; variant++) {
        cd_solver_options so;
        cd_solver_options_init(&so);
        if (variant == 1) so.laplacian = CD_LAPLACIAN_COTAN;
        if (variant == 2) so.exact = 1;
        if (variant == 3) so.weight = 0.25;
        cd_handle_binding *hb = NULL;
        cd_status st = cd_bind_handles(c.ctx, c.cage, c.p, c.n, c.handles, 6, &so, &hb);
        if (st == CD_ERR_DEVICE) {
            test_skip(cd_last_error(c.ctx));
            break;
        }
        CHECK(st == CD_OK);
        if (!hb) break;
        CHECK(cd_handle_binding_point_count(hb) == c.n);
        CHECK(cd_handle_binding_handle_count(hb) == 6);
        double e = pose_vs_dense(&c, &so, hb);
        if (e >= 1e-5 * diag) fprintf(stderr, "    solver variant %d: %g\n", variant, e);
        CHECK(e < 1e-5 * diag);
        cd_handle_binding_destroy(hb);
    }
    case_close(&c);
}

static void test_handles_opencl(void) { solvers_case(CD_BACKEND_OPENCL); }
static void test_handles_reference(void) { solvers_case(CD_BACKEND_REFERENCE); }

static void test_handles_refusals(void)
{
    handles_case c;
    case_open(&c, CD_BACKEND_REFERENCE);
    cd_solver_options so;
    cd_solver_options_init(&so);
    so.method = CD_METHOD_ARAP;
    cd_handle_binding *hb = NULL;
    CHECK(cd_bind_handles(c.ctx, c.cage, c.p, c.n, c.handles, 6, &so, &hb) == CD_ERR_ARGUMENT);
    CHECK(strstr(cd_last_error(c.ctx), "ARAP") != NULL);
    CHECK(hb == NULL);
    int32_t repeated[6] = {0, 5, 5, 30, 41, 60};
    CHECK(cd_bind_handles(c.ctx, c.cage, c.p, c.n, repeated, 6, NULL, &hb) == CD_ERR_INPUT);
    CHECK(cd_bind_handles(c.ctx, c.cage, c.p, 0, c.handles, 6, NULL, &hb) == CD_ERR_ARGUMENT);
    CHECK(cd_bind_handles(c.ctx, c.cage, c.p, c.n, c.handles, 6, NULL, &hb) == CD_OK);
    double *out = malloc(sizeof(double) * 3 * (size_t)c.n);
    int32_t other[6] = {0, 5, 17, 30, 41, 61};
    CHECK(cd_handle_binding_pose(c.ctx, hb, other, c.targets, 6, out, 3 * (size_t)c.n) == CD_ERR_INPUT);
    CHECK(strstr(cd_last_error(c.ctx), "cage vertex 61") != NULL);
    CHECK(cd_handle_binding_pose(c.ctx, hb, c.handles, c.targets, 5, out, 3 * (size_t)c.n) == CD_ERR_INPUT);
    CHECK(strstr(cd_last_error(c.ctx), "5 targets") != NULL);
    int32_t twice[6] = {0, 5, 17, 30, 41, 0};
    CHECK(cd_handle_binding_pose(c.ctx, hb, twice, c.targets, 6, out, 3 * (size_t)c.n) == CD_ERR_INPUT);
    CHECK(cd_handle_binding_pose(c.ctx, hb, c.handles, c.targets, 6, out, 3 * (size_t)c.n - 1) == CD_ERR_ARGUMENT);
    double bad[18];
    memcpy(bad, c.targets, sizeof bad);
    bad[4] = NAN;
    CHECK(cd_handle_binding_pose(c.ctx, hb, c.handles, bad, 6, out, 3 * (size_t)c.n) == CD_ERR_INPUT);
    free(out);
    cd_handle_binding_destroy(hb);
    case_close(&c);
}

static void test_handles_file(void)
{
    handles_case c;
    case_open(&c, CD_BACKEND_REFERENCE);
    cd_handle_binding *hb = NULL, *back = NULL;
    CHECK(cd_bind_handles(c.ctx, c.cage, c.p, c.n, c.handles, 6, NULL, &hb) == CD_OK);
    int32_t tris[3] = {0, 1, 2};
    CHECK(cd_handle_binding_set_triangles(c.ctx, hb, tris, 1) == CD_OK);
    char path[1024], wpath[1024];
    snprintf(path, sizeof path, "%s/handles.cgb", test_tmpdir());
    snprintf(wpath, sizeof wpath, "%s/weights.cgb", test_tmpdir());
    CHECK(cd_handle_binding_save(c.ctx, hb, path) == CD_OK);
    cd_bind_kind kind = 0;
    CHECK(cd_bind_file_kind(c.ctx, path, &kind) == CD_OK && kind == CD_BIND_KIND_HANDLES);
    CHECK(cd_handle_binding_load(c.ctx, path, &back) == CD_OK);
    size_t n3 = 3 * (size_t)c.n;
    double *a = malloc(sizeof(double) * n3), *b = malloc(sizeof(double) * n3);
    CHECK(cd_handle_binding_pose(c.ctx, hb, c.handles, c.targets, 6, a, n3) == CD_OK);
    CHECK(back && cd_handle_binding_pose(c.ctx, back, c.handles, c.targets, 6, b, n3) == CD_OK);
    CHECK(memcmp(a, b, sizeof(double) * n3) == 0);
    int64_t nt = 0;
    CHECK(cd_handle_binding_triangles(back, &nt) && nt == 1);
    /* a weight loader refuses it by name, and the handle loader refuses weights */
    cd_binding *wb = NULL;
    CHECK(cd_binding_load(c.ctx, path, &wb) == CD_ERR_INPUT);
    CHECK(strstr(cd_last_error(c.ctx), "handle-space") != NULL);
    cd_context_options big;
    cd_context_options_init(&big);
    cd_context *dctx;
    CHECK(cd_context_create(&big, &dctx, NULL, 0) == CD_OK);
    CHECK(cd_bind(dctx, c.cage, c.p, 100, &wb) == CD_OK);
    CHECK(cd_binding_save(dctx, wb, wpath) == CD_OK);
    CHECK(cd_bind_file_kind(c.ctx, wpath, &kind) == CD_OK && kind == CD_BIND_KIND_WEIGHTS);
    cd_handle_binding *no = NULL;
    CHECK(cd_handle_binding_load(c.ctx, wpath, &no) == CD_ERR_INPUT && no == NULL);
    CHECK(strstr(cd_last_error(c.ctx), "holds weights") != NULL);
    /* a flipped byte in the responses, and a truncated file */
    FILE *f = fopen(path, "r+b");
    CHECK(f != NULL);
    if (f) {
        fseek(f, -100, SEEK_END);
        fputc(0x5a, f);
        fclose(f);
    }
    CHECK(cd_handle_binding_load(c.ctx, path, &no) == CD_ERR_INPUT);
    CHECK(strstr(cd_last_error(c.ctx), "corrupted") != NULL);
    CHECK(truncate(path, 1000) == 0);
    CHECK(cd_handle_binding_load(c.ctx, path, &no) == CD_ERR_INPUT);
    CHECK(strstr(cd_last_error(c.ctx), "truncated") != NULL);
    free(a);
    free(b);
    cd_binding_destroy(wb);
    cd_context_destroy(dctx);
    cd_handle_binding_destroy(hb);
    cd_handle_binding_destroy(back);
    case_close(&c);
}

static uint64_t fnv_payload(const unsigned char *p, size_t len)
{
    uint64_t h = 0xcbf29ce484222325ull;
    for (size_t i = 0; i < len; i += 8) {
        uint64_t w = 0;
        for (int k = 7; k >= 0; k--) w = (w << 8) | (i + (size_t)k < len ? p[i + (size_t)k] : 0);
        h = (h ^ w) * 0x100000001b3ull;
    }
    return h;
}

/* Writes buf with a recomputed checksum and loads it: the status, and the message in msg. */
static cd_status load_forged(cd_context *ctx, const char *path, unsigned char *buf, size_t size, char *msg, size_t cap)
{
    uint64_t h = fnv_payload(buf + 64, size - 64);
    for (int k = 0; k < 8; k++) buf[48 + k] = (unsigned char)(h >> (8 * k));
    FILE *f = fopen(path, "wb");
    CHECK(f != NULL && fwrite(buf, 1, size, f) == size);
    if (f) fclose(f);
    cd_handle_binding *hb = (cd_handle_binding *)&hb;
    cd_status st = cd_handle_binding_load(ctx, path, &hb);
    snprintf(msg, cap, "%s", st == CD_OK ? "" : cd_last_error(ctx));
    CHECK((st == CD_OK) == (hb != NULL));
    if (st == CD_OK) cd_handle_binding_destroy(hb);
    return st;
}

/* Fields behind a valid checksum that no writer makes are refused, naming them (the fuzzer found an
 * exact flag of 5 accepted as 1, so that the binding saved back differently). */
static void test_handles_file_forged(void)
{
    handles_case c;
    case_open(&c, CD_BACKEND_REFERENCE);
    cd_handle_binding *hb = NULL;
    CHECK(cd_bind_handles(c.ctx, c.cage, c.p, c.n, c.handles, 6, NULL, &hb) == CD_OK);
    char path[1024], forged[1024], msg[2048];
    snprintf(path, sizeof path, "%s/forge.cgb", test_tmpdir());
    snprintf(forged, sizeof forged, "%s/forged.cgb", test_tmpdir());
    CHECK(cd_handle_binding_save(c.ctx, hb, path) == CD_OK);
    FILE *f = fopen(path, "rb");
    unsigned char *file = malloc(1 << 22), *buf = malloc(1 << 22);
    size_t size = f && file ? fread(file, 1, 1 << 22, f) : 0;
    if (f) fclose(f);
    CHECK(size > 64 && size < (1 << 22) && buf);
    /* the solver fields follow the rest cage, cage triangles, rest points and the 6 handles */
    size_t handles = 64 + 24 * (size_t)c.m.nv + 12 * (size_t)c.m.nt + 24 * (size_t)c.n, solver = handles + 4 * 6;
    struct {
        size_t at;
        int32_t value;
        const char *message;
    } cases[] = {
        {0, 0, NULL},
        {solver + 4, 1, NULL},
        {solver + 4, 2, "exact-handles flag 2 is neither 0 nor 1"},
        {solver + 4, -1, "exact-handles flag -1 is neither 0 nor 1"},
        {solver, 7, "unknown Laplacian code 7"},
        {handles + 4, c.handles[0], "handle 1 (cage vertex 0) is out of range or repeated"},
        {60, 3, "implausible counts"},
    };
    for (size_t k = 0; size && k < sizeof cases / sizeof cases[0]; k++) {
        memcpy(buf, file, size);
        if (cases[k].at) memcpy(buf + cases[k].at, &cases[k].value, 4);
        cd_status st = load_forged(c.ctx, forged, buf, size, msg, sizeof msg);
        if (!cases[k].message) {
            CHECK(st == CD_OK);
        } else {
            CHECK(st == CD_ERR_INPUT && strstr(msg, cases[k].message) && strstr(msg, forged));
            if (!strstr(msg, cases[k].message)) fprintf(stderr, "    case %zu: %s\n", k, msg);
        }
    }
    double weight = -1;
    memcpy(buf, file, size);
    memcpy(buf + solver + 8, &weight, sizeof weight);
    CHECK(load_forged(c.ctx, forged, buf, size, msg, sizeof msg) == CD_ERR_INPUT && strstr(msg, "handle weight -1"));
    free(file);
    free(buf);
    cd_handle_binding_destroy(hb);
    case_close(&c);
}

/* A pose big enough to be split over threads equals base + R d summed
 * here, and is the same to the bit on one thread and on several. */
static void test_handles_pose_threads(void)
{
    handles_case c;
    case_open(&c, CD_BACKEND_OPENCL);
    const int n = 70000; /* several pose slices */
    unsigned seed = 5;
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    for (int i = 0; i < 3 * n; i++) p[i] = geom_random(&seed, -0.7, 0.7);
    cd_handle_binding *hb = NULL;
    cd_status st = cd_bind_handles(c.ctx, c.cage, p, n, c.handles, 6, NULL, &hb);
    if (st == CD_ERR_DEVICE) test_skip(cd_last_error(c.ctx));
    else CHECK(st == CD_OK);
    size_t n3 = 3 * (size_t)n;
    double *one = malloc(sizeof(double) * n3), *many = malloc(sizeof(double) * n3);
    if (hb && one && many) {
        const char *old = getenv("POCL_MAX_PTHREAD_COUNT");
        char *saved = old ? strdup(old) : NULL;
        setenv("POCL_MAX_PTHREAD_COUNT", "1", 1);
        CHECK(cd_handle_binding_pose(c.ctx, hb, c.handles, c.targets, 6, one, n3) == CD_OK);
        setenv("POCL_MAX_PTHREAD_COUNT", "3", 1);
        CHECK(cd_handle_binding_pose(c.ctx, hb, c.handles, c.targets, 6, many, n3) == CD_OK);
        if (saved) setenv("POCL_MAX_PTHREAD_COUNT", saved, 1);
        else unsetenv("POCL_MAX_PTHREAD_COUNT");
        free(saved);
        CHECK(memcmp(one, many, sizeof(double) * n3) == 0);
        double d[18], worst = 0;
        for (int k = 0; k < 6; k++)
            for (int a = 0; a < 3; a++) d[3 * k + a] = c.targets[3 * k + a] - c.m.v[3 * c.handles[k] + a];
        CHECK(hb->layout == CD_HANDLE_LAYOUT_SEPARABLE);
        for (int i = 0; i < n && hb->layout == CD_HANDLE_LAYOUT_SEPARABLE; i++)
            for (int a = 0; a < 3; a++) {
                double x = hb->base[3 * i + a];
                for (int k = 0; k < 6; k++) x += (double)hb->response[6 * (size_t)i + k] * d[3 * k + a];
                worst = fmax(worst, fabs(x - many[3 * i + a]));
            }
        CHECK(worst < 1e-12);
    }
    free(one);
    free(many);
    free(p);
    cd_handle_binding_destroy(hb);
    case_close(&c);
}

void register_handles_tests(void)
{
    test_register("handles/opencl", test_handles_opencl);
    test_register("handles/reference", test_handles_reference);
    test_register("handles/refusals", test_handles_refusals);
    test_register("handles/file", test_handles_file);
    test_register("handles/file_forged", test_handles_file_forged);
    test_register("handles/pose_threads", test_handles_pose_threads);
}
