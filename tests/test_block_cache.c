/* The context's spare weight block (src/core/block_cache.c): a bind after a
 * destroyed binding of about the same size writes into its block, and
 * writes every byte of it (a block filled with garbage gives the same
 * weights, bit for bit, as fresh memory in another context); blocks too
 * small, too large or too far off in size are not kept or not taken; a
 * binding may outlive its context and be destroyed on another thread while
 * its context binds (the sanitizer build checks the frees); cd_context_trim
 * frees the kept block. */
#include "bind/binding.h"
#include "cagedeform.h"
#include "geometry.h"
#include "internal.h"
#include "test.h"
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#define MB ((size_t)1 << 20)

static cd_context *context(cd_backend backend, cd_precision precision)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    o.precision = precision;
    cd_context *ctx = NULL;
    char err[CD_ERROR_SIZE];
    if (cd_context_create(&o, &ctx, err, sizeof err) != CD_OK) fprintf(stderr, "    %s\n", err);
    return ctx;
}

/* n points in the ball of radius 0.9 (inside the unit icosphere), from seed. */
static double *points_inside(int64_t n, unsigned seed)
{
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    for (int64_t i = 0; p && i < n;) {
        double x[3];
        for (int j = 0; j < 3; j++) x[j] = geom_random(&seed, -0.9, 0.9);
        if (x[0] * x[0] + x[1] * x[1] + x[2] * x[2] > 0.81) continue;
        memcpy(p + 3 * i++, x, sizeof x);
    }
    return p;
}

/* What the tests below share: the 42-vertex icosphere cage, 30,011 points
 * inside it (5 MB of float weights, a block the cache keeps) and a
 * single-precision OpenCL context.  fixture_open checks the set-up. */
typedef struct {
    test_mesh c;
    int64_t n;
    cd_context *ctx;
    double *pts;
    cd_cage *cage;
} fixture;

static int fixture_open(fixture *f, unsigned seed)
{
    f->c = geom_icosphere(1);
    f->n = 30011;
    f->ctx = context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE);
    f->pts = points_inside(f->n, seed);
    f->cage = NULL;
    const int ok = f->ctx && f->pts && cd_cage_create(NULL, f->c.v, f->c.nv, f->c.t, f->c.nt, &f->cage, NULL) == CD_OK;
    CHECK(ok);
    return ok;
}

static void fixture_close(fixture *f)
{
    cd_cage_destroy(f->cage);
    cd_context_destroy(f->ctx);
    free(f->pts);
    geom_free(&f->c);
}

/* One backend and precision: a bind into a garbage-filled kept block equals
 * a bind into fresh memory, byte for byte (padding included). */
static void check_rewritten(cd_backend backend, cd_precision precision, int64_t n, const char *name)
{
    test_mesh c = geom_icosphere(1); /* 42 vertices, 80 triangles */
    cd_context *ctx = context(backend, precision), *fresh = context(backend, precision);
    cd_cage *cage = NULL;
    double *first = points_inside(n, 7), *second = points_inside(n, 8);
    CHECK(ctx && fresh && first && second);
    if (!ctx || !fresh || !first || !second || cd_cage_create(ctx, c.v, c.nv, c.t, c.nt, &cage, NULL) != CD_OK) {
        CHECK(!"set-up");
        goto done;
    }
    const size_t bytes = (size_t)cd_binding_bytes(n, c.nv, precision);
    CHECK(bytes >= CD_BLOCK_CACHE_MIN);
    cd_binding *a = NULL, *b = NULL, *ref = NULL;
    CHECK(cd_bind(ctx, cage, first, n, &a) == CD_OK);
    void *block = a ? a->weights : NULL;
    cd_binding_destroy(a);
    size_t capacity = 0; /* the kept block, filled with garbage (NaN in either precision) */
    void *kept = cd_block_cache_take(ctx->spare, bytes, &capacity);
    CHECK(kept == block && capacity == bytes);
    if (kept) memset(kept, 0xff, capacity);
    cd_block_cache_give(ctx->spare, kept, capacity);
    CHECK(cd_bind(ctx, cage, second, n, &b) == CD_OK);
    CHECK(cd_bind(fresh, cage, second, n, &ref) == CD_OK);
    if (b && ref) {
        CHECK(b->weights == block); /* reused */
        const int same = memcmp(b->weights, ref->weights, bytes) == 0;
        if (!same) fprintf(stderr, "    %s: the weights bound into the reused block differ\n", name);
        CHECK(same);
    }
    cd_binding_destroy(b);
    cd_binding_destroy(ref);
done:
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    cd_context_destroy(fresh);
    free(first);
    free(second);
    geom_free(&c);
}

static void test_reused_and_rewritten(void)
{
    /* 4 MB and more of weights: 42 cage vertices x 4 or 8 bytes a point */
    check_rewritten(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE, 30011, "OpenCL backend, single");
    check_rewritten(CD_BACKEND_OPENCL, CD_PRECISION_DOUBLE, 15013, "OpenCL backend, double");
    check_rewritten(CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE, 15013, "reference backend, double");
    /* above 32 MiB, where the kept block's pages are marked MADV_FREE */
    check_rewritten(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE, 200003, "OpenCL backend, single, 34 MB");
}

/* cd_context_trim frees the kept block; the next bind allocates anew. */
static void test_trim(void)
{
    fixture f;
    cd_binding *b = NULL;
    if (fixture_open(&f, 11) && cd_bind(f.ctx, f.cage, f.pts, f.n, &b) == CD_OK) {
        const size_t bytes = b->weights_capacity;
        cd_binding_destroy(b);
        b = NULL;
        cd_context_trim(f.ctx);
        size_t cap = 0;
        CHECK(cd_block_cache_take(f.ctx->spare, bytes, &cap) == NULL); /* nothing kept */
        cd_context_trim(f.ctx);                                        /* twice: nothing to do */
        CHECK(cd_bind(f.ctx, f.cage, f.pts, f.n, &b) == CD_OK);
    }
    cd_context_trim(NULL);
    cd_binding_destroy(b);
    fixture_close(&f);
}

/* Bindings destroyed on another thread while their context binds the next
 * ones (the conventions allow it: destroy is the binding's own call): every
 * binding equals the first, byte for byte. */
typedef struct {
    cd_binding *doomed;
} destroyer;

static void *destroy_binding(void *arg)
{
    cd_binding_destroy(((destroyer *)arg)->doomed);
    return NULL;
}

static void test_destroyed_on_another_thread(void)
{
    fixture f;
    cd_binding *first = NULL, *prev = NULL;
    if (!fixture_open(&f, 12) || cd_bind(f.ctx, f.cage, f.pts, f.n, &first) != CD_OK) {
        CHECK(!"set-up");
        fixture_close(&f);
        return;
    }
    const size_t bytes = (size_t)cd_binding_bytes(f.n, f.c.nv, CD_PRECISION_SINGLE);
    int same = 1;
    for (int round = 0; round < 12; round++) {
        cd_binding *next = NULL;
        destroyer d = {prev};
        pthread_t t;
        const int threaded = prev && pthread_create(&t, NULL, destroy_binding, &d) == 0;
        if (prev && !threaded) cd_binding_destroy(prev);
        CHECK(cd_bind(f.ctx, f.cage, f.pts, f.n, &next) == CD_OK);
        if (threaded) pthread_join(t, NULL);
        same &= next && memcmp(next->weights, first->weights, bytes) == 0;
        prev = next;
    }
    CHECK(same);
    cd_binding_destroy(prev);
    cd_binding_destroy(first);
    fixture_close(&f);
}

static void test_size_rules(void)
{
    cd_block_cache *c = cd_block_cache_create();
    CHECK(c != NULL);
    if (!c) return;
    size_t cap = 0;
    CHECK(cd_block_cache_take(c, 8 * MB, &cap) == NULL); /* nothing kept yet */
    void *p = malloc(8 * MB);
    cd_block_cache_give(c, p, 8 * MB);
    CHECK(cd_block_cache_take(c, 8 * MB + 1, &cap) == NULL); /* too small: freed */
    CHECK(cd_block_cache_take(c, 8 * MB, &cap) == NULL);     /* and so gone */
    p = malloc(8 * MB);
    cd_block_cache_give(c, p, 8 * MB);
    CHECK(cd_block_cache_take(c, 6 * MB, &cap) == NULL); /* a third more than asked: not taken */
    p = malloc(8 * MB);
    cd_block_cache_give(c, p, 8 * MB);
    CHECK(cd_block_cache_take(c, 7 * MB, &cap) == p && cap == 8 * MB); /* within a quarter */
    cd_block_cache_give(c, p, 8 * MB);
    void *q = malloc(9 * MB);
    cd_block_cache_give(c, q, 9 * MB); /* replaces (frees) the one kept */
    CHECK(cd_block_cache_take(c, 9 * MB, &cap) == q && cap == 9 * MB);
    free(q);
    p = malloc(CD_BLOCK_CACHE_MIN - 1); /* small: freed, not kept */
    cd_block_cache_give(c, p, CD_BLOCK_CACHE_MIN - 1);
    CHECK(cd_block_cache_take(c, CD_BLOCK_CACHE_MIN - 1, &cap) == NULL);
    cd_block_cache *held = cd_block_cache_ref(c); /* as a binding holds it */
    p = malloc(8 * MB);
    cd_block_cache_give(c, p, 8 * MB);
    cd_block_cache_close(c); /* the context is gone: the kept block freed, later ones too */
    cd_block_cache_unref(c);
    CHECK(cd_block_cache_take(held, 8 * MB, &cap) == NULL);
    cd_block_cache_give(held, malloc(8 * MB), 8 * MB);
    CHECK(cd_block_cache_take(held, 8 * MB, &cap) == NULL);
    cd_block_cache_unref(held); /* the last reference */
}

/* A binding outlives its context; another context does not get a block
 * kept by the first. */
static void test_bindings_and_contexts(void)
{
    fixture f;
    const int ready = fixture_open(&f, 9);
    cd_context *b = context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE);
    cd_binding *x = NULL, *y = NULL, *z = NULL;
    CHECK(b != NULL);
    if (ready && b) {
        const int64_t n = f.n;
        CHECK(cd_bind(f.ctx, f.cage, f.pts, n, &x) == CD_OK);
        CHECK(cd_bind(f.ctx, f.cage, f.pts, n, &y) == CD_OK);
        void *kept = x ? x->weights : NULL;
        cd_binding_destroy(x); /* kept by f.ctx */
        CHECK(cd_bind(b, f.cage, f.pts, n, &z) == CD_OK);
        CHECK(z && z->weights != kept);
        cd_context_destroy(f.ctx); /* y outlives its context: its weights are freed when it is destroyed */
        f.ctx = NULL;
        double *from_y = malloc(sizeof(double) * 3 * (size_t)n), *from_z = malloc(sizeof(double) * 3 * (size_t)n);
        CHECK(from_y && from_z && y && z); /* y still works with another context */
        if (from_y && from_z && y && z) {
            CHECK(cd_evaluate(b, y, f.c.v, 3 * (size_t)f.c.nv, from_y, 3 * (size_t)n) == CD_OK);
            CHECK(cd_evaluate(b, z, f.c.v, 3 * (size_t)f.c.nv, from_z, 3 * (size_t)n) == CD_OK);
            CHECK(memcmp(from_y, from_z, sizeof(double) * 3 * (size_t)n) == 0);
        }
        free(from_y);
        free(from_z);
        cd_binding_destroy(y);
        cd_binding_destroy(z);
    }
    cd_context_destroy(b);
    fixture_close(&f);
}

static int count_blocks(void *user, const cd_stream_block *block)
{
    (void)block;
    ++*(int *)user;
    return 0;
}

/* A streamed call's internal tile is freed at its end, not kept (it would
 * only raise the peak memory of what follows). */
static void test_streamed_tiles_not_kept(void)
{
    fixture f;
    if (fixture_open(&f, 13)) {
        const int64_t tile = cd_stream_tile_points(f.ctx, f.n, f.c.nv);
        const size_t bytes = (size_t)cd_binding_bytes(tile, f.c.nv, CD_PRECISION_SINGLE);
        CHECK(bytes >= CD_BLOCK_CACHE_MIN); /* a block the cache would keep */
        int blocks = 0;
        CHECK(cd_evaluate_streamed(f.ctx, f.cage, f.pts, f.n, 1, f.c.v, 3 * (size_t)f.c.nv, 0, count_blocks, &blocks) ==
              CD_OK);
        CHECK(blocks > 0);
        size_t cap = 0;
        void *kept = cd_block_cache_take(f.ctx->spare, bytes, &cap);
        CHECK(kept == NULL);
        free(kept);
    }
    fixture_close(&f);
}

void register_block_cache_tests(void)
{
    test_register("block_cache/reused_and_rewritten", test_reused_and_rewritten);
    test_register("block_cache/size_rules", test_size_rules);
    test_register("block_cache/bindings_and_contexts", test_bindings_and_contexts);
    test_register("block_cache/trim", test_trim);
    test_register("block_cache/destroyed_on_another_thread", test_destroyed_on_another_thread);
    test_register("block_cache/streamed_tiles_not_kept", test_streamed_tiles_not_kept);
}
