/* Streamed evaluation equals the dense bind + evaluation, tile by tile. */
#include "cagedeform.h"
#include "geometry.h"
#include "test.h"
#include <stdlib.h>
#include <string.h>

typedef struct collect {
    float *f; /* frames x n x 3 */
    double *d;
    int64_t n;
    int32_t frames;
    unsigned char *seen; /* per point and frame: deliveries */
    int blocks;
    int fail_at; /* block number at which to stop (0: never) */
} collect;

static int collect_block(void *user, const cd_stream_block *b)
{
    collect *c = user;
    c->blocks++;
    if (c->fail_at && c->blocks == c->fail_at) return 1;
    for (int32_t f = 0; f < b->frame_count; f++)
        for (int64_t p = 0; p < b->point_count; p++) {
            size_t src = ((size_t)f * (size_t)b->point_count + (size_t)p) * 3;
            size_t dst = ((size_t)(b->first_frame + f) * (size_t)c->n + (size_t)(b->first_point + p)) * 3;
            for (int k = 0; k < 3; k++) {
                if (b->positions) c->f[dst + k] = b->positions[src + k];
                if (b->positions_d) c->d[dst + k] = b->positions_d[src + k];
            }
            c->seen[(size_t)(b->first_frame + f) * (size_t)c->n + (size_t)(b->first_point + p)]++;
        }
    return 0;
}

static void stream_case(cd_backend backend, cd_precision precision)
{
    test_mesh m = geom_icosphere(2);
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    o.precision = precision;
    o.memory_limit = 200000; /* small tiles: several tiles, a partial last one */
    cd_context *ctx;
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    int n = 3001, frames = 11;
    unsigned s = 5;
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    for (int i = 0; i < 3 * n; i++) p[i] = geom_random(&s, -0.9, 0.9);
    memcpy(p, m.v, sizeof(double) * 3 * 4); /* a few points on cage vertices: the careful path */
    double *cages = malloc(sizeof(double) * 3 * (size_t)m.nv * (size_t)frames);
    for (int f = 0; f < frames; f++)
        for (int i = 0; i < 3 * m.nv; i++)
            cages[(size_t)f * 3 * (size_t)m.nv + (size_t)i] = m.v[i] * (1 + 0.03 * f) + geom_random(&s, -0.1, 0.1);
    const size_t CLEN = 3 * (size_t)m.nv * (size_t)frames;
    CHECK(cd_stream_tile_points(ctx, n, m.nv) < n);
    collect c = {0};
    c.n = n;
    c.frames = frames;
    c.f = calloc((size_t)frames * 3 * (size_t)n, sizeof(float));
    c.d = calloc((size_t)frames * 3 * (size_t)n, sizeof(double));
    c.seen = calloc((size_t)frames * (size_t)n, 1);
    cd_status st = cd_evaluate_streamed(ctx, cage, p, n, frames, cages, CLEN, 0, collect_block, &c);
    if (st == CD_ERR_DEVICE) {
        test_skip(cd_last_error(ctx));
        goto out;
    }
    CHECK(st == CD_OK);
    CHECK(c.blocks > 1);
    int once = 1;
    for (size_t i = 0; i < (size_t)frames * (size_t)n; i++) once &= c.seen[i] == 1;
    CHECK(once);
    /* the dense path: same weights, same products */
    cd_context_options big = o;
    big.memory_limit = 0;
    cd_context *dctx;
    CHECK(cd_context_create(&big, &dctx, NULL, 0) == CD_OK);
    cd_binding *b = NULL;
    CHECK(cd_bind(dctx, cage, p, n, &b) == CD_OK);
    float *dense = malloc(sizeof(float) * 3 * (size_t)n * (size_t)frames);
    CHECK(cd_evaluate_batch(dctx, b, frames, cages, CLEN, dense, 3 * (size_t)n * (size_t)frames) == CD_OK);
    double e = 0;
    for (size_t i = 0; i < 3 * (size_t)n * (size_t)frames; i++) e = fmax(e, fabs(dense[i] - c.f[i]));
    CHECK(e <= 1e-6);
    /* double output equals cd_evaluate */
    memset(c.seen, 0, (size_t)frames * (size_t)n);
    CHECK(cd_evaluate_streamed(ctx, cage, p, n, 2, cages, CLEN, 1, collect_block, &c) == CD_OK);
    double *one = malloc(sizeof(double) * 3 * (size_t)n);
    e = 0;
    for (int f = 0; f < 2; f++) {
        const double *cf = cages + (size_t)f * 3 * (size_t)m.nv;
        CHECK(cd_evaluate(dctx, b, cf, 3 * (size_t)m.nv, one, 3 * (size_t)n) == CD_OK);
        for (int i = 0; i < 3 * n; i++) e = fmax(e, fabs(one[i] - c.d[(size_t)f * 3 * (size_t)n + (size_t)i]));
    }
    CHECK(e <= 1e-12);
    /* a sink that stops, and bad arguments */
    c.blocks = 0;
    c.fail_at = 2;
    CHECK(cd_evaluate_streamed(ctx, cage, p, n, frames, cages, CLEN, 0, collect_block, &c) == CD_ERR_IO);
    CHECK(strstr(cd_last_error(ctx), "sink") != NULL);
    CHECK(cd_evaluate_streamed(ctx, cage, p, 0, frames, cages, CLEN, 0, collect_block, &c) == CD_ERR_ARGUMENT);
    CHECK(cd_evaluate_streamed(ctx, cage, p, n, 0, cages, CLEN, 0, collect_block, &c) == CD_ERR_ARGUMENT);
    CHECK(cd_evaluate_streamed(ctx, cage, p, n, frames, cages, CLEN, 0, NULL, &c) == CD_ERR_ARGUMENT);
    CHECK(cd_evaluate_streamed(ctx, cage, p, n, frames, cages, CLEN - 1, 0, collect_block, &c) == CD_ERR_ARGUMENT);
    cages[5] = NAN;
    CHECK(cd_evaluate_streamed(ctx, cage, p, n, frames, cages, CLEN, 0, collect_block, &c) == CD_ERR_INPUT);
    free(one);
    free(dense);
    cd_binding_destroy(b);
    cd_context_destroy(dctx);
out:
    free(c.f);
    free(c.d);
    free(c.seen);
    free(cages);
    free(p);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
}

static void test_stream_opencl_single(void) { stream_case(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE); }
static void test_stream_opencl_double(void) { stream_case(CD_BACKEND_OPENCL, CD_PRECISION_DOUBLE); }
static void test_stream_reference(void) { stream_case(CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE); }

/* The memory limit the library reports is the one it was given. */
static void test_stream_memory_limit(void)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.memory_limit = 123456789;
    cd_context *ctx;
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
    CHECK(cd_memory_limit(ctx) == 123456789);
    CHECK(cd_stream_tile_points(ctx, 100, 0) == 0);
    CHECK(cd_stream_tile_points(ctx, 100, 50) == 112); /* 100 points padded to whole kernel tiles */
    cd_context_destroy(ctx);
    cd_context_options_init(&o);
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
    CHECK(cd_memory_limit(ctx) > 0);
    cd_context_destroy(ctx);
}

void register_stream_tests(void)
{
    test_register("stream/opencl_single", test_stream_opencl_single);
    test_register("stream/opencl_double", test_stream_opencl_double);
    test_register("stream/reference", test_stream_reference);
    test_register("stream/memory_limit", test_stream_memory_limit);
}
