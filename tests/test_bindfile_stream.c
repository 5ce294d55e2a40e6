/* cd_bind_save_streamed: the bytes of a dense bind and save, tile by tile. */
#include "cagedeform.h"
#include "geometry.h"
#include "test.h"
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static unsigned char *read_file(const char *path, long *size)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    *size = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *data = malloc((size_t)*size + 1);
    if (data && fread(data, 1, (size_t)*size, f) != (size_t)*size) {
        free(data);
        data = NULL;
    }
    fclose(f);
    return data;
}

/* memory_limit 200000: small tiles (several, a partial last one); 0: none */
static cd_context *make_context(cd_backend backend, cd_precision precision, uint64_t memory_limit)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    o.precision = precision;
    o.memory_limit = memory_limit;
    cd_context *ctx = NULL;
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
    return ctx;
}

/* Points inside and outside (winding numbers), on cage vertices (careful
 * path), a count that is not a multiple of 16; an odd count of model
 * triangles (the weight rows then start 4 mod 8 bytes into the file: double
 * rows are not written in place there); a serialisation into a buffer at an
 * odd address holds the same bytes. */
static void same_bytes_case(cd_backend backend, cd_precision precision)
{
    cd_context *ctx = make_context(backend, precision, 200000), *dense_ctx = make_context(backend, precision, 0);
    test_mesh m = geom_icosphere(2);
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    const int n = 3001, f = 501;
    unsigned seed = 11;
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    for (int i = 0; i < 3 * n; i++) p[i] = geom_random(&seed, -1.2, 1.2);
    memcpy(p, m.v, sizeof(double) * 3 * 4);
    int32_t *tris = malloc(sizeof(int32_t) * 3 * (size_t)f);
    for (int i = 0; i < 3 * f; i++) tris[i] = (int32_t)geom_random(&seed, 0, n - 1);
    CHECK(cd_stream_tile_points(ctx, n, m.nv) < n);

    cd_binding *b = NULL;
    CHECK(cd_bind(dense_ctx, cage, p, n, &b) == CD_OK);
    CHECK(cd_binding_set_triangles(ctx, b, tris, f) == CD_OK);
    char dense[512], streamed[512];
    snprintf(dense, sizeof dense, "%s/dense.cgb", test_tmpdir());
    snprintf(streamed, sizeof streamed, "%s/streamed.cgb", test_tmpdir());
    CHECK(cd_binding_save(ctx, b, dense) == CD_OK);
    cd_bind_save_report rep = {.struct_size = sizeof rep};
    CHECK(cd_bind_save_streamed(ctx, cage, p, n, tris, f, streamed, &rep) == CD_OK);
    long a_size = 0, b_size = 0;
    unsigned char *a = read_file(dense, &a_size), *s = read_file(streamed, &b_size);
    CHECK(a && s && a_size == b_size && a_size > 64 && !memcmp(a, s, (size_t)a_size));
    unsigned char *odd = malloc((size_t)a_size + 1);
    CHECK(odd && cd_binding_serialized_size(b) == (uint64_t)a_size);
    CHECK(odd && cd_binding_serialize(ctx, b, odd + 1, (size_t)a_size) == CD_OK);
    CHECK(odd && a && !memcmp(odd + 1, a, (size_t)a_size));
    free(odd);
    CHECK(rep.file_bytes == (uint64_t)a_size && rep.tile_points > 0 && rep.tile_points < n);
    int64_t outside = -1, winding = -1;
    CHECK(cd_binding_outside(ctx, b, &outside, &winding, NULL, 0) == CD_OK);
    CHECK(rep.outside_count == outside && outside > 0 && outside < n);
    CHECK(rep.near_surface_count == cd_binding_near_surface_count(b) && rep.near_surface_count >= 4);
    cd_bind_timings t = {.struct_size = sizeof t};
    CHECK(cd_binding_timings(ctx, b, &t) == CD_OK);
    CHECK(rep.timings.pairs == t.pairs && rep.timings.careful_pairs == t.careful_pairs);
    CHECK(rep.timings.total >= rep.timings.bind && rep.timings.bind > 0);
    free(a);
    free(s);
    unlink(dense);
    unlink(streamed);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    geom_free(&m);
    free(p);
    free(tris);
    cd_context_destroy(ctx);
    cd_context_destroy(dense_ctx);
}

static void test_opencl_single(void) { same_bytes_case(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE); }
static void test_opencl_double(void) { same_bytes_case(CD_BACKEND_OPENCL, CD_PRECISION_DOUBLE); }
static void test_reference(void) { same_bytes_case(CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE); }

static int cancel_half(void *user, const char *what, double fraction)
{
    (void)user;
    (void)what;
    return fraction > 0.5;
}

/* Refusals leave no file; a cancelled or failed save neither. */
static void test_refusals(void)
{
    cd_context *ctx = make_context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE, 200000);
    test_mesh m = geom_icosphere(1);
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double p[3 * 40];
    unsigned seed = 2;
    for (int i = 0; i < 120; i++) p[i] = geom_random(&seed, -0.5, 0.5);
    char path[512];
    snprintf(path, sizeof path, "%s/refused.cgb", test_tmpdir());
    int32_t bad[3] = {0, 1, 40};
    CHECK(cd_bind_save_streamed(ctx, cage, p, 40, bad, 1, path, NULL) == CD_ERR_INPUT);
    CHECK(strstr(cd_last_error(ctx), "triangle 0 refers to point 40") != NULL);
    CHECK(cd_bind_save_streamed(ctx, cage, p, 40, NULL, 2, path, NULL) == CD_ERR_ARGUMENT);
    CHECK(cd_bind_save_streamed(ctx, cage, p, 0, NULL, 0, path, NULL) == CD_ERR_ARGUMENT);
    cd_bind_save_report small = {.struct_size = 8};
    CHECK(cd_bind_save_streamed(ctx, cage, p, 40, NULL, 0, path, &small) == CD_ERR_ARGUMENT);
    p[7] = 0.0 / 0.0;
    CHECK(cd_bind_save_streamed(ctx, cage, p, 40, NULL, 0, path, NULL) == CD_ERR_INPUT);
    CHECK(access(path, F_OK) != 0);
    p[7] = 0.1;
    char dir_path[512];
    snprintf(dir_path, sizeof dir_path, "%s/no-such-dir/x.cgb", test_tmpdir());
    CHECK(cd_bind_save_streamed(ctx, cage, p, 40, NULL, 0, dir_path, NULL) == CD_ERR_IO);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    /* cancelled half way: CD_ERR_CANCELLED and no file */
    cd_context_options o;
    cd_context_options_init(&o);
    o.memory_limit = 200000;
    o.progress = cancel_half;
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    const int n = 5000;
    double *q = malloc(sizeof(double) * 3 * n);
    for (int i = 0; i < 3 * n; i++) q[i] = geom_random(&seed, -0.5, 0.5);
    CHECK(cd_bind_save_streamed(ctx, cage, q, n, NULL, 0, path, NULL) == CD_ERR_CANCELLED);
    CHECK(access(path, F_OK) != 0);
    free(q);
    cd_cage_destroy(cage);
    geom_free(&m);
    cd_context_destroy(ctx);
}

void register_bindfile_stream_tests(void)
{
    test_register("bindfile_stream/opencl_single", test_opencl_single);
    test_register("bindfile_stream/opencl_double", test_opencl_double);
    test_register("bindfile_stream/reference", test_reference);
    test_register("bindfile_stream/refusals", test_refusals);
}
