/* Single-frame interpolation on the host for CPU devices: V = rest + W d per
 * tile, streaming the tiled weights once, tiles shared out over the threads.
 * The same arithmetic, in the same order, as the OpenCL kernel
 * mvc_interpolate (fused multiply-adds in float over the cage vertices in
 * order, the rest points added in double), so the results are the same.
 *
 * What makes it fast (bench_core, same-process A/B): two tiles at once (two
 * weight streams and twelve independent FMA chains per thread: one tile's
 * six chains of 4-cycle FMAs do not keep enough loads in flight), each
 * weight vector loaded once (IN_REGISTER_AVX), the epilogue in registers
 * (widened, interleaved and added to the rest points, AVX2 or AVX-512F, for
 * double and float output: on AMD Zen 3 1.09-1.36x over the first version of
 * it, which went through the stack, and 1.15-1.18x over the compiler's
 * vectorisation through buffers for float output), and streaming stores
 * for outputs that do not stay in the caches anyway (no read for
 * ownership: a third less traffic for the output). */
#include "host/host.h"
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#if defined(__x86_64__) && defined(__GNUC__)
#include <emmintrin.h> /* SSE2: part of every x86-64 */
#define HAVE_STREAM_STORES 1
#endif

/* a job: at least this many tiles and about JOB_BYTES of weights (runs
 * long enough for the prefetchers, jobs enough to share out: a 13 MB frame
 * is 52 of them; 1 MB jobs left one thread up to 40 us behind the other,
 * igea-44 0.434 against 0.400 ms, medians of 5 runs) */
#define MIN_TILES_PER_JOB 16
#define JOB_BYTES ((size_t)1 << 18)
/* below this many weight bytes one thread does it (a thread start costs
 * more than the streaming) */
#define PARALLEL_BYTES ((size_t)1 << 20)
/* Streaming stores from this many bytes moved a frame (weights, rest
 * points, output): beyond a 32 MB last-level cache the output is evicted
 * before anyone reads it.  A constant: asking the C library for the cache
 * size reads sysfs (8 us a call), and may report the whole package's
 * (256 MB for this 2-core virtual machine on a 32 MB part). */
#define STREAM_BYTES (32.0 * 1048576)

typedef float v8f __attribute__((vector_size(32), aligned(32)));

/* Keeps a just-loaded weight vector in a register.  With only 16 vector
 * registers (AVX2) the compiler otherwise folds each weight load into the
 * three FMAs that use it: three loads of every weight vector (15 loads for
 * 12 FMAs a cage vertex instead of 7), which on AMD Zen 3 made the load
 * ports, not the FMAs, the bound: the kernel alone over 1-10 MB of weights
 * 1.16-1.30x faster this way, whole frames 1.00-1.02x (their epilogue's
 * rest points and output cost as much as the weights there). */
#define IN_REGISTER_AVX(v) __asm__("" : "+x"(v)) /* in a target("avx2") function only */
#define IN_REGISTER_ANY(v) (void)(v)

/* One weight vector at p (held by keep) times the vertex's displacement
 * (bx, by, bz) into the accumulators X, Y, Z. */
#define WEIGHT_FMA(keep, p, X, Y, Z) \
    do {                             \
        v8f a_;                      \
        memcpy(&a_, p, 32);          \
        keep(a_);                    \
        X += a_ * bx;                \
        Y += a_ * by;                \
        Z += a_ * bz;                \
    } while (0)

/* o = W_tile d and o2 = W_tile2 d for the 16 points of two tiles (dx[16]
 * dy[16] dz[16] each): 12 accumulators, the vertex's 3 broadcasts and one
 * weight vector at a time, the 16 registers of AVX2. */
#define PAIR_KERNEL(name, attr, keep)                                                                            \
    attr static void name(const float *restrict w, const float *restrict w2, const float *restrict d, int32_t m, \
                          float *restrict o, float *restrict o2)                                                 \
    {                                                                                                            \
        v8f x0 = {0}, x1 = {0}, y0 = {0}, y1 = {0}, z0 = {0}, z1 = {0};                                          \
        v8f X0 = {0}, X1 = {0}, Y0 = {0}, Y1 = {0}, Z0 = {0}, Z1 = {0};                                          \
        for (int32_t v = 0; v < m; v++) {                                                                        \
            const float *dv = d + 3 * (size_t)v;                                                                 \
            const v8f bx = {dv[0], dv[0], dv[0], dv[0], dv[0], dv[0], dv[0], dv[0]};                             \
            const v8f by = {dv[1], dv[1], dv[1], dv[1], dv[1], dv[1], dv[1], dv[1]};                             \
            const v8f bz = {dv[2], dv[2], dv[2], dv[2], dv[2], dv[2], dv[2], dv[2]};                             \
            WEIGHT_FMA(keep, w + 16 * (size_t)v, x0, y0, z0);                                                    \
            WEIGHT_FMA(keep, w + 16 * (size_t)v + 8, x1, y1, z1);                                                \
            WEIGHT_FMA(keep, w2 + 16 * (size_t)v, X0, Y0, Z0);                                                   \
            WEIGHT_FMA(keep, w2 + 16 * (size_t)v + 8, X1, Y1, Z1);                                               \
        }                                                                                                        \
        memcpy(o, &x0, 32), memcpy(o + 8, &x1, 32), memcpy(o + 16, &y0, 32);                                     \
        memcpy(o + 24, &y1, 32), memcpy(o + 32, &z0, 32), memcpy(o + 40, &z1, 32);                               \
        memcpy(o2, &X0, 32), memcpy(o2 + 8, &X1, 32), memcpy(o2 + 16, &Y0, 32);                                  \
        memcpy(o2 + 24, &Y1, 32), memcpy(o2 + 32, &Z0, 32), memcpy(o2 + 40, &Z1, 32);                            \
    }

/* o = W_tile d for the 16 points of one tile. */
#define TILE_KERNEL(name, attr, keep)                                                                     \
    attr static void name(const float *restrict w, const float *restrict d, int32_t m, float *restrict o) \
    {                                                                                                     \
        v8f x0 = {0}, x1 = {0}, y0 = {0}, y1 = {0}, z0 = {0}, z1 = {0};                                   \
        for (int32_t v = 0; v < m; v++) {                                                                 \
            const float *dv = d + 3 * (size_t)v;                                                          \
            const v8f bx = {dv[0], dv[0], dv[0], dv[0], dv[0], dv[0], dv[0], dv[0]};                      \
            const v8f by = {dv[1], dv[1], dv[1], dv[1], dv[1], dv[1], dv[1], dv[1]};                      \
            const v8f bz = {dv[2], dv[2], dv[2], dv[2], dv[2], dv[2], dv[2], dv[2]};                      \
            WEIGHT_FMA(keep, w + 16 * (size_t)v, x0, y0, z0);                                             \
            WEIGHT_FMA(keep, w + 16 * (size_t)v + 8, x1, y1, z1);                                         \
        }                                                                                                 \
        memcpy(o, &x0, 32), memcpy(o + 8, &x1, 32), memcpy(o + 16, &y0, 32);                              \
        memcpy(o + 24, &y1, 32), memcpy(o + 32, &z0, 32), memcpy(o + 40, &z1, 32);                        \
    }

/* v[3 l + k] = r[3 l + k] + (double)o[k][l] for a whole tile; fixed bounds
 * so the compiler vectorises the interleave and the widening. */
#define ADD_REST(name, attr)                                                                     \
    attr static void name(const float *restrict o, const double *restrict r, double *restrict v) \
    {                                                                                            \
        float f[3 * CD_TILE];                                                                    \
        for (int l = 0; l < CD_TILE; l++) {                                                      \
            f[3 * l] = o[l];                                                                     \
            f[3 * l + 1] = o[CD_TILE + l];                                                       \
            f[3 * l + 2] = o[2 * CD_TILE + l];                                                   \
        }                                                                                        \
        for (int i = 0; i < 3 * CD_TILE; i++) v[i] = r[i] + (double)f[i];                        \
    }

#if defined(__x86_64__) && defined(__GNUC__)
#ifndef __clang__ /* clang takes the target attributes alone */
#pragma GCC push_options
#pragma GCC optimize("O3", "fp-contract=fast")
#endif
PAIR_KERNEL(pair_avx2, __attribute__((target("avx2,fma"))), IN_REGISTER_AVX)
TILE_KERNEL(tile_avx2, __attribute__((target("avx2,fma"))), IN_REGISTER_AVX)
ADD_REST(add_rest_avx2, __attribute__((target("avx2,fma"))))
#ifndef __clang__
#pragma GCC pop_options
#endif
#define HAVE_AVX2_VARIANT 1
#include <immintrin.h>

/* Four points' x y z (float, CD_TILE apart) widened, interleaved and added
 * to their rest points: whole statements, no array of the three results
 * and the store chosen outside the loop (through a stack array with the
 * streaming test per store, GCC's code took 24 ns a tile from L1 against
 * 6-11 ns). */
#define FINISH_FOUR_AVX2(store)                                                                                \
    for (int l = 0; l < CD_TILE; l += 4) {                                                                     \
        const __m256d x = _mm256_cvtps_pd(_mm_loadu_ps(o + l));                                                \
        const __m256d y = _mm256_cvtps_pd(_mm_loadu_ps(o + CD_TILE + l));                                      \
        const __m256d z = _mm256_cvtps_pd(_mm_loadu_ps(o + 2 * CD_TILE + l));                                  \
        const __m256d xy = _mm256_unpacklo_pd(x, y);     /* x0 y0 x2 y2 */                                     \
        const __m256d zx = _mm256_shuffle_pd(z, x, 0xA); /* z0 x1 z2 x3 */                                     \
        const __m256d yz = _mm256_shuffle_pd(y, z, 0xF); /* y1 z1 y3 z3 */                                     \
        store(3 * l, _mm256_add_pd(_mm256_loadu_pd(r + 3 * l), _mm256_permute2f128_pd(xy, zx, 0x20)));         \
        store(3 * l + 4, _mm256_add_pd(_mm256_loadu_pd(r + 3 * l + 4), _mm256_permute2f128_pd(yz, xy, 0x30))); \
        store(3 * l + 8, _mm256_add_pd(_mm256_loadu_pd(r + 3 * l + 8), _mm256_permute2f128_pd(zx, yz, 0x31))); \
    }
/* the stores: 4 doubles at v + i, or 4 floats (rounded as (float)) at f + i */
#define STORE_D(i, sum) _mm256_storeu_pd(v + (i), sum)
#define STREAM_D(i, sum) _mm256_stream_pd(v + (i), sum)
#define STORE_F(i, sum) _mm_storeu_ps(f + (i), _mm256_cvtpd_ps(sum))
#define STREAM_F(i, sum) _mm_stream_ps(f + (i), _mm256_cvtpd_ps(sum))

/* ADD_REST and the store of a whole tile in one pass, for double output:
 * the displacements widened, interleaved x y z in registers, the rest
 * points added (the same operation, so the same bits) and the tile stored
 * (streaming where stream; v must then be aligned to the vector).  The
 * three passes through buffers on the stack had been a quarter of a
 * 24-vertex cage's frame (dragon200k-44). */
__attribute__((target("avx2"))) static void finish_full_avx2(const float *o, const double *r, double *v, int stream)
{
    if (stream) FINISH_FOUR_AVX2(STREAM_D)
    else FINISH_FOUR_AVX2(STORE_D)
}

/* The same for float output: the sum in double rounded to float, as
 * add_rest and store_tile round it (f aligned to 16 bytes where stream). */
__attribute__((target("avx2"))) static void finish_float_avx2(const float *o, const double *r, float *f, int stream)
{
    if (stream) FINISH_FOUR_AVX2(STREAM_F)
    else FINISH_FOUR_AVX2(STORE_F)
}

/* out0 = x0 y0 z0 x1 y1 z1 x2 y2, out1 = z2 x3 y3 z3 x4 y4 z4 x5, out2 = y5
 * z5 x6 y6 z6 x7 y7 z7: x and y by two-source permutes (y from 8 on), z
 * merged into its lanes.  Whole statements with constant indices and
 * masks, the store chosen outside the loop: from arrays and a loop, GCC
 * copied the six index vectors to the stack on every call. */
#define XY_INDEX_0 _mm512_setr_epi64(0, 8, 0, 1, 9, 0, 2, 10)
#define XY_INDEX_1 _mm512_setr_epi64(0, 3, 11, 0, 4, 12, 0, 5)
#define XY_INDEX_2 _mm512_setr_epi64(13, 0, 6, 14, 0, 7, 15, 0)
#define Z_INDEX_0 _mm512_setr_epi64(0, 0, 0, 0, 0, 1, 0, 0)
#define Z_INDEX_1 _mm512_setr_epi64(2, 0, 0, 3, 0, 0, 4, 0)
#define Z_INDEX_2 _mm512_setr_epi64(0, 5, 0, 0, 6, 0, 0, 7)
#define PART_AVX512(i, lanes) \
    _mm512_mask_permutexvar_pd(_mm512_permutex2var_pd(x, XY_INDEX_##i, y), lanes, Z_INDEX_##i, z)
#define FINISH_EIGHT_AVX512(store)                                                                   \
    for (int l = 0; l < CD_TILE; l += 8) {                                                           \
        const __m512d x = _mm512_cvtps_pd(_mm256_loadu_ps(o + l));                                   \
        const __m512d y = _mm512_cvtps_pd(_mm256_loadu_ps(o + CD_TILE + l));                         \
        const __m512d z = _mm512_cvtps_pd(_mm256_loadu_ps(o + 2 * CD_TILE + l));                     \
        store(v + 3 * l, _mm512_add_pd(_mm512_loadu_pd(r + 3 * l), PART_AVX512(0, 0x24)));           \
        store(v + 3 * l + 8, _mm512_add_pd(_mm512_loadu_pd(r + 3 * l + 8), PART_AVX512(1, 0x49)));   \
        store(v + 3 * l + 16, _mm512_add_pd(_mm512_loadu_pd(r + 3 * l + 16), PART_AVX512(2, 0x92))); \
    }

__attribute__((target("avx512f"))) static void finish_full_avx512(const float *o, const double *r, double *v,
                                                                  int stream)
{
    if (stream) FINISH_EIGHT_AVX512(_mm512_stream_pd)
    else FINISH_EIGHT_AVX512(_mm512_storeu_pd)
}
#endif
PAIR_KERNEL(pair_generic, , IN_REGISTER_ANY)
TILE_KERNEL(tile_generic, , IN_REGISTER_ANY)
ADD_REST(add_rest_generic, )

typedef void (*pair_fn)(const float *, const float *, const float *, int32_t, float *, float *);
typedef void (*tile_fn)(const float *, const float *, int32_t, float *);
typedef void (*add_rest_fn)(const float *, const double *, double *);
typedef void (*finish_full_fn)(const float *, const double *, double *, int);
typedef void (*finish_float_fn)(const float *, const double *, float *, int);

typedef struct {
    const cd_binding *b;
    const float *d;
    double *out_d;
    float *out_f;
    pair_fn pair;
    tile_fn tile;
    int64_t tiles_per_job, jobs, next_job;
    add_rest_fn add_rest;
    int stream;                   /* streaming stores (the output is 16-byte aligned and larger than the caches) */
    finish_full_fn finish_full;   /* whole tiles of double output (NULL: add_rest and store_tile) */
    size_t finish_align;          /* the alignment finish_full's streaming stores need */
    finish_float_fn finish_float; /* whole tiles of float output (NULL: add_rest and store_tile); its
                                     streaming stores need 16 bytes */
} interp_job;

/* A whole tile's 48 values into out (double or float), streaming or not. */
static void store_tile(const interp_job *j, const double *v, size_t at)
{
#ifdef HAVE_STREAM_STORES
    if (j->stream && j->out_d) {
        for (int i = 0; i < 3 * CD_TILE; i += 2) _mm_stream_pd(j->out_d + at + i, _mm_loadu_pd(v + i));
        return;
    }
    if (j->stream) {
        for (int i = 0; i < 3 * CD_TILE; i += 4)
            _mm_stream_ps(j->out_f + at + i,
                          _mm_movelh_ps(_mm_cvtpd_ps(_mm_loadu_pd(v + i)), _mm_cvtpd_ps(_mm_loadu_pd(v + i + 2))));
        return;
    }
#endif
    if (j->out_d) memcpy(j->out_d + at, v, sizeof(double) * 3 * CD_TILE);
    else
        for (int i = 0; i < 3 * CD_TILE; i++) j->out_f[at + i] = (float)v[i];
}

/* Tile t's displacements o (dx[16] dy[16] dz[16]) plus the rest points into the output. */
static void finish_tile(const interp_job *j, int64_t t, const float *o)
{
    const int64_t n = j->b->point_count, first = t * CD_TILE;
    const double *r = j->b->rest_points + 3 * (size_t)first;
    if (n - first >= CD_TILE && j->finish_full && j->out_d &&
        (!j->stream || ((uintptr_t)(j->out_d + 3 * (size_t)first) & (j->finish_align - 1)) == 0)) {
        j->finish_full(o, r, j->out_d + 3 * (size_t)first, j->stream);
        return;
    }
    if (n - first >= CD_TILE && j->finish_float && j->out_f &&
        (!j->stream || ((uintptr_t)(j->out_f + 3 * (size_t)first) & 15) == 0)) {
        j->finish_float(o, r, j->out_f + 3 * (size_t)first, j->stream);
        return;
    }
    if (n - first >= CD_TILE) {
        double v[3 * CD_TILE];
        j->add_rest(o, r, v);
        store_tile(j, v, 3 * (size_t)first);
        return;
    }
    const int lanes = (int)(n - first); /* the last tile: rest points end with the model */
    for (int l = 0; l < lanes; l++)
        for (int k = 0; k < 3; k++) {
            const double v = r[3 * l + k] + (double)o[k * CD_TILE + l];
            if (j->out_d) j->out_d[3 * (size_t)first + 3 * (size_t)l + (size_t)k] = v;
            else j->out_f[3 * (size_t)first + 3 * (size_t)l + (size_t)k] = (float)v;
        }
}

/* Tiles first .. end-1: tile first+i together with first+half+i (two
 * weight streams far enough apart for the prefetchers to follow both), an
 * odd last tile alone. */
static void interp_tiles(const interp_job *j, int64_t first, int64_t end)
{
    const int32_t m = j->b->cage_vertex_count;
    const size_t tile_floats = (size_t)m * CD_TILE;
    const float *w = j->b->weights;
    const int64_t half = (end - first) / 2;
    float o[3 * CD_TILE], o2[3 * CD_TILE];
    for (int64_t t = first; t < first + half; t++) {
        j->pair(w + (size_t)t * tile_floats, w + (size_t)(t + half) * tile_floats, j->d, m, o, o2);
        finish_tile(j, t, o);
        finish_tile(j, t + half, o2);
    }
    for (int64_t t = first + 2 * half; t < end; t++) {
        j->tile(w + (size_t)t * tile_floats, j->d, m, o);
        finish_tile(j, t, o);
    }
}

/* One thread: takes the next job until none is left (so the threads finish
 * together even where another process takes a core for a while). */
static void interp_worker(void *arg, int index, int thread)
{
    interp_job *j = arg;
    (void)index;
    (void)thread;
    for (;;) {
        const int64_t job = __atomic_fetch_add(&j->next_job, 1, __ATOMIC_RELAXED);
        if (job >= j->jobs) break;
        const int64_t first = job * j->tiles_per_job;
        interp_tiles(j, first,
                     first + j->tiles_per_job < j->b->tile_count ? first + j->tiles_per_job : j->b->tile_count);
    }
#ifdef HAVE_STREAM_STORES
    if (j->stream) _mm_sfence(); /* the streaming stores visible before the thread is joined */
#endif
}

#ifdef HAVE_STREAM_STORES
/* Streaming stores pay where everything the frame moves overflows the
 * last-level cache (dragon-44, 63 MB moved: 1.15-1.19x with them, with two
 * tiles at once); they need 16-byte alignment. */
static int use_stream_stores(const cd_binding *b, const void *out, size_t out_bytes)
{
    const double moved = (double)b->tile_count * b->cage_vertex_count * CD_TILE * sizeof(float) +
                         (double)b->point_count * 3 * sizeof(double) + (double)out_bytes;
    return ((uintptr_t)out & 15) == 0 && moved > STREAM_BYTES;
}
#endif

int cd_host_interpolate(cd_host_pool *pool, const cd_binding *b, const double *deformed, double *out_d, float *out_f)
{
    return cd_host_interpolate_on(3, pool, b, deformed, out_d, out_f);
}

int cd_host_interpolate_on(int isa, cd_host_pool *pool, const cd_binding *b, const double *deformed, double *out_d,
                           float *out_f)
{
    const int32_t m = b->cage_vertex_count;
    float *d = malloc(sizeof(float) * 3 * (size_t)(m > 0 ? m : 1));
    if (!d) return -1;
    for (int32_t i = 0; i < 3 * m; i++) d[i] = (float)(deformed[i] - b->rest_cage[i]);
    interp_job j = {b, d, out_d, out_f, pair_generic, tile_generic, 0, 0, 0, add_rest_generic, 0, NULL, 1, NULL};
#ifdef HAVE_STREAM_STORES
    const size_t out_bytes = 3 * (size_t)b->point_count * (out_d ? sizeof(double) : sizeof(float));
    j.stream = use_stream_stores(b, out_d ? (const void *)out_d : (const void *)out_f, out_bytes);
#endif
#ifdef HAVE_AVX2_VARIANT
    __builtin_cpu_init();
    if (isa >= 1 && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) {
        j.pair = pair_avx2, j.tile = tile_avx2, j.add_rest = add_rest_avx2;
        if (isa >= 2) j.finish_full = finish_full_avx2, j.finish_align = 32, j.finish_float = finish_float_avx2;
        if (isa >= 3 && __builtin_cpu_supports("avx512f")) j.finish_full = finish_full_avx512, j.finish_align = 64;
    }
#else
    (void)isa;
#endif
    const size_t tile_bytes = (size_t)m * CD_TILE * sizeof(float), bytes = (size_t)b->tile_count * tile_bytes;
    j.tiles_per_job = (int64_t)(JOB_BYTES / (tile_bytes ? tile_bytes : 1));
    if (j.tiles_per_job < MIN_TILES_PER_JOB) j.tiles_per_job = MIN_TILES_PER_JOB;
    j.jobs = (b->tile_count + j.tiles_per_job - 1) / j.tiles_per_job;
    /* the thread count reads sysfs (microseconds): only asked for work worth the threads */
    const int threads = bytes < PARALLEL_BYTES || j.jobs < 2 ? 1 : cd_host_threads();
    if (threads < 2) interp_worker(&j, 0, 0);
    else cd_host_parallel(pool, threads < j.jobs ? threads : (int)j.jobs, interp_worker, &j);
    free(d);
    return 0;
}
