/* Bindings: bind files, memory checks, evaluation contract, API errors. */
#include "cagedeform.h"
#include "geometry.h"
#include "test.h"
#include "bind/binding.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static cd_context *make_context(cd_backend backend, cd_precision precision)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    o.precision = precision;
    cd_context *ctx = NULL;
    cd_context_create(&o, &ctx, NULL, 0);
    return ctx;
}

static double *random_points(int n, double r, unsigned seed)
{
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    for (int i = 0; i < 3 * n; i++) p[i] = geom_random(&seed, -r, r);
    return p;
}

static char *tmp_path(const char *name)
{
    static char buf[4][512];
    static int k;
    char *p = buf[k++ % 4];
    snprintf(p, 512, "%s/%s", test_tmpdir(), name);
    return p;
}

static void test_bindfile_round_trip(void)
{
    test_mesh m = geom_icosphere(1);
    cd_context *ctx = make_context(CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE);
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double *p = random_points(37, 0.5, 7);
    cd_binding *b, *c = NULL, *d = NULL;
    CHECK(cd_bind(ctx, cage, p, 37, &b) == CD_OK);
    int32_t tris[] = {0, 1, 2, 3, 4, 5};
    CHECK(cd_binding_set_triangles(ctx, b, tris, 2) == CD_OK);
    const char *path = tmp_path("a.cgb");
    CHECK(cd_binding_save(ctx, b, path) == CD_OK);
    CHECK(test_file_size(path) == (long)cd_binding_serialized_size(b));
    CHECK(cd_binding_load(ctx, path, &c) == CD_OK);
    size_t size = (size_t)cd_binding_serialized_size(b);
    unsigned char *buf = malloc(size), *buf2 = malloc(size);
    CHECK(cd_binding_serialize(ctx, b, buf, size) == CD_OK);
    CHECK(cd_binding_serialize(ctx, b, buf2, size - 1) == CD_ERR_ARGUMENT);
    CHECK(cd_binding_deserialize(ctx, buf, size, &d) == CD_OK);
    FILE *f = fopen(path, "rb");
    CHECK(f && fread(buf2, 1, size, f) == size);
    if (f) fclose(f);
    CHECK(memcmp(buf, buf2, size) == 0); /* memory and file forms are the same bytes */
    if (c && d) {
        CHECK(cd_binding_point_count(c) == 37 && cd_binding_cage_vertex_count(c) == m.nv);
        CHECK(cd_binding_precision(c) == CD_PRECISION_DOUBLE);
        int64_t nt = 0;
        const int32_t *t2 = cd_binding_triangles(c, &nt);
        CHECK(nt == 2 && t2 && memcmp(t2, tris, sizeof tris) == 0);
        double *r1 = malloc(sizeof(double) * (size_t)m.nv), *r2 = malloc(sizeof(double) * (size_t)m.nv);
        int same = 1;
        for (int i = 0; i < 37; i++) {
            cd_binding_weights(NULL, b, i, r1, (size_t)m.nv);
            cd_binding_weights(NULL, c, i, r2, (size_t)m.nv);
            same &= memcmp(r1, r2, sizeof(double) * (size_t)m.nv) == 0;
            cd_binding_weights(NULL, d, i, r2, (size_t)m.nv);
            same &= memcmp(r1, r2, sizeof(double) * (size_t)m.nv) == 0;
        }
        CHECK(same);
        CHECK(memcmp(cd_binding_rest_points(c), p, sizeof(double) * 111) == 0);
        free(r1);
        free(r2);
    }
    free(buf);
    free(buf2);
    free(p);
    cd_binding_destroy(b);
    cd_binding_destroy(c);
    cd_binding_destroy(d);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
}

/* Writes a copy of src with one change, then expects load to fail with want. */
static void expect_bad_file(const unsigned char *bytes, size_t size, const char *want)
{
    const char *path = tmp_path("bad.cgb");
    FILE *f = fopen(path, "wb");
    CHECK(f != NULL);
    if (!f) return;
    fwrite(bytes, 1, size, f);
    fclose(f);
    cd_context *ctx = make_context(CD_BACKEND_REFERENCE, CD_PRECISION_SINGLE);
    cd_binding *b = (cd_binding *)1;
    cd_status st = cd_binding_load(ctx, path, &b);
    CHECK(st == CD_ERR_INPUT || st == CD_ERR_IO);
    CHECK(b == NULL);
    int found = strstr(cd_last_error(ctx), want) != NULL;
    if (!found) fprintf(stderr, "    message '%s' lacks '%s'\n", cd_last_error(ctx), want);
    CHECK(found);
    cd_binding *d = (cd_binding *)1;
    st = cd_binding_deserialize(ctx, bytes, size, &d);
    CHECK(st == CD_ERR_INPUT || st == CD_ERR_IO);
    CHECK(d == NULL);
    cd_context_destroy(ctx);
}

static void test_bindfile_refusals(void)
{
    test_mesh m = geom_cube();
    cd_context *ctx = make_context(CD_BACKEND_REFERENCE, CD_PRECISION_SINGLE);
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double *p = random_points(20, 0.9, 3);
    cd_binding *b;
    CHECK(cd_bind(ctx, cage, p, 20, &b) == CD_OK);
    size_t size = (size_t)cd_binding_serialized_size(b);
    unsigned char *good = malloc(size), *bad = malloc(size + 8);
    CHECK(cd_binding_serialize(ctx, b, good, size) == CD_OK);
    memcpy(bad, good, size);
    expect_bad_file(bad, size - 5, "truncated");
    expect_bad_file(bad, 10, "truncated");
    expect_bad_file((const unsigned char *)"v 1 2 3\n", 8, "not a cagedeform bind file");
    bad[size / 2] ^= 0x10;
    expect_bad_file(bad, size, "corrupted");
    memcpy(bad, good, size);
    bad[8] = 9; /* version */
    expect_bad_file(bad, size, "version 9");
    memcpy(bad, good, size);
    memset(bad + 16, 0x7f, 8); /* absurd point count */
    expect_bad_file(bad, size, "implausible");
    memcpy(bad, good, size);
    bad[6] = '\n'; /* CR LF mangled */
    expect_bad_file(bad, size, "text mode");
    memcpy(bad, good, size);
    memset(bad + size, 0, 8);
    expect_bad_file(bad, size + 8, "trailing");
    expect_bad_file((const unsigned char *)"", 0, "not a cagedeform bind file");
    cd_binding *none = (cd_binding *)1;
    CHECK(cd_binding_load(ctx, tmp_path("does-not-exist.cgb"), &none) == CD_ERR_IO);
    CHECK(none == NULL && strstr(cd_last_error(ctx), "does-not-exist.cgb"));
    /* a save into a missing directory fails and leaves nothing */
    CHECK(cd_binding_save(ctx, b, tmp_path("no/such/dir/x.cgb")) == CD_ERR_IO);
    free(good);
    free(bad);
    free(p);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
}

static void test_memory_limit(void)
{
    test_mesh m = geom_cube();
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = CD_BACKEND_REFERENCE;
    o.memory_limit = 1000; /* bytes */
    cd_context *ctx;
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double *p = random_points(1000, 0.5, 1);
    cd_binding *b = (cd_binding *)1;
    CHECK(cd_bind(ctx, cage, p, 1000, &b) == CD_ERR_MEMORY);
    CHECK(b == NULL);
    CHECK(strstr(cd_last_error(ctx), "GiB") && strstr(cd_last_error(ctx), "1000 points x 8 cage vertices"));
    CHECK(cd_binding_bytes(1000, 8, CD_PRECISION_SINGLE) == 1008 * 8 * 4);
    /* 134k vertices in an 11k-triangle cage (5634 vertices): about 3 GB in float */
    CHECK(cd_binding_bytes(134345, 5634, CD_PRECISION_SINGLE) > 3000000000ull);
    free(p);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
}

/* Both evaluators agree on a binding from either backend; displacement form. */
static void test_evaluators_agree(void)
{
    test_mesh m = geom_icosphere(2);
    int n = 1000;
    double *p = random_points(n, 0.55, 11);
    double *cage2 = malloc(sizeof(double) * 3 * (size_t)m.nv);
    unsigned s = 5;
    for (int i = 0; i < 3 * m.nv; i++) cage2[i] = m.v[i] + geom_random(&s, -0.2, 0.2);
    double *o1 = malloc(sizeof(double) * 3 * (size_t)n), *o2 = malloc(sizeof(double) * 3 * (size_t)n);
    float *of = malloc(sizeof(float) * 3 * (size_t)n);
    cd_context *ref = make_context(CD_BACKEND_REFERENCE, CD_PRECISION_SINGLE);
    cd_context *ocl = make_context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE);
    cd_cage *cage;
    CHECK(cd_cage_create(ref, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    cd_binding *b = NULL;
    cd_status st = cd_bind(ocl, cage, p, n, &b);
    if (st == CD_ERR_DEVICE) {
        test_skip(cd_last_error(ocl));
    } else {
        CHECK(st == CD_OK);
        CHECK(cd_evaluate(ref, b, cage2, CAGE_LEN(b), o1, 3 * (size_t)n) == CD_OK);
        CHECK(cd_evaluate(ocl, b, cage2, CAGE_LEN(b), o2, 3 * (size_t)n) == CD_OK);
        CHECK(cd_evaluate_f(ocl, b, cage2, CAGE_LEN(b), of, 3 * (size_t)n) == CD_OK);
        double e = 0, ef = 0;
        for (int i = 0; i < 3 * n; i++) {
            e = fmax(e, fabs(o1[i] - o2[i]));
            ef = fmax(ef, fabs(o1[i] - of[i]));
        }
        CHECK(e < 1e-5);
        CHECK(ef < 1e-5);
        /* displacement form: a cage moved by 1e-6 moves points by ~1e-6, with float
         * error relative to the displacement, not to the coordinates */
        for (int i = 0; i < 3 * m.nv; i++) cage2[i] = m.v[i] + 1e-6 * (i % 3 == 0);
        CHECK(cd_evaluate(ocl, b, cage2, CAGE_LEN(b), o2, 3 * (size_t)n) == CD_OK);
        double worst = 0;
        for (int i = 0; i < n; i++) {
            worst = fmax(worst, fabs((o2[3 * i] - p[3 * i]) - 1e-6));
            worst = fmax(worst, fabs(o2[3 * i + 1] - p[3 * i + 1]));
        }
        CHECK(worst < 1e-11);
        CHECK(cd_evaluate(ocl, b, cage2, CAGE_LEN(b), o2, 3 * (size_t)n - 1) == CD_ERR_ARGUMENT);
        cage2[5] = NAN;
        CHECK(cd_evaluate(ocl, b, cage2, CAGE_LEN(b), o2, 3 * (size_t)n) == CD_ERR_INPUT);
    }
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ref);
    cd_context_destroy(ocl);
    free(p);
    free(cage2);
    free(o1);
    free(o2);
    free(of);
    geom_free(&m);
}

static void test_check_cage(void)
{
    test_mesh m = geom_cube();
    cd_context *ctx = make_context(CD_BACKEND_REFERENCE, CD_PRECISION_SINGLE);
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double p[3] = {0.1, 0.2, 0.3};
    cd_binding *b;
    CHECK(cd_bind(ctx, cage, p, 1, &b) == CD_OK);
    CHECK(cd_binding_check_cage(ctx, b, m.v, 8, m.t, 12) == CD_OK);
    CHECK(cd_binding_check_cage(ctx, b, m.v, 7, m.t, 12) == CD_ERR_INPUT);
    CHECK(strstr(cd_last_error(ctx), "7 vertices") != NULL);
    CHECK(cd_binding_check_cage(ctx, b, m.v, 8, m.t, 11) == CD_ERR_INPUT);
    int32_t t[36];
    memcpy(t, m.t, sizeof t);
    t[3 * 7] = m.t[3 * 7 + 1];
    t[3 * 7 + 1] = m.t[3 * 7];
    CHECK(cd_binding_check_cage(ctx, b, m.v, 8, t, 12) == CD_ERR_INPUT);
    CHECK(strstr(cd_last_error(ctx), "triangle 7 ") != NULL);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
}

/* A reference context reporting to fn(user). */
static cd_context *progress_context(cd_progress_fn fn, void *user)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = CD_BACKEND_REFERENCE;
    o.progress = fn;
    o.progress_user = user;
    cd_context *ctx = NULL;
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
    return ctx;
}

static int cancel_at_half(void *user, const char *what, double fraction)
{
    (void)what;
    (*(int *)user)++;
    return fraction > 0.5;
}

static void test_progress_and_cancel(void)
{
    test_mesh m = geom_cube();
    int calls = 0;
    cd_context *ctx = progress_context(cancel_at_half, &calls);
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double *p = random_points(5000, 0.5, 2);
    cd_binding *b = (cd_binding *)1;
    CHECK(cd_bind(ctx, cage, p, 5000, &b) == CD_ERR_CANCELLED);
    CHECK(b == NULL && calls > 1);
    free(p);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
}

/* A cancel asked for at the last moment, after the payload is written (the
 * progress report before the commit), leaves no file: the bind used to
 * commit what it had written. */
static int cancel_when_saving(void *user, const char *what, double fraction)
{
    (void)what, (void)fraction;
    return *(int *)user;
}

static void test_cancel_before_commit(void)
{
    test_mesh m = geom_cube();
    int cancel = 0;
    cd_context *ctx = progress_context(cancel_when_saving, &cancel);
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double *p = random_points(100, 0.5, 2);
    cd_binding *b = NULL;
    CHECK(cd_bind(ctx, cage, p, 100, &b) == CD_OK);
    cancel = 1; /* from the save's one report on: the whole payload is written first */
    const char *path = tmp_path("cancelled.cgb");
    CHECK(cd_binding_save(ctx, b, path) == CD_ERR_CANCELLED);
    CHECK(test_file_size(path) < 0);
    CHECK(cd_bind_save_streamed(ctx, cage, p, 100, NULL, 0, path, NULL) == CD_ERR_CANCELLED);
    CHECK(test_file_size(path) < 0);
    cancel = 0;
    CHECK(cd_binding_save(ctx, b, path) == CD_OK && test_file_size(path) > 0);
    remove(path);
    free(p);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
}

static void test_api_errors(void)
{
    cd_context *ctx = NULL;
    char err[256];
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = (cd_backend)7;
    CHECK(cd_context_create(&o, &ctx, err, sizeof err) == CD_ERR_ARGUMENT && ctx == NULL && err[0]);
    CHECK(cd_context_create(NULL, NULL, err, sizeof err) == CD_ERR_ARGUMENT);
    CHECK(cd_context_create(NULL, &ctx, NULL, 0) == CD_OK);
    cd_binding *b = (cd_binding *)1;
    CHECK(cd_bind(ctx, NULL, NULL, 1, &b) == CD_ERR_ARGUMENT && b == NULL);
    CHECK(strlen(cd_last_error(ctx)) > 0);
    test_mesh m = geom_cube();
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double p[3] = {0, 0, NAN};
    CHECK(cd_bind(ctx, cage, p, 1, &b) == CD_ERR_INPUT && b == NULL);
    CHECK(cd_bind(ctx, cage, p, 0, &b) == CD_ERR_ARGUMENT);
    CHECK(cd_evaluate(ctx, NULL, m.v, CAGE_LEN(NULL), NULL, 0) == CD_ERR_ARGUMENT);
    CHECK(strcmp(cd_status_name(CD_ERR_INPUT), "bad input") == 0);
    CHECK(cd_version()[0] == '0' + CAGEDEFORM_VERSION_MAJOR);
    cd_binding_destroy(NULL);
    cd_cage_destroy(NULL);
    cd_context_destroy(NULL);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
}

/* Sum of point i's weights. */
static double weight_sum(cd_context *ctx, const cd_binding *b, int64_t i, int32_t m)
{
    double *w = malloc(sizeof(double) * (size_t)m), sum = 0;
    CHECK(cd_binding_weights(ctx, b, i, w, (size_t)m) == CD_OK);
    for (int32_t v = 0; v < m; v++) sum += w[v];
    free(w);
    return sum;
}

static int discard_tile(void *user, const cd_stream_block *block)
{
    (void)user, (void)block;
    return 0;
}

/* Points far outside: up to the precision's limit (cage diagonals from the
 * cage's centre) bound with weights that still add up to 1; beyond it, and
 * at 1e200 (where the double formula overflows: NaN weights had been
 * written), refused naming the point, by cd_bind, cd_bind_f and the
 * streamed calls.  A small cage far from the origin does not trip it. */
static void test_far_points(void)
{
    test_mesh cage = geom_icosphere(1); /* radius 1: diagonal 2 sqrt 3 */
    const double diag = 2 * sqrt(3.0);
    const cd_backend backends[3] = {CD_BACKEND_REFERENCE, CD_BACKEND_OPENCL, CD_BACKEND_OPENCL};
    const cd_precision precisions[3] = {CD_PRECISION_DOUBLE, CD_PRECISION_SINGLE, CD_PRECISION_DOUBLE};
    int ran = 0;
    for (int k = 0; k < 3; k++) {
        cd_context *ctx = make_context(backends[k], precisions[k]);
        cd_cage *c = NULL;
        if (!ctx || cd_cage_create(ctx, cage.v, cage.nv, cage.t, cage.nt, &c, NULL) != CD_OK) {
            cd_context_destroy(ctx);
            continue;
        }
        ran++;
        const double limit = precisions[k] == CD_PRECISION_DOUBLE ? CD_FAR_POINT_LIMIT_DOUBLE
                                                                  : CD_FAR_POINT_LIMIT_SINGLE;
        const double tolerance = 2e-3; /* the header: about 1e-3 up to the limit */
        /* inside, at 0.9 of the limit along x, then along a diagonal direction (max-norm 0.9 limit) */
        double p[9] = {0.1, 0.2, 0.3, 0.9 * limit * diag, 0.1, 0.2, 0, 0, 0};
        for (int j = 0; j < 3; j++) p[6 + j] = (j == 1 ? -0.9 : 0.9) * limit * diag;
        cd_binding *b = NULL;
        CHECK(cd_bind(ctx, c, p, 3, &b) == CD_OK);
        if (b)
            for (int i = 0; i < 3; i++) {
                const double sum = weight_sum(ctx, b, i, cage.nv);
                if (!(fabs(sum - 1) <= tolerance))
                    fprintf(stderr, "    context %d point %d: weights add up to %.9g\n", k, i, sum);
                CHECK(fabs(sum - 1) <= tolerance);
            }
        cd_binding_destroy(b);
        /* beyond: the point named, nothing made */
        const double beyond[3][3] = {{0.1, 0.2, 0.3}, {0.5, -1.01 * limit * diag, 0}, {1e200, 0, 0}};
        for (int f = 1; f < 3; f++) {
            double q[6] = {0.1, 0.2, 0.3};
            memcpy(q + 3, beyond[f], sizeof beyond[f]);
            float qf[6];
            for (int j = 0; j < 6; j++) qf[j] = (float)q[j];
            b = (cd_binding *)1;
            CHECK(cd_bind(ctx, c, q, 2, &b) == CD_ERR_INPUT && b == NULL);
            CHECK(strstr(cd_last_error(ctx), "point 1 ") && strstr(cd_last_error(ctx), "cage diagonals"));
            if (f == 1) { /* float points: 1e200 does not fit a float */
                b = (cd_binding *)1;
                CHECK(cd_bind_f(ctx, c, qf, 2, &b) == CD_ERR_INPUT && b == NULL);
            }
            CHECK(cd_evaluate_streamed(ctx, c, q, 2, 1, cage.v, 3 * (size_t)cage.nv, 0, discard_tile, NULL) ==
                  CD_ERR_INPUT);
            CHECK(strstr(cd_last_error(ctx), "point 1 ") != NULL);
            const char *path = tmp_path("far.cgb");
            remove(path);
            CHECK(cd_bind_save_streamed(ctx, c, q, 2, NULL, 0, path, NULL) == CD_ERR_INPUT);
            FILE *left = fopen(path, "rb");
            CHECK(left == NULL); /* nothing half-written */
            if (left) fclose(left);
        }
        cd_cage_destroy(c);
        /* the same cage 1e9 from the origin, points around it: bound */
        double *far_cage = malloc(sizeof(double) * 3 * (size_t)cage.nv);
        for (int i = 0; i < 3 * cage.nv; i++) far_cage[i] = cage.v[i] + (i % 3 == 0 ? 1e9 : 0);
        CHECK(cd_cage_create(ctx, far_cage, cage.nv, cage.t, cage.nt, &c, NULL) == CD_OK);
        const double near_it[6] = {1e9 + 0.1, 0.2, 0.3, 1e9 - 5, 3, 1};
        CHECK(cd_bind(ctx, c, near_it, 2, &b) == CD_OK);
        cd_binding_destroy(b);
        cd_cage_destroy(c);
        free(far_cage);
        cd_context_destroy(ctx);
    }
    CHECK(ran >= 1);
    geom_free(&cage);
}

/* Every coordinate is checked as the points are copied into the binding
 * (the copy runs four chains and a tail): a NaN, an infinity or a far value
 * in any of 5 points' 15 values is refused naming its point, in double and
 * in float; the same points without it bind. */
static void test_every_value_checked(void)
{
    test_mesh cage = geom_icosphere(1);
    cd_context *ctx = make_context(CD_BACKEND_REFERENCE, CD_PRECISION_SINGLE);
    cd_cage *c = NULL;
    CHECK(ctx && cd_cage_create(ctx, cage.v, cage.nv, cage.t, cage.nt, &c, NULL) == CD_OK);
    if (!c) {
        cd_context_destroy(ctx);
        geom_free(&cage);
        return;
    }
    enum { N = 5 };
    const double bad[3] = {NAN, -INFINITY, -10 * CD_FAR_POINT_LIMIT_SINGLE * 2 * sqrt(3.0)};
    double p[3 * N];
    float pf[3 * N];
    for (int i = 0; i < 3 * N; i++) p[i] = 0.05 * (i % 7) - 0.1, pf[i] = (float)p[i];
    cd_binding *b = NULL;
    CHECK(cd_bind(ctx, c, p, N, &b) == CD_OK);
    cd_binding_destroy(b);
    for (int i = 0; i < 3 * N; i++)
        for (int k = 0; k < 3; k++) {
            char point[32];
            snprintf(point, sizeof point, "point %d ", i / 3);
            const double keep = p[i];
            p[i] = bad[k], pf[i] = (float)bad[k];
            b = (cd_binding *)1;
            CHECK(cd_bind(ctx, c, p, N, &b) == CD_ERR_INPUT && b == NULL);
            CHECK(strstr(cd_last_error(ctx), point) != NULL);
            b = (cd_binding *)1;
            CHECK(cd_bind_f(ctx, c, pf, N, &b) == CD_ERR_INPUT && b == NULL);
            CHECK(strstr(cd_last_error(ctx), point) != NULL);
            p[i] = keep, pf[i] = (float)keep;
        }
    cd_cage_destroy(c);
    cd_context_destroy(ctx);
    geom_free(&cage);
}

/* The points' copy and check in its vector variants (cd_copy_points_on 1
 * and 2) and its scalar loop: the same copy, the same largest |value| and
 * the same verdict, for lengths around the vectors' and a NaN, an infinity
 * or the largest value at every position. */
static void test_point_copy_variants(void)
{
    enum { MAX = 3 * 14 };
    double in[MAX], out[3][MAX];
    unsigned s = 29;
    int differ = 0, cases = 0;
    for (int n = 1; 3 * n <= MAX; n++)
        for (int at = -1; at < 3 * n; at++)
            for (int kind = 0; kind < 3; kind++) {
                for (int i = 0; i < 3 * n; i++) in[i] = geom_random(&s, -2, 2);
                if (at >= 0) in[at] = kind == 0 ? NAN : kind == 1 ? -INFINITY : -7.5;
                int ok[3];
                double largest[3];
                for (int isa = 0; isa < 3; isa++)
                    ok[isa] = cd_copy_points_on(isa, NULL, out[isa], in, NULL, n, &largest[isa]);
                for (int isa = 1; isa < 3; isa++)
                    differ += ok[isa] != ok[0] || (ok[0] && (largest[isa] != largest[0] ||
                                                             memcmp(out[isa], out[0], sizeof(double) * 3 * (size_t)n)));
                cases++;
                differ += ok[0] != !(at >= 0 && kind < 2) || (ok[0] && at >= 0 && largest[0] != 7.5);
            }
    fprintf(stderr, "    %d copies, %d differ from the scalar loop or the expected verdict\n", cases, differ);
    CHECK(cases > 900 && differ == 0);
}

void register_binding_tests(void)
{
    test_register("binding/bindfile_round_trip", test_bindfile_round_trip);
    test_register("binding/bindfile_refusals", test_bindfile_refusals);
    test_register("binding/memory_limit", test_memory_limit);
    test_register("binding/evaluators_agree", test_evaluators_agree);
    test_register("binding/check_cage", test_check_cage);
    test_register("binding/progress_and_cancel", test_progress_and_cancel);
    test_register("binding/cancel_before_commit", test_cancel_before_commit);
    test_register("binding/api_errors", test_api_errors);
    test_register("binding/far_points", test_far_points);
    test_register("binding/every_value_checked", test_every_value_checked);
    test_register("binding/point_copy_variants", test_point_copy_variants);
}
