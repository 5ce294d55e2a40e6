/* Binding object: allocation, memory checks, dispatch to the backends,
 * queries and deformed-cage checks. */
#include "bind/binding.h"
#include "host/host.h"
#include <inttypes.h>
#include <pthread.h>
#include <stddef.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static size_t weight_size(cd_precision p) { return p == CD_PRECISION_DOUBLE ? sizeof(double) : sizeof(float); }

uint64_t cd_binding_bytes(int64_t point_count, int64_t cage_vertex_count, cd_precision precision)
{
    if (point_count < 0 || cage_vertex_count < 0) return 0;
    uint64_t tiles = ((uint64_t)point_count + CD_TILE - 1) / CD_TILE;
    return tiles * CD_TILE * (uint64_t)cage_vertex_count * weight_size(precision);
}

/* MemAvailable from /proc/meminfo, else physical memory. */
static uint64_t available_memory(void)
{
    FILE *f = fopen("/proc/meminfo", "r");
    if (f) {
        char line[256];
        unsigned long long kb;
        while (fgets(line, sizeof line, f))
            if (sscanf(line, "MemAvailable: %llu kB", &kb) == 1) {
                fclose(f);
                return (uint64_t)kb * 1024;
            }
        fclose(f);
    }
    return cd_physical_memory();
}

uint64_t cd_memory_limit(const cd_context *ctx)
{
    return ctx && ctx->options.memory_limit ? ctx->options.memory_limit : available_memory();
}

cd_status cd_binding_check_memory(cd_context *ctx, int64_t point_count, int32_t cage_vertex_count,
                                  cd_precision precision)
{
    uint64_t need = cd_binding_bytes(point_count, cage_vertex_count, precision);
    uint64_t limit = cd_memory_limit(ctx);
    if (limit && need > limit)
        return cd_fail(ctx, CD_ERR_MEMORY,
                       "the weights need %.2f GiB (%" PRId64 " points x %d cage vertices x %zu bytes) "
                       "but only %.2f GiB %s: use a coarser cage, fewer points or single precision",
                       need / 1073741824.0, point_count, cage_vertex_count, weight_size(precision),
                       limit / 1073741824.0,
                       ctx && ctx->options.memory_limit ? "are allowed (memory limit)" : "are available");
    return CD_OK;
}

/* Process-wide serial numbers of bindings: a context's cache of device
 * buffers (opencl/evaluate.c) is keyed by it, never by an address that a
 * later binding may reuse. */
static uint64_t next_serial(void)
{
    static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
    static uint64_t last;
    pthread_mutex_lock(&lock);
    uint64_t s = ++last;
    pthread_mutex_unlock(&lock);
    return s;
}

cd_status cd_binding_alloc(cd_context *ctx, int64_t point_count, int32_t cage_vertex_count, int32_t cage_triangle_count,
                           cd_precision precision, cd_binding **out)
{
    *out = NULL;
    const size_t bytes = (size_t)cd_binding_bytes(point_count, cage_vertex_count, precision);
    /* the context's kept block first: one that does not fit is freed
     * before the check (which counts the memory available now); one that
     * fits needs no new memory */
    size_t kept_bytes = 0;
    void *kept = ctx ? cd_block_cache_take(ctx->spare, bytes, &kept_bytes) : NULL;
    cd_status st = kept ? CD_OK : cd_binding_check_memory(ctx, point_count, cage_vertex_count, precision);
    if (st != CD_OK) return st;
    cd_binding *b = calloc(1, sizeof *b);
    if (!b) {
        cd_block_cache_give(ctx ? ctx->spare : NULL, kept, kept_bytes);
        return cd_fail_alloc(ctx, "a binding", 1, sizeof *b);
    }
    b->point_count = point_count;
    b->tile_count = (point_count + CD_TILE - 1) / CD_TILE;
    b->cage_vertex_count = cage_vertex_count;
    b->cage_triangle_count = cage_triangle_count;
    b->precision = precision;
    b->serial = next_serial();
    b->weights = kept, b->weights_capacity = kept_bytes;
    if (!b->weights) b->weights = cd_malloc_large(bytes, 1), b->weights_capacity = bytes;
    b->spare = ctx ? cd_block_cache_ref(ctx->spare) : NULL;
    b->rest_points = cd_malloc_array((size_t)point_count * 3, sizeof(double));
    b->rest_cage = cd_malloc_array((size_t)cage_vertex_count * 3, sizeof(double));
    b->cage_triangles = cd_malloc_array((size_t)cage_triangle_count * 3, sizeof(int32_t));
    if (!b->weights || !b->rest_points || !b->rest_cage || !b->cage_triangles) {
        cd_binding_destroy(b);
        return cd_fail(ctx, CD_ERR_MEMORY, "out of memory allocating %.2f GiB of weights", bytes / 1073741824.0);
    }
    *out = b;
    return CD_OK;
}

void cd_binding_keep_no_weights(cd_binding *b)
{
    if (!b) return;
    cd_block_cache_unref(b->spare);
    b->spare = NULL;
}

void cd_binding_destroy(cd_binding *b)
{
    if (!b) return;
    cd_block_cache_give(b->spare, b->weights, b->weights_capacity);
    cd_block_cache_unref(b->spare);
    free(b->rest_points);
    free(b->rest_cage);
    free(b->cage_triangles);
    free(b->model_triangles);
    free(b->side);
    free(b);
}

/* The points into the binding, one pass that also checks them, in slices
 * on the context's threads (the copy faults its fresh pages in: 8% of a
 * 44-triangle bind on one thread).  0 if some coordinate is not finite. */
#define COPY_SLICE_VALUES ((int64_t)1 << 16)

typedef struct {
    double *out;
    const double *pd;
    const float *pf;
    int64_t values;
    int bad;           /* set by a slice with a non-finite value */
    uint64_t max_bits; /* the largest |value|'s bits (non-negative doubles order as their bits) */
    int isa;           /* 2 AVX-512F, 1 AVX2, 0 the scalar loop alone */
} copy_job;

/* out[i] = in[i] for i in first .. end-1 (T: double or float), the
 * largest |value| into m0..m3, non-zero into b0..b3 where one is not
 * finite.  Four independent chains and no branch per value, so that the
 * library's -O2 keeps it at about a value a cycle (one chain of compares
 * had taken 4 cycles a value: 6% of a 44-triangle bind). */
#define COPY_ONE(v, m, b)                                                     \
    do {                                                                      \
        const double a_ = fabs(v);                                            \
        uint64_t bits_;                                                       \
        memcpy(&bits_, &a_, sizeof bits_);                                    \
        m = a_ > m ? a_ : m;                                                  \
        b |= (~bits_ & 0x7ff0000000000000ull) == 0; /* inf or NaN, by bits */ \
    } while (0)
#define COPY_VALUES(T)                                                               \
    do {                                                                             \
        const T *restrict in = (const T *)from;                                      \
        int64_t i = first;                                                           \
        for (; i + 4 <= end; i += 4) {                                               \
            const double v0 = in[i], v1 = in[i + 1], v2 = in[i + 2], v3 = in[i + 3]; \
            out[i] = v0, out[i + 1] = v1, out[i + 2] = v2, out[i + 3] = v3;          \
            COPY_ONE(v0, m0, b0);                                                    \
            COPY_ONE(v1, m1, b1);                                                    \
            COPY_ONE(v2, m2, b2);                                                    \
            COPY_ONE(v3, m3, b3);                                                    \
        }                                                                            \
        for (; i < end; i++) {                                                       \
            const double v = in[i];                                                  \
            out[i] = v;                                                              \
            COPY_ONE(v, m0, b0);                                                     \
        }                                                                            \
    } while (0)

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define HAVE_COPY_VARIANTS 1
/* COPY_VALUES(double) on whole vectors from first on (returns where the
 * scalar loop takes over): the same copy, largest |value| (a NaN left out,
 * as there) and non-finite test (by the exponent's bits).  (The scalar loop
 * ran at 8 GB/s on two threads: 1.3 ms of dragon-44's 22 ms bind.) */
__attribute__((target("avx512f"))) static int64_t copy_doubles_avx512(const double *restrict in, double *restrict out,
                                                                      int64_t first, int64_t end, double *m, int *bad)
{
    const __m512i exponent = _mm512_set1_epi64(0x7ff0000000000000);
    __m512d big = _mm512_setzero_pd();
    __mmask8 not_finite = 0;
    int64_t i = first;
    for (; i + 8 <= end; i += 8) {
        const __m512d v = _mm512_loadu_pd(in + i);
        _mm512_storeu_pd(out + i, v);
        big = _mm512_max_pd(_mm512_abs_pd(v), big);
        not_finite |= _mm512_cmpeq_epi64_mask(_mm512_and_si512(_mm512_castpd_si512(v), exponent), exponent);
    }
    *m = _mm512_reduce_max_pd(big);
    *bad = not_finite != 0;
    return i;
}

__attribute__((target("avx2"))) static int64_t copy_doubles_avx2(const double *restrict in, double *restrict out,
                                                                 int64_t first, int64_t end, double *m, int *bad)
{
    const __m256i exponent = _mm256_set1_epi64x(0x7ff0000000000000);
    const __m256d sign = _mm256_set1_pd(-0.0);
    __m256d big = _mm256_setzero_pd();
    __m256i not_finite = _mm256_setzero_si256();
    int64_t i = first;
    for (; i + 4 <= end; i += 4) {
        const __m256d v = _mm256_loadu_pd(in + i);
        _mm256_storeu_pd(out + i, v);
        big = _mm256_max_pd(_mm256_andnot_pd(sign, v), big);
        not_finite = _mm256_or_si256(not_finite,
                                     _mm256_cmpeq_epi64(_mm256_and_si256(_mm256_castpd_si256(v), exponent), exponent));
    }
    double lanes[4];
    _mm256_storeu_pd(lanes, big);
    *m = fmax(fmax(lanes[0], lanes[1]), fmax(lanes[2], lanes[3]));
    *bad = !_mm256_testz_si256(not_finite, not_finite);
    return i;
}
#endif

static void copy_slice(void *arg, int slice, int thread)
{
    copy_job *c = arg;
    (void)thread;
    int64_t first = (int64_t)slice * COPY_SLICE_VALUES;
    const int64_t end = first + COPY_SLICE_VALUES < c->values ? first + COPY_SLICE_VALUES : c->values;
    double *restrict out = c->out;
    const void *from = c->pd ? (const void *)c->pd : (const void *)c->pf;
    double m0 = 0, m1 = 0, m2 = 0, m3 = 0;
    int b0 = 0, b1 = 0, b2 = 0, b3 = 0;
#ifdef HAVE_COPY_VARIANTS
    if (c->pd && c->isa) /* whole vectors, the rest below */
        first = c->isa == 2 ? copy_doubles_avx512(c->pd, out, first, end, &m1, &b1)
                            : copy_doubles_avx2(c->pd, out, first, end, &m1, &b1);
#endif
    if (c->pd) COPY_VALUES(double);
    else COPY_VALUES(float);
    m0 = m1 > m0 ? m1 : m0, m2 = m3 > m2 ? m3 : m2, m0 = m2 > m0 ? m2 : m0;
    uint64_t largest;
    memcpy(&largest, &m0, sizeof largest);
    if (b0 | b1 | b2 | b3) __atomic_store_n(&c->bad, 1, __ATOMIC_RELAXED);
    uint64_t seen = __atomic_load_n(&c->max_bits, __ATOMIC_RELAXED);
    while (largest > seen &&
           !__atomic_compare_exchange_n(&c->max_bits, &seen, largest, 0, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {}
}
#undef COPY_ONE
#undef COPY_VALUES

int cd_copy_points_on(int isa, cd_host_pool *pool, double *out, const double *pd, const float *pf, int64_t n,
                      double *max_abs)
{
    copy_job c = {out, pd, pf, 3 * n, 0, 0, 0};
    c.isa = cd_host_vector_isa(isa);
    const int64_t slices = (c.values + COPY_SLICE_VALUES - 1) / COPY_SLICE_VALUES; /* n < 2^31: an int */
    cd_host_parallel(pool, (int)slices, copy_slice, &c);                           /* one slice: no thread */
    memcpy(max_abs, &c.max_bits, sizeof *max_abs);
    return !c.bad;
}

static int copy_points(cd_context *ctx, double *out, const double *pd, const float *pf, int64_t n, double *max_abs)
{
    return cd_copy_points_on(2, cd_context_pool(ctx), out, pd, pf, n, max_abs);
}

static cd_status bind_common(cd_context *ctx, const cd_cage *cage, const double *pd, const float *pf, int64_t n,
                             cd_binding **out)
{
    if (!out) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_bind: out is NULL");
    *out = NULL;
    if (!ctx || !cage || (!pd && !pf && n > 0))
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_bind: NULL context, cage or points");
    if (n < 1 || n > (int64_t)INT32_MAX - CD_TILE)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_bind: point count %" PRId64 " out of range (1 .. %d)", n,
                       INT32_MAX - CD_TILE);
    const double started = cd_now();
    cd_binding *b;
    cd_status st = cd_binding_alloc(ctx, n, cage->vertex_count, cage->triangle_count, ctx->options.precision, &b);
    if (st != CD_OK) return st;
    double max_abs;
    if (!copy_points(ctx, b->rest_points, pd, pf, n, &max_abs)) { /* the first bad one named */
        int64_t i = 0;
        while (isfinite(b->rest_points[i])) i++;
        cd_binding_destroy(b);
        return cd_fail(ctx, CD_ERR_INPUT, "point %" PRId64 " has a non-finite coordinate (%g)", i / 3,
                       pd ? pd[i] : (double)pf[i]);
    }
    st = cd_check_far_points(ctx, cage, ctx->options.precision, b->rest_points, NULL, n, max_abs);
    if (st != CD_OK) {
        cd_binding_destroy(b);
        return st;
    }
    memcpy(b->rest_cage, cage->vertices, sizeof(double) * 3 * (size_t)cage->vertex_count);
    memcpy(b->cage_triangles, cage->triangles, sizeof(int32_t) * 3 * (size_t)cage->triangle_count);
    cd_bind_timings t = {.struct_size = sizeof t, .pairs = n * cage->triangle_count};
    cd_cage_geometry g;
    st = cd_geometry_build(ctx, cage->vertices, cage->vertex_count, cage->triangles, cage->triangle_count, &g);
    double backend = 0; /* seconds in the backend's bind */
    if (st == CD_OK) {
        if (ctx->options.backend == CD_BACKEND_OPENCL) st = cd_bind_opencl_prepare(ctx, &g, b, &t);
        const double backend_started = cd_now();
        if (st == CD_OK)
            st = ctx->options.backend == CD_BACKEND_REFERENCE ? cd_bind_reference(ctx, &g, b)
                                                              : cd_bind_opencl(ctx, &g, b);
        backend = cd_now() - backend_started;
        cd_geometry_free(&g);
    }
    if (st != CD_OK) {
        cd_binding_destroy(b);
        return st;
    }
    if (b->near_surface_count > 0)
        cd_log(ctx, CD_LOG_WARNING,
               "%" PRId64 " of %" PRId64 " points lie within 1e-6 of the cage's diagonal of its surface: their "
               "weights change steeply with position (on the surface they are the surface interpolation)",
               b->near_surface_count, b->point_count);
    /* the parts add up to the whole: the backend's clean-up counts as
     * normalisation (its last phase), the rest of the call as preparation */
    t.kernel = b->timings.kernel;
    t.careful = b->timings.careful;
    t.normalize = backend - t.kernel - t.careful;
    t.careful_pairs = b->timings.careful_pairs;
    t.recomputed_points = b->timings.recomputed_points;
    t.total = cd_now() - started;
    t.bind = t.total - t.device - t.kernels;
    t.prepare = t.bind - backend;
    b->timings = t;
    *out = b;
    return CD_OK;
}

cd_status cd_binding_timings(cd_context *ctx, const cd_binding *b, cd_bind_timings *timings)
{
    if (!b || !timings) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_timings: NULL binding or timings");
    if (cd_struct_size_check(ctx, NULL, 0, "cd_binding_timings: timings", timings,
                             CD_STRUCT_MIN(cd_bind_timings, recomputed_points), sizeof *timings) != CD_OK)
        return CD_ERR_ARGUMENT;
    cd_bind_timings full = b->timings;
    full.struct_size = sizeof full;
    cd_struct_write(timings, &full, sizeof full);
    return CD_OK;
}

cd_status cd_bind(cd_context *ctx, const cd_cage *cage, const double *points, int64_t n, cd_binding **out)
{
    return bind_common(ctx, cage, points, NULL, n, out);
}

cd_status cd_bind_f(cd_context *ctx, const cd_cage *cage, const float *points, int64_t n, cd_binding **out)
{
    return bind_common(ctx, cage, NULL, points, n, out);
}

int64_t cd_binding_point_count(const cd_binding *b) { return b ? b->point_count : 0; }
int64_t cd_binding_near_surface_count(const cd_binding *b) { return b ? b->near_surface_count : 0; }
int64_t cd_binding_cage_vertex_count(const cd_binding *b) { return b ? b->cage_vertex_count : 0; }
int64_t cd_binding_cage_triangle_count(const cd_binding *b) { return b ? b->cage_triangle_count : 0; }
cd_precision cd_binding_precision(const cd_binding *b) { return b ? b->precision : CD_PRECISION_SINGLE; }
const double *cd_binding_rest_cage(const cd_binding *b) { return b ? b->rest_cage : NULL; }
const int32_t *cd_binding_cage_triangles(const cd_binding *b) { return b ? b->cage_triangles : NULL; }
const double *cd_binding_rest_points(const cd_binding *b) { return b ? b->rest_points : NULL; }

cd_status cd_model_triangles_replace(cd_context *ctx, const char *fn, const int32_t *tris, int64_t count,
                                     int64_t point_count, int32_t **triangles, int64_t *triangle_count)
{
    if ((!tris && count > 0) || count < 0) return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: bad argument", fn);
    for (int64_t i = 0; i < 3 * count; i++)
        if (tris[i] < 0 || tris[i] >= point_count)
            return cd_fail(ctx, CD_ERR_INPUT, "triangle %lld refers to point %d, but there are %lld",
                           (long long)(i / 3), tris[i], (long long)point_count);
    int32_t *copy = NULL;
    if (count > 0) {
        copy = cd_malloc_array((size_t)count * 3, sizeof *copy);
        if (!copy) return cd_fail_alloc(ctx, "the model triangles", (size_t)count * 3, sizeof *copy);
        memcpy(copy, tris, sizeof *copy * 3 * (size_t)count);
    }
    free(*triangles);
    *triangles = copy;
    *triangle_count = count;
    return CD_OK;
}

cd_status cd_binding_set_triangles(cd_context *ctx, cd_binding *b, const int32_t *tris, int64_t count)
{
    if (!b) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_set_triangles: bad argument");
    return cd_model_triangles_replace(ctx, "cd_binding_set_triangles", tris, count, b->point_count, &b->model_triangles,
                                      &b->model_triangle_count);
}

const int32_t *cd_binding_triangles(const cd_binding *b, int64_t *count)
{
    if (count) *count = b ? b->model_triangle_count : 0;
    return b ? b->model_triangles : NULL;
}

cd_status cd_binding_weights(cd_context *ctx, const cd_binding *b, int64_t point, double *row, size_t cap)
{
    if (!b || !row) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_weights: NULL binding or row");
    if (point < 0 || point >= b->point_count)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_weights: point %" PRId64 " is outside 0..%" PRId64, point,
                       b->point_count - 1);
    if (cap < (size_t)b->cage_vertex_count)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_weights: the row holds %zu values, %d needed", cap,
                       b->cage_vertex_count);
    for (int32_t v = 0; v < b->cage_vertex_count; v++) {
        row[v] = cd_weight_load(b, cd_weight_index(point, v, b->cage_vertex_count));
    }
    return CD_OK;
}

cd_status cd_binding_check_cage(cd_context *ctx, const cd_binding *b, const double *verts, int64_t nv,
                                const int32_t *tris, int64_t nt)
{
    if (!b || !verts) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_check_cage: NULL argument");
    if (nv != b->cage_vertex_count)
        return cd_fail(ctx, CD_ERR_INPUT, "the deformed cage has %" PRId64 " vertices, the bound cage %d", nv,
                       b->cage_vertex_count);
    if (tris) {
        if (nt != b->cage_triangle_count)
            return cd_fail(ctx, CD_ERR_INPUT, "the deformed cage has %" PRId64 " triangles, the bound cage %d", nt,
                           b->cage_triangle_count);
        /* the bound cage may have been reoriented as a whole: accept all
         * triangles as bound or all flipped, not a mix */
        int orientation = 0; /* 1 same, 2 flipped */
        for (int32_t t = 0; t < nt; t++) {
            const int32_t *p = tris + 3 * t, *q = b->cage_triangles + 3 * t;
            int same = p[0] == q[0] && p[1] == q[1] && p[2] == q[2];
            int flipped = p[0] == q[0] && p[1] == q[2] && p[2] == q[1];
            if (orientation == 0 && (same || flipped)) orientation = same ? 1 : 2;
            if (same && flipped) continue; /* impossible for a valid triangle */
            if ((same && orientation == 2) || (flipped && orientation == 1))
                return cd_fail(ctx, CD_ERR_INPUT,
                               "triangle %d of the deformed cage is (%d %d %d): its orientation differs from the "
                               "other triangles' relative to the bound cage",
                               t, p[0], p[1], p[2]);
            if (!same && !flipped)
                return cd_fail(ctx, CD_ERR_INPUT,
                               "triangle %d of the deformed cage is (%d %d %d), the bound cage has (%d %d %d) "
                               ": the topology differs",
                               t, p[0], p[1], p[2], q[0], q[1], q[2]);
        }
    }
    for (int32_t i = 0; i < 3 * nv; i++)
        if (!isfinite(verts[i]))
            return cd_fail(ctx, CD_ERR_INPUT, "deformed cage vertex %d has a non-finite coordinate", i / 3);
    return CD_OK;
}

/* A deformed cage of the caller: doubles or floats (one of the two is NULL)
 * and the caller's length in values. */
typedef struct cage_input {
    const double *d;
    const float *f;
    size_t len;
} cage_input;

/* Refuses a NULL or too short cage array (frames cages of the binding's size)
 * and non-finite coordinates; *need receives the values read. */
static cd_status check_cages(cd_context *ctx, const char *fn, const cd_binding *b, int64_t frames, cage_input in,
                             size_t *need)
{
    const size_t per = 3 * (size_t)b->cage_vertex_count;
    *need = per * (size_t)frames;
    if (!in.d && !in.f) return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: the deformed cage is NULL", fn);
    if (in.len < *need) {
        if (frames == 1)
            return cd_fail(ctx, CD_ERR_ARGUMENT,
                           "%s: the deformed cage has %zu values, the bound cage needs %zu (%d vertices x 3)", fn,
                           in.len, *need, b->cage_vertex_count);
        return cd_fail(ctx, CD_ERR_ARGUMENT,
                       "%s: the deformed cages have %zu values, %" PRId64 " frames x %d vertices x 3 = %zu needed", fn,
                       in.len, frames, b->cage_vertex_count, *need);
    }
    for (size_t i = 0; i < *need; i++) {
        double v = in.d ? in.d[i] : (double)in.f[i];
        if (isfinite(v)) continue;
        if (frames == 1)
            return cd_fail(ctx, CD_ERR_INPUT, "deformed cage vertex %zu has a non-finite coordinate", i / 3);
        return cd_fail(ctx, CD_ERR_INPUT, "frame %zu: deformed cage vertex %zu has a non-finite coordinate", i / per,
                       i % per / 3);
    }
    return CD_OK;
}

/* The cages as doubles: the caller's array, or a widened copy of floats
 * (*owned, freed by the caller). */
static cd_status cages_as_double(cd_context *ctx, cage_input in, size_t need, const double **out, double **owned)
{
    *owned = NULL;
    *out = in.d;
    if (in.d) return CD_OK;
    double *copy = cd_malloc_array(need, sizeof *copy);
    if (!copy) return cd_fail(ctx, CD_ERR_MEMORY, "out of memory (%zu cage values)", need);
    for (size_t i = 0; i < need; i++) copy[i] = (double)in.f[i];
    *out = *owned = copy;
    return CD_OK;
}

static cd_status evaluate_common(cd_context *ctx, const char *fn, const cd_binding *b, cage_input in, double *od,
                                 float *of, size_t cap)
{
    if (!ctx || !b || (!od && !of)) return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: NULL context, binding or output", fn);
    if (cap < (size_t)b->point_count * 3)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: output holds %zu values, %" PRId64 " needed", fn, cap,
                       b->point_count * 3);
    size_t need;
    cd_status st = check_cages(ctx, fn, b, 1, in, &need);
    if (st != CD_OK) return st;
    const double *cage;
    double *owned;
    if ((st = cages_as_double(ctx, in, need, &cage, &owned)) != CD_OK) return st;
    st = ctx->options.backend == CD_BACKEND_REFERENCE ? cd_evaluate_reference(ctx, b, cage, od, of)
                                                      : cd_evaluate_opencl(ctx, b, cage, od, of);
    free(owned);
    return st;
}

cd_status cd_evaluate(cd_context *ctx, const cd_binding *b, const double *cage, size_t cage_len, double *out,
                      size_t cap)
{
    return evaluate_common(ctx, "cd_evaluate", b, (cage_input){cage, NULL, cage_len}, out, NULL, cap);
}

cd_status cd_evaluate_f(cd_context *ctx, const cd_binding *b, const double *cage, size_t cage_len, float *out,
                        size_t cap)
{
    return evaluate_common(ctx, "cd_evaluate_f", b, (cage_input){cage, NULL, cage_len}, NULL, out, cap);
}

cd_status cd_evaluate_ff(cd_context *ctx, const cd_binding *b, const float *cage, size_t cage_len, float *out,
                         size_t cap)
{
    return evaluate_common(ctx, "cd_evaluate_ff", b, (cage_input){NULL, cage, cage_len}, NULL, out, cap);
}

static cd_status evaluate_batch_common(cd_context *ctx, const char *fn, const cd_binding *b, int64_t frames,
                                       cage_input in, float *out, size_t cap)
{
    if (!ctx || !b || !out || frames < 0)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: NULL context, binding or output, or a negative frame count", fn);
    if (frames == 0) return CD_OK;
    if (frames > INT32_MAX)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: %" PRId64 " frames in one call, at most %d", fn, frames, INT32_MAX);
    if (cap / 3 / (size_t)frames < (size_t)b->point_count)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: output holds %zu values, %" PRId64 " frames x %" PRId64 " x 3 needed",
                       fn, cap, frames, b->point_count);
    size_t need;
    cd_status st = check_cages(ctx, fn, b, frames, in, &need);
    if (st != CD_OK) return st;
    const double *cages;
    double *owned;
    if ((st = cages_as_double(ctx, in, need, &cages, &owned)) != CD_OK) return st;
    if (ctx->options.backend == CD_BACKEND_OPENCL) {
        st = cd_evaluate_batch_opencl(ctx, b, (int32_t)frames, cages, out);
    } else {
        for (int64_t f = 0; f < frames && st == CD_OK; f++)
            st = cd_evaluate_reference(ctx, b, cages + (size_t)f * 3 * (size_t)b->cage_vertex_count, NULL,
                                       out + (size_t)f * 3 * (size_t)b->point_count);
    }
    free(owned);
    return st;
}

cd_status cd_evaluate_batch(cd_context *ctx, const cd_binding *b, int64_t frames, const double *cages, size_t cages_len,
                            float *out, size_t cap)
{
    return evaluate_batch_common(ctx, "cd_evaluate_batch", b, frames, (cage_input){cages, NULL, cages_len}, out, cap);
}

cd_status cd_evaluate_batch_ff(cd_context *ctx, const cd_binding *b, int64_t frames, const float *cages,
                               size_t cages_len, float *out, size_t cap)
{
    return evaluate_batch_common(ctx, "cd_evaluate_batch_ff", b, frames, (cage_input){NULL, cages, cages_len}, out,
                                 cap);
}
