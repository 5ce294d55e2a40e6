/* Batched interpolation on the host for CPU devices: C = W D per tile of 16
 * points, with W's tile (16 points x m vertices, 16 floats per vertex) used
 * in place as the packed A panel of a GEMM and D (m x 3 frames) packed once
 * per call into panels of 6 columns.  The micro-kernel keeps a 16 x 6 block
 * of C in 12 vector registers (AVX2: 2 x 6 ymm, plus 2 loads and a
 * broadcast = 15 of 16 registers), K blocked so the tile's slice stays in
 * L1 and D's panels in L2.  Chosen at run time: AVX2 + FMA, else the same
 * code for the baseline ISA. */
#include "host/host.h"
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#if defined(__x86_64__) && defined(__GNUC__)
#include <xmmintrin.h> /* SSE: part of every x86-64 */
#define HAVE_STREAM_STORES 1
#endif

#define COLS 6     /* columns of C per micro-kernel: 2 frames x xyz */
#define KBLOCK 256 /* at most this many cage vertices per K block: 16 KB of the tile's weights */
#define TILES_PER_JOB 4

typedef float v8f __attribute__((vector_size(32), aligned(32)));

/* c[col][16] += a (16 x k, 16 floats per row) * bp (k x COLS); where
 * `first` (the first K block) c = a * bp: no clearing and no loads of c. */
#define MICRO_KERNEL(name, attr)                                                                                      \
    attr static void name(const float *restrict a, const float *restrict bp, int32_t k, float *restrict c, int first) \
    {                                                                                                                 \
        v8f c00 = {0}, c01 = {0}, c10 = {0}, c11 = {0}, c20 = {0}, c21 = {0}, c30 = {0}, c31 = {0}, c40 = {0};        \
        v8f c41 = {0}, c50 = {0}, c51 = {0};                                                                          \
        if (!first) {                                                                                                 \
            memcpy(&c00, c + 0, 32), memcpy(&c01, c + 8, 32), memcpy(&c10, c + 16, 32);                               \
            memcpy(&c11, c + 24, 32), memcpy(&c20, c + 32, 32), memcpy(&c21, c + 40, 32);                             \
            memcpy(&c30, c + 48, 32), memcpy(&c31, c + 56, 32), memcpy(&c40, c + 64, 32);                             \
            memcpy(&c41, c + 72, 32), memcpy(&c50, c + 80, 32), memcpy(&c51, c + 88, 32);                             \
        }                                                                                                             \
        for (int32_t v = 0; v < k; v++) {                                                                             \
            v8f a0, a1;                                                                                               \
            memcpy(&a0, a + 16 * (size_t)v, 32);                                                                      \
            memcpy(&a1, a + 16 * (size_t)v + 8, 32);                                                                  \
            const float *b = bp + COLS * (size_t)v;                                                                   \
            c00 += a0 * b[0], c01 += a1 * b[0];                                                                       \
            c10 += a0 * b[1], c11 += a1 * b[1];                                                                       \
            c20 += a0 * b[2], c21 += a1 * b[2];                                                                       \
            c30 += a0 * b[3], c31 += a1 * b[3];                                                                       \
            c40 += a0 * b[4], c41 += a1 * b[4];                                                                       \
            c50 += a0 * b[5], c51 += a1 * b[5];                                                                       \
        }                                                                                                             \
        memcpy(c + 0, &c00, 32), memcpy(c + 8, &c01, 32), memcpy(c + 16, &c10, 32);                                   \
        memcpy(c + 24, &c11, 32), memcpy(c + 32, &c20, 32), memcpy(c + 40, &c21, 32);                                 \
        memcpy(c + 48, &c30, 32), memcpy(c + 56, &c31, 32), memcpy(c + 64, &c40, 32);                                 \
        memcpy(c + 72, &c41, 32), memcpy(c + 80, &c50, 32), memcpy(c + 88, &c51, 32);                                 \
    }

/* row[3 l + k] = r[3 l + k] + c[k][l] for a whole tile (xyz interleaved);
 * fixed bounds so the compiler vectorises the interleave. */
#define ASSEMBLE(name, attr)                                                                     \
    attr static void name(const float *restrict c, const float *restrict r, float *restrict row) \
    {                                                                                            \
        for (int l = 0; l < CD_TILE; l++) {                                                      \
            row[3 * l] = r[3 * l] + c[l];                                                        \
            row[3 * l + 1] = r[3 * l + 1] + c[CD_TILE + l];                                      \
            row[3 * l + 2] = r[3 * l + 2] + c[2 * CD_TILE + l];                                  \
        }                                                                                        \
    }

#if defined(__x86_64__) && defined(__GNUC__)
#ifndef __clang__ /* clang takes the target attributes alone */
#pragma GCC push_options
#pragma GCC optimize("O3", "fp-contract=fast")
#endif
MICRO_KERNEL(micro_avx2, __attribute__((target("avx2,fma"))))
ASSEMBLE(assemble_avx2, __attribute__((target("avx2,fma"))))
#ifndef __clang__
#pragma GCC pop_options
#endif
#define HAVE_AVX2_VARIANT 1
#endif
MICRO_KERNEL(micro_generic, )
ASSEMBLE(assemble_generic, )

typedef void (*micro_fn)(const float *, const float *, int32_t, float *, int);
typedef void (*assemble_fn)(const float *, const float *, float *);

typedef struct {
    const cd_binding *b;
    int32_t frames, panels; /* panels of COLS columns */
    int32_t kblock;         /* cage vertices per K block: m in equal blocks of at most KBLOCK */
    const float *packed;    /* [panel][vertex][COLS] */
    float *out;
    micro_fn micro;
    assemble_fn assemble;
} batch_job;

/* count floats of row into out: streaming stores (no read for ownership:
 * the output is written once and is often larger than the caches) where
 * out is 16-byte aligned, plain copies otherwise. */
static void store_run(float *out, const float *row, size_t count)
{
#ifdef HAVE_STREAM_STORES
    size_t i = 0;
    if (((uintptr_t)out & 15) == 0) {
        for (; i + 4 <= count; i += 4) _mm_stream_ps(out + i, _mm_loadu_ps(row + i));
    }
    memcpy(out + i, row + i, (count - i) * sizeof(float));
#else
    memcpy(out, row, count * sizeof(float));
#endif
}

/* C for one tile (all panels), then rest + C into out. */
static void batch_tile(const batch_job *j, int64_t tile, float *c)
{
    const cd_binding *b = j->b;
    const int32_t m = b->cage_vertex_count;
    const float *w = (const float *)b->weights + (size_t)tile * (size_t)m * CD_TILE;
    if (m == 0) memset(c, 0, sizeof(float) * (size_t)j->panels * COLS * CD_TILE);
    for (int32_t k0 = 0; k0 < m; k0 += j->kblock) {
        const int32_t kn = m - k0 < j->kblock ? m - k0 : j->kblock;
        for (int32_t p = 0; p < j->panels; p++)
            j->micro(w + (size_t)k0 * CD_TILE, j->packed + ((size_t)p * (size_t)m + (size_t)k0) * COLS, kn,
                     c + (size_t)p * COLS * CD_TILE, k0 == 0);
    }
    const int64_t first = tile * CD_TILE, n = b->point_count;
    const int lanes = n - first < CD_TILE ? (int)(n - first) : CD_TILE;
    float r[3 * CD_TILE] = {0}; /* the tile's rest points as float */
    for (int i = 0; i < 3 * lanes; i++) r[i] = (float)b->rest_points[3 * (size_t)first + (size_t)i];
    for (int32_t f = 0; f < j->frames; f++) {
        /* frame f is columns 3f .. 3f+2: panel f / 2, columns 3 (f % 2) .. */
        const float *cc = c + ((size_t)(f / 2) * COLS + (size_t)(3 * (f % 2))) * CD_TILE;
        float row[3 * CD_TILE];
        if (lanes == CD_TILE) j->assemble(cc, r, row);
        else
            for (int l = 0; l < lanes; l++)
                for (int k = 0; k < 3; k++) row[3 * l + k] = r[3 * l + k] + cc[k * CD_TILE + l];
        store_run(j->out + ((size_t)f * (size_t)n + (size_t)first) * 3, row, 3 * (size_t)lanes);
    }
}

typedef struct {
    const batch_job *job;
    float *scratch[64];
    int64_t tiles, next_job;
} batch_ctx;

/* One thread: takes the next TILES_PER_JOB tiles until none is left (the
 * threads finish together even where another process takes a core). */
static void batch_worker(void *arg, int index, int thread)
{
    batch_ctx *x = arg;
    float *c = x->scratch[thread];
    (void)index;
    for (;;) {
        const int64_t first = TILES_PER_JOB * __atomic_fetch_add(&x->next_job, 1, __ATOMIC_RELAXED);
        if (first >= x->tiles) break;
        for (int64_t t = first; t < x->tiles && t < first + TILES_PER_JOB; t++) batch_tile(x->job, t, c);
    }
#ifdef HAVE_STREAM_STORES
    _mm_sfence(); /* the streaming stores visible before the thread is joined */
#endif
}

static int use_avx2(void)
{
#ifdef HAVE_AVX2_VARIANT
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
    return 0;
#endif
}

const char *cd_host_batch_path(void)
{
    return use_avx2() ? "host GEMM over the tiled weights (AVX2+FMA micro-kernel)"
                      : "host GEMM over the tiled weights (baseline-ISA micro-kernel)";
}

int cd_host_batch(const cd_binding *b, int32_t frames, const double *cages, float *out)
{
    const int32_t m = b->cage_vertex_count, panels = (3 * frames + COLS - 1) / COLS;
    float *packed = calloc((size_t)panels * (size_t)m * COLS, sizeof(float));
    batch_ctx x;
    memset(&x, 0, sizeof x);
    const int threads = cd_host_threads();
    int ok = packed != NULL;
    for (int t = 0; t < threads && ok; t++)
        ok = (x.scratch[t] = malloc(sizeof(float) * (size_t)panels * COLS * CD_TILE)) != NULL;
    if (ok) {
        for (int32_t f = 0; f < frames; f++)
            for (int32_t v = 0; v < m; v++)
                for (int k = 0; k < 3; k++) {
                    const int32_t col = 3 * f + k;
                    packed[((size_t)(col / COLS) * (size_t)m + (size_t)v) * COLS + (size_t)(col % COLS)] =
                        (float)(cages[((size_t)f * (size_t)m + (size_t)v) * 3 + (size_t)k] - b->rest_cage[3 * v + k]);
                }
        const int32_t kblocks = (m + KBLOCK - 1) / KBLOCK;
        batch_job job = {b,      frames, panels,        kblocks ? (m + kblocks - 1) / kblocks : 1,
                         packed, out,    micro_generic, assemble_generic};
#ifdef HAVE_AVX2_VARIANT
        if (use_avx2()) job.micro = micro_avx2, job.assemble = assemble_avx2;
#endif
        x.job = &job;
        x.tiles = b->tile_count;
        const int64_t jobs = (b->tile_count + TILES_PER_JOB - 1) / TILES_PER_JOB;
        cd_host_parallel(jobs < threads ? (int)jobs : threads, batch_worker, &x);
    }
    for (int t = 0; t < threads; t++) free(x.scratch[t]);
    free(packed);
    return ok ? 0 : -1;
}
