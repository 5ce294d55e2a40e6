/* Batched interpolation equals frame-by-frame evaluation. */
#include "cagedeform.h"
#include "geometry.h"
#include "host/host.h"
#include "internal.h"
#include "test.h"
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

static void batch_case(cd_backend backend, cd_precision precision)
{
    test_mesh m = geom_icosphere(2);
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    o.precision = precision;
    cd_context *ctx;
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    int n = 357, frames = 13; /* not multiples of the tile or batch sizes */
    unsigned s = 9;
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    for (int i = 0; i < 3 * n; i++) p[i] = geom_random(&s, -0.5, 0.5);
    cd_binding *b = NULL;
    cd_status st = cd_bind(ctx, cage, p, n, &b);
    if (st == CD_ERR_DEVICE) {
        test_skip(cd_last_error(ctx));
    } else {
        CHECK(st == CD_OK);
        double *cages = malloc(sizeof(double) * 3 * (size_t)m.nv * (size_t)frames);
        for (int f = 0; f < frames; f++)
            for (int i = 0; i < 3 * m.nv; i++)
                cages[(size_t)f * 3 * (size_t)m.nv + (size_t)i] = m.v[i] * (1 + 0.05 * f) + geom_random(&s, -0.1, 0.1);
        float *batch = malloc(sizeof(float) * 3 * (size_t)n * (size_t)frames),
              *one = malloc(sizeof(float) * 3 * (size_t)n);
        CHECK(cd_evaluate_batch(ctx, b, frames, cages, (size_t)frames * CAGE_LEN(b), batch,
                                3 * (size_t)n * (size_t)frames) == CD_OK);
        double e = 0;
        for (int f = 0; f < frames; f++) {
            CHECK(cd_evaluate_f(ctx, b, cages + (size_t)f * 3 * (size_t)m.nv, CAGE_LEN(b), one, 3 * (size_t)n) ==
                  CD_OK);
            for (int i = 0; i < 3 * n; i++) e = fmax(e, fabs(one[i] - batch[(size_t)f * 3 * (size_t)n + (size_t)i]));
        }
        CHECK(e < 2e-6);
        CHECK(cd_evaluate_batch(ctx, b, frames, cages, (size_t)frames * CAGE_LEN(b), batch,
                                3 * (size_t)n * (size_t)frames - 1) == CD_ERR_ARGUMENT);
        CHECK(cd_evaluate_batch(ctx, b, 0, cages, (size_t)0 * CAGE_LEN(b), batch, 0) == CD_OK);
        free(cages);
        free(batch);
        free(one);
    }
    free(p);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
}

/* CPU devices run host kernels (src/host) for float interpolation; the
 * OpenCL kernels they replace (CAGEDEFORM_HOST_KERNELS=0) must give the
 * same results, on a binding large enough for the threaded paths; the host
 * batch gives the same bits into output 4 bytes off its alignment. */
static cd_context *opencl_context(int host_kernels)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = CD_BACKEND_OPENCL;
    o.precision = CD_PRECISION_SINGLE;
    cd_context *ctx = NULL;
    if (!host_kernels) setenv("CAGEDEFORM_HOST_KERNELS", "0", 1);
    char dev[256];
    if (cd_context_create(&o, &ctx, NULL, 0) == CD_OK && cd_device_name(ctx, dev, sizeof dev, NULL) != CD_OK) {
        cd_context_destroy(ctx);
        ctx = NULL;
    }
    unsetenv("CAGEDEFORM_HOST_KERNELS");
    return ctx;
}

static void host_kernels_match_case(int n, int cage_level)
{
    cd_context *host = opencl_context(1), *device = opencl_context(0);
    if (!host || !device) {
        test_skip("no OpenCL device");
        cd_context_destroy(host);
        cd_context_destroy(device);
        return;
    }
    test_mesh m = geom_icosphere(cage_level);
    cd_cage *cage;
    CHECK(cd_cage_create(host, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    int frames = 9;
    unsigned s = 21;
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    for (int i = 0; i < 3 * n; i++) p[i] = geom_random(&s, -0.5, 0.5);
    cd_binding *b = NULL;
    CHECK(cd_bind(host, cage, p, n, &b) == CD_OK);
    double *cages = malloc(sizeof(double) * 3 * (size_t)m.nv * (size_t)frames);
    for (int f = 0; f < frames; f++)
        for (int i = 0; i < 3 * m.nv; i++)
            cages[(size_t)f * 3 * (size_t)m.nv + (size_t)i] = m.v[i] * (1 - 0.03 * f) + geom_random(&s, -0.1, 0.1);
    const size_t len = 3 * (size_t)n, blen = len * (size_t)frames;
    double *od[2] = {malloc(sizeof(double) * len), malloc(sizeof(double) * len)};
    float *of[2] = {malloc(sizeof(float) * len), malloc(sizeof(float) * len)};
    float *ob[2] = {malloc(sizeof(float) * blen), malloc(sizeof(float) * blen)};
    cd_context *ctx[2] = {host, device};
    for (int k = 0; k < 2; k++) {
        const size_t clen = 3 * (size_t)m.nv;
        CHECK(cd_evaluate(ctx[k], b, cages + clen, clen, od[k], len) == CD_OK);
        CHECK(cd_evaluate_f(ctx[k], b, cages + clen, clen, of[k], len) == CD_OK);
        CHECK(cd_evaluate_batch(ctx[k], b, frames, cages, clen * (size_t)frames, ob[k], blen) == CD_OK);
    }
    double ed = 0, ef = 0, eb = 0;
    for (size_t i = 0; i < len; i++) {
        ed = fmax(ed, fabs(od[0][i] - od[1][i]));
        ef = fmax(ef, fabs((double)of[0][i] - (double)of[1][i]));
    }
    for (size_t i = 0; i < blen; i++) eb = fmax(eb, fabs((double)ob[0][i] - (double)ob[1][i]));
    /* the host batch into output one float off the allocation's alignment:
     * every frame's runs then start and end inside 64-byte lines, the same bits */
    float *shifted = malloc(sizeof(float) * (blen + 1));
    CHECK(cd_evaluate_batch(host, b, frames, cages, 3 * (size_t)m.nv * (size_t)frames, shifted + 1, blen) == CD_OK);
    CHECK(memcmp(shifted + 1, ob[0], sizeof(float) * blen) == 0);
    free(shifted);
    CHECK(ed < 1e-6);
    CHECK(ef < 1e-6);
    CHECK(eb < 2e-6);
    for (int k = 0; k < 2; k++) {
        free(od[k]);
        free(of[k]);
        free(ob[k]);
    }
    free(cages);
    free(p);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(host);
    cd_context_destroy(device);
    geom_free(&m);
}

/* 4,100 points: threaded, two tiles at a time, an odd tile and a partial
 * one; 60,000 points (39 MB of weights): beyond a 32 MB last-level cache,
 * so the single frame takes the streaming stores. */
static void test_host_kernels_match_opencl(void) { host_kernels_match_case(4100, 2); }
static void test_host_kernels_match_opencl_large(void) { host_kernels_match_case(60000, 2); }

/* Every variant of the host batch (CAGEDEFORM_HOST_BATCH_ISA; one the CPU
 * lacks runs the baseline code) against the OpenCL kernel, on a 2,562-vertex
 * cage: several K blocks, 63 tiles (a job with an odd tile), a partial tile,
 * 9 frames (a part-filled panel). */
static void test_host_batch_variants(void)
{
    static const char *const isas[] = {"avx512", "avx2", "generic"};
    for (int v = 0; v < 3; v++) {
        setenv("CAGEDEFORM_HOST_BATCH_ISA", isas[v], 1);
        host_kernels_match_case(1000, 4);
        unsetenv("CAGEDEFORM_HOST_BATCH_ISA");
    }
}

/* The single frame's epilogues on the host (cd_host_interpolate_on 2 and 3:
 * AVX2 and AVX-512F, which interleave and add the rest points in registers)
 * give the same bits as the compiler-vectorised one (1), into double and
 * float output, for a threaded frame with an odd and a partial tile and for
 * one past the streaming threshold, each into output aligned to 64 bytes
 * and to 16 only (where the streaming stores fall back), float output also
 * to 16 and to 4 only. */
static void test_host_interpolation_variants(void)
{
    cd_context *ctx = opencl_context(1);
    if (!ctx) {
        test_skip("no OpenCL device");
        return;
    }
    const int sizes[2] = {4100, 60000};
    int compared = 0, differing = 0;
    for (int k = 0; k < 2; k++) {
        const int n = sizes[k];
        test_mesh m = geom_icosphere(2);
        cd_cage *cage;
        CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
        unsigned s = 5;
        double *p = malloc(sizeof(double) * 3 * (size_t)n), *deformed = malloc(sizeof(double) * 3 * (size_t)m.nv);
        for (int i = 0; i < 3 * n; i++) p[i] = geom_random(&s, -0.6, 0.6);
        for (int i = 0; i < 3 * m.nv; i++) deformed[i] = 1.1 * m.v[i] + geom_random(&s, -0.05, 0.05);
        cd_binding *b = NULL;
        CHECK(cd_bind(ctx, cage, p, n, &b) == CD_OK);
        const size_t len = 3 * (size_t)n;
        char *block = NULL;
        CHECK(posix_memalign((void **)&block, 64, 4 * (len * sizeof(double) + 64) + 64) == 0);
        double *want = (double *)block, *got[2] = {(double *)(block + len * sizeof(double) + 64),
                                                   (double *)(block + 2 * (len * sizeof(double) + 64) + 16)};
        float *want_f = (float *)(block + 3 * (len * sizeof(double) + 64)), *got_f = want_f + len;
        CHECK(b && cd_host_interpolate_on(1, cd_context_pool(ctx), b, deformed, want, NULL) == 0);
        CHECK(b && cd_host_interpolate_on(1, cd_context_pool(ctx), b, deformed, NULL, want_f) == 0);
        for (int isa = 2; isa <= 3 && b; isa++) {
            for (int a = 0; a < 2; a++) { /* aligned to 64 bytes, to 16 */
                memset(got[a], 0, len * sizeof(double));
                CHECK(cd_host_interpolate_on(isa, cd_context_pool(ctx), b, deformed, got[a], NULL) == 0);
                differing += memcmp(got[a], want, len * sizeof(double)) != 0;
                compared++;
            }
            for (int a = 0; a < 2; a++) { /* aligned to 16 bytes, to 4 */
                memset(got_f + a, 0, len * sizeof(float));
                CHECK(cd_host_interpolate_on(isa, cd_context_pool(ctx), b, deformed, NULL, got_f + a) == 0);
                differing += memcmp(got_f + a, want_f, len * sizeof(float)) != 0;
                compared++;
            }
        }
        free(block);
        free(p);
        free(deformed);
        cd_binding_destroy(b);
        cd_cage_destroy(cage);
        geom_free(&m);
    }
    fprintf(stderr, "    %d outputs of the register epilogues compared with the compiler-vectorised one's: %d differ\n",
            compared, differing);
    CHECK(compared == 16 && differing == 0);
    cd_context_destroy(ctx);
}

static void test_batch_opencl_single(void) { batch_case(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE); }
static void test_batch_opencl_double(void) { batch_case(CD_BACKEND_OPENCL, CD_PRECISION_DOUBLE); }
static void test_batch_reference(void) { batch_case(CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE); }

void register_batch_tests(void)
{
    test_register("batch/opencl_single", test_batch_opencl_single);
    test_register("batch/opencl_double", test_batch_opencl_double);
    test_register("batch/reference", test_batch_reference);
    test_register("batch/host_kernels_match_opencl", test_host_kernels_match_opencl);
    test_register("batch/host_kernels_match_opencl_large", test_host_kernels_match_opencl_large);
    test_register("batch/host_batch_variants", test_host_batch_variants);
    test_register("batch/host_interpolation_variants", test_host_interpolation_variants);
}
