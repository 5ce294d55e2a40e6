/* Bind timings (cd_binding_timings): present, adding up, ABI-safe size. */
#include "cagedeform.h"
#include "geometry.h"
#include "test.h"
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

static cd_context *timing_context(cd_backend backend)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    cd_context *ctx = NULL;
    cd_context_create(&o, &ctx, NULL, 0);
    return ctx;
}

static double *inner_points(int n, unsigned seed)
{
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    for (int i = 0; i < 3 * n; i++) p[i] = geom_random(&seed, -0.4, 0.4);
    return p;
}

static void check_adds_up(const cd_bind_timings *t, int64_t pairs)
{
    CHECK(t->struct_size == sizeof *t);
    CHECK(t->pairs == pairs);
    CHECK(t->total > 0 && t->bind > 0);
    CHECK(t->device >= 0 && t->kernels >= 0 && t->prepare >= 0 && t->kernel > 0 && t->careful >= 0 &&
          t->normalize >= 0);
    CHECK_NEAR(t->total, t->device + t->kernels + t->bind, 1e-9);
    CHECK_NEAR(t->bind, t->prepare + t->kernel + t->careful + t->normalize, 1e-9);
    CHECK(t->careful_pairs >= 0 && t->careful_pairs <= pairs);
}

/* The first bind of a context sets up the device and the kernels, the second
 * does neither; both add up. */
static void test_bind_timings_opencl(void)
{
    test_mesh m = geom_icosphere(1);
    cd_context *ctx = timing_context(CD_BACKEND_OPENCL);
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double *p = inner_points(300, 11);
    cd_binding *b = NULL, *c = NULL;
    CHECK(cd_bind(ctx, cage, p, 300, &b) == CD_OK);
    cd_bind_timings first = {.struct_size = sizeof first}, second = {.struct_size = sizeof second};
    CHECK(cd_binding_timings(ctx, b, &first) == CD_OK);
    check_adds_up(&first, 300 * (int64_t)m.nt);
    CHECK(first.device > 0 && first.kernels > 0);
    CHECK(first.kernel_cache == CD_KERNELS_CACHED || first.kernel_cache == CD_KERNELS_BUILT ||
          first.kernel_cache == CD_KERNELS_UNKNOWN);
    CHECK(cd_bind(ctx, cage, p, 300, &c) == CD_OK);
    CHECK(cd_binding_timings(ctx, c, &second) == CD_OK);
    check_adds_up(&second, 300 * (int64_t)m.nt);
    CHECK(second.device == 0 && second.kernels == 0 && second.kernel_cache == CD_KERNELS_NOT_BUILT);
    /* the warm-up run on one tile leaves the bind's weights as they were */
    double r1[64], r2[64];
    for (int64_t i = 0; i < 300; i += 37) {
        CHECK(cd_binding_weights(ctx, b, i, r1, 64) == CD_OK && cd_binding_weights(ctx, c, i, r2, 64) == CD_OK);
        CHECK(!memcmp(r1, r2, sizeof(double) * (size_t)m.nv));
    }
    cd_binding_destroy(b);
    cd_binding_destroy(c);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    free(p);
    geom_free(&m);
}

static void test_bind_timings_reference_and_abi(void)
{
    test_mesh m = geom_icosphere(1);
    cd_context *ctx = timing_context(CD_BACKEND_REFERENCE);
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double *p = inner_points(50, 5);
    cd_binding *b = NULL, *loaded = NULL;
    CHECK(cd_bind(ctx, cage, p, 50, &b) == CD_OK);
    cd_bind_timings t = {.struct_size = sizeof t};
    CHECK(cd_binding_timings(ctx, b, &t) == CD_OK);
    check_adds_up(&t, 50 * (int64_t)m.nt);
    CHECK(t.device == 0 && t.kernels == 0 && t.kernel_cache == CD_KERNELS_NOT_BUILT && t.careful == 0);
    /* a newer caller's larger struct: refused, its bytes untouched */
    struct {
        cd_bind_timings t;
        double later;
    } newer;
    memset(&newer, 0x7f, sizeof newer);
    newer.t.struct_size = sizeof newer;
    CHECK(cd_binding_timings(ctx, b, &newer.t) == CD_ERR_ARGUMENT);
    CHECK(newer.t.struct_size == sizeof newer && newer.t.total != t.total);
    /* refusals */
    cd_bind_timings tiny = {.struct_size = offsetof(cd_bind_timings, kernels)};
    CHECK(cd_binding_timings(ctx, b, &tiny) == CD_ERR_ARGUMENT && tiny.total == 0);
    CHECK(cd_binding_timings(ctx, NULL, &t) == CD_ERR_ARGUMENT);
    CHECK(cd_binding_timings(ctx, b, NULL) == CD_ERR_ARGUMENT);
    /* a binding read from a file was not bound by this process: no times */
    char path[512];
    snprintf(path, sizeof path, "%s/timings.cgb", test_tmpdir());
    CHECK(cd_binding_save(ctx, b, path) == CD_OK);
    CHECK(cd_binding_load(ctx, path, &loaded) == CD_OK);
    cd_bind_timings z = {.struct_size = sizeof z};
    CHECK(cd_binding_timings(ctx, loaded, &z) == CD_OK);
    CHECK(z.total == 0 && z.bind == 0 && z.pairs == 0 && z.struct_size == sizeof z);
    cd_binding_destroy(b);
    cd_binding_destroy(loaded);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    free(p);
    geom_free(&m);
}

void register_timings_tests(void)
{
    test_register("bind_timings_opencl", test_bind_timings_opencl);
    test_register("bind_timings_reference_and_abi", test_bind_timings_reference_and_abi);
}
