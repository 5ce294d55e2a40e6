/* Batched interpolation on the host for CPU devices: C = W D per tile of 16
 * points, with W's tile (16 points x m vertices, 16 floats per vertex) used
 * in place as the packed A panel of a GEMM and D (m x 3 frames) packed once
 * per call into panels of columns.  Chosen at run time:
 * - AVX-512F (section "AVX-512F" below): a zmm is a tile's 16 points, 2
 *   tiles x 12 columns of C in 24 registers (on AVX-512 CPUs the AVX2 code
 *   ran at 0.6-0.7x OpenBLAS's AVX-512 sgemm).
 * - AVX2 + FMA, else the same code for the baseline ISA: a 16 x 6 block of
 *   C in 12 vector registers (AVX2: 2 x 6 ymm, plus 2 loads and a broadcast
 *   = 15 of 16 registers), K blocked so the tile's slice stays in L1 and
 *   D's panels in L2; a job's tiles (up to 16) staged, then each frame's
 *   run of them streamed out in whole lines (dragon-44, 64 frames, on AMD
 *   Zen 3: 80 -> 53 ms; written a tile at a time, each 192-byte piece left
 *   partial lines to the streaming stores). */
#include "host/host.h"
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h> /* SSE is part of every x86-64; AVX-512 only in functions that ask for it */
#define HAVE_STREAM_STORES 1
#endif

#define COLS 6                          /* columns of C per micro-kernel: 2 frames x xyz */
#define KBLOCK 256                      /* at most this many cage vertices per K block: 16 KB of the tile's weights */
#define TILES_PER_JOB 16                /* at most; fewer where the staging area would outgrow L2 */
#define STAGE_BYTES ((size_t)256 << 10) /* a job's staging area: frames x tiles x 192 bytes */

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
    int tiles_per_job; /* a job's output of a frame: one run of tiles_per_job x 192 bytes */
} batch_job;

/* count floats of src into dst: the 64-byte lines dst covers whole by
 * streaming stores (no read for ownership: the output is written once and
 * is often larger than the caches), the partial ones at the ends (shared
 * with the neighbouring jobs' runs) by plain copies.  A tile's 192 bytes of
 * a frame start anywhere in a line: streamed a tile at a time, their partial
 * lines went to memory in pieces. */
static void store_run(float *dst, const float *src, size_t count)
{
#ifdef HAVE_STREAM_STORES
    if (((uintptr_t)dst & 3) == 0) { /* on a float's alignment (else its lines never start on a float) */
        size_t head = (((uintptr_t)0 - (uintptr_t)dst) & 63) / sizeof(float), i;
        if (head > count) head = count;
        memcpy(dst, src, head * sizeof(float));
        for (i = head; i + 16 <= count; i += 16)
            for (int q = 0; q < 16; q += 4) _mm_stream_ps(dst + i + q, _mm_loadu_ps(src + i + q));
        memcpy(dst + i, src + i, (count - i) * sizeof(float));
        return;
    }
#endif
    memcpy(dst, src, count * sizeof(float));
}

/* C for one tile (all panels) into c, then rest + C, frame by frame, into
 * the job's staging area (frame f at stage + f * stride). */
static void batch_tile(const batch_job *j, int64_t tile, float *c, float *stage, size_t stride)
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
        float *row = stage + (size_t)f * stride;
        if (lanes == CD_TILE) j->assemble(cc, r, row);
        else
            for (int l = 0; l < lanes; l++)
                for (int k = 0; k < 3; k++) row[3 * l + k] = r[3 * l + k] + cc[k * CD_TILE + l];
    }
}

/* Tiles first .. first+count-1: each into the staging area, then each
 * frame's run of the job's points into the output. */
static void batch_job_tiles(const batch_job *j, int64_t first, int count, float *c, float *stage)
{
    const size_t stride = (size_t)j->tiles_per_job * 3 * CD_TILE;
    for (int t = 0; t < count; t++) batch_tile(j, first + t, c, stage + (size_t)t * 3 * CD_TILE, stride);
    const int64_t n = j->b->point_count, p0 = first * CD_TILE;
    const int64_t points = n - p0 < (int64_t)count * CD_TILE ? n - p0 : (int64_t)count * CD_TILE;
    for (int32_t f = 0; f < j->frames; f++)
        store_run(j->out + ((size_t)f * (size_t)n + (size_t)p0) * 3, stage + (size_t)f * stride, 3 * (size_t)points);
}

typedef struct {
    const batch_job *job;
    float *scratch[64];
    int64_t tiles, next_job;
} batch_ctx;

/* One thread: takes the next job's tiles until none is left (the threads
 * finish together even where another process takes a core). */
static void batch_worker(void *arg, int index, int thread)
{
    batch_ctx *x = arg;
    float *c = x->scratch[thread], *stage = c + (size_t)x->job->panels * COLS * CD_TILE;
    const int per = x->job->tiles_per_job;
    (void)index;
    for (;;) {
        const int64_t first = per * __atomic_fetch_add(&x->next_job, 1, __ATOMIC_RELAXED);
        if (first >= x->tiles) break;
        const int64_t left = x->tiles - first;
        batch_job_tiles(x->job, first, left < per ? (int)left : per, c, stage);
    }
#ifdef HAVE_STREAM_STORES
    _mm_sfence(); /* the streaming stores visible before the thread is joined */
#endif
}

/* ---- AVX-512F: C for two tiles x 12 columns (4 frames) in 24 zmm
 * accumulators, each step 2 loads of the tiles' weights and 12 broadcasts
 * of D per 24 FMAs.  The blocks are finished in registers (rest added, xyz
 * interleaved) into a small staging area, then copied to the output in
 * whole 64-byte lines with streaming stores (a tile's 192 bytes of a frame
 * start anywhere in a line: written a tile at a time, memcpy and partial
 * lines were 42% of dragon-44's profile). */
#ifdef HAVE_AVX2_VARIANT
#define HAVE_AVX512_VARIANT 1
#define ZCOLS 12               /* columns of C per micro-kernel: 4 frames x xyz */
#define ZKBLOCK 512            /* cage vertices per K block: D's slice (24 KB) stays in L1 */
#define ZTILES_PER_JOB 4       /* tiles per job with several K blocks: their K slices (128 KB) stay in L2 */
#define ZTILES_ONE_BLOCK 16    /* with one K block (no sums kept between blocks): 3 KB runs of output per frame */
#define ZACC (ZCOLS * CD_TILE) /* floats of a tile's 16 x 12 block of C */
#ifndef __clang__
#pragma GCC push_options
#pragma GCC optimize("O3")
#endif
#define ZATTR __attribute__((target("avx512f")))

typedef struct {
    const float *a[2]; /* the tiles' weights from the K block's first vertex */
    const float *bp;   /* D's panel from that vertex: [vertex][ZCOLS] */
    float *c[2];       /* the tiles' blocks of C between K blocks */
    const float *rest; /* last K block: the tiles' rest points [tile][48], else NULL */
    float *stage;      /* last K block: [frame of the panel][stride], tile t at + 48 t */
    size_t stride;
    int32_t k, frames; /* vertices of the K block; frames of the panel (1 .. 4) */
    int load;          /* not the first K block: c holds the sum so far */
    const char *pf;    /* or NULL: the next tiles' weights, fetched into L1 meanwhile (k x 128 bytes) */
} zblock;

/* x[16], y[16], z[16] of 16 points into 48 floats xyz xyz ..: lane i of
 * output o is point p = (16 o + i) / 3, coordinate (16 o + i) % 3: x[p] or
 * y[p] (index 16 + p) from one two-source permute, z[p] where the
 * coordinate is 2 (the mask). */
static const int32_t zixy[3][16] = {{0, 16, 0, 1, 17, 1, 2, 18, 2, 3, 19, 3, 4, 20, 4, 5},
                                    {21, 5, 6, 22, 6, 7, 23, 7, 8, 24, 8, 9, 25, 9, 10, 26},
                                    {10, 11, 27, 11, 12, 28, 12, 13, 29, 13, 14, 30, 14, 15, 31, 15}};
static const int32_t ziz[3][16] = {{0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4, 5},
                                   {5, 5, 6, 6, 6, 7, 7, 7, 8, 8, 8, 9, 9, 9, 10, 10},
                                   {10, 11, 11, 11, 12, 12, 12, 13, 13, 13, 14, 14, 14, 15, 15, 15}};
static const unsigned short zmask[3] = {0x4924, 0x2492, 0x9249};

ZATTR static inline void zinterleave(__m512 x, __m512 y, __m512 z, const float *rest, float *out)
{
    for (int o = 0; o < 3; o++) {
        const __m512 t = _mm512_permutex2var_ps(x, _mm512_loadu_si512(zixy[o]), y);
        const __m512 v = _mm512_mask_permutexvar_ps(t, zmask[o], _mm512_loadu_si512(ziz[o]), z);
        _mm512_storeu_ps(out + 16 * o, _mm512_add_ps(v, _mm512_loadu_ps(rest + 16 * o)));
    }
}

/* The accumulators are named variables, not arrays: GCC keeps an array of
 * vectors on the stack around the loop (cleared with rep stos each call). */
#define ZJ(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11)
#define ZDECL(j) __m512 c0_##j = _mm512_setzero_ps(), c1_##j = _mm512_setzero_ps();
#define ZLOAD(j)                                     \
    c0_##j = _mm512_loadu_ps(z->c[0] + CD_TILE * j); \
    if (tiles == 2) c1_##j = _mm512_loadu_ps(z->c[1] + CD_TILE * j);
#define ZFMA(j)                                                  \
    {                                                            \
        const __m512 d = _mm512_set1_ps(b[j]);                   \
        c0_##j = _mm512_fmadd_ps(x0, d, c0_##j);                 \
        if (tiles == 2) c1_##j = _mm512_fmadd_ps(x1, d, c1_##j); \
    }
#define ZSTORE(j)                                    \
    _mm512_storeu_ps(z->c[0] + CD_TILE * j, c0_##j); \
    if (tiles == 2) _mm512_storeu_ps(z->c[1] + CD_TILE * j, c1_##j);
#define ZFINISH(f, x, y, w)                                                                          \
    if (f < z->frames) {                                                                             \
        float *s = z->stage + z->stride * (size_t)f;                                                 \
        zinterleave(c0_##x, c0_##y, c0_##w, z->rest, s);                                             \
        if (tiles == 2) zinterleave(c1_##x, c1_##y, c1_##w, z->rest + 3 * CD_TILE, s + 3 * CD_TILE); \
    }

ZATTR static inline void zmicro(const zblock *z, const int tiles)
{
    ZJ(ZDECL)
    if (z->load) { ZJ(ZLOAD) }
    const float *a0 = z->a[0], *a1 = z->a[1], *bp = z->bp;
#define ZSTEP                                                                      \
    const __m512 x0 = _mm512_loadu_ps(a0 + CD_TILE * (size_t)v);                   \
    const __m512 x1 = tiles == 2 ? _mm512_loadu_ps(a1 + CD_TILE * (size_t)v) : x0; \
    const float *b = bp + ZCOLS * (size_t)v;                                       \
    ZJ(ZFMA)
    if (z->pf) {
        for (int32_t v = 0; v < z->k; v++) {
            _mm_prefetch(z->pf + 128 * (size_t)v, _MM_HINT_T0);
            _mm_prefetch(z->pf + 128 * (size_t)v + 64, _MM_HINT_T0);
            ZSTEP
        }
    } else {
        for (int32_t v = 0; v < z->k; v++) { ZSTEP }
    }
#undef ZSTEP
    if (!z->rest) {
        ZJ(ZSTORE)
        return;
    }
    ZFINISH(0, 0, 1, 2)
    ZFINISH(1, 3, 4, 5)
    ZFINISH(2, 6, 7, 8)
    ZFINISH(3, 9, 10, 11)
}

/* Not inlined: inside the job loop GCC spills an accumulator. */
ZATTR __attribute__((noinline)) static void zmicro2(const zblock *z) { zmicro(z, 2); }
ZATTR __attribute__((noinline)) static void zmicro1(const zblock *z) { zmicro(z, 1); }

/* count floats of src into dst: the 64-byte lines dst covers whole by
 * streaming stores, the partial ones at the ends (shared with the
 * neighbouring jobs' runs) by plain masked stores. */
ZATTR static void zstore_run(float *dst, const float *src, size_t count)
{
    if ((uintptr_t)dst & 3) { /* off a float's alignment (a caller's cast): its lines never start on a float */
        memcpy(dst, src, count * sizeof(float));
        return;
    }
    size_t head = (((uintptr_t)0 - (uintptr_t)dst) & 63) / sizeof(float), i = 0;
    if (head > count) head = count;
    if (head) {
        const __mmask16 mk = (__mmask16)((1u << head) - 1);
        _mm512_mask_storeu_ps(dst, mk, _mm512_maskz_loadu_ps(mk, src));
    }
    for (i = head; i + CD_TILE <= count; i += CD_TILE) _mm512_stream_ps(dst + i, _mm512_loadu_ps(src + i));
    if (i < count) {
        const __mmask16 mk = (__mmask16)((1u << (count - i)) - 1);
        _mm512_mask_storeu_ps(dst + i, mk, _mm512_maskz_loadu_ps(mk, src + i));
    }
}
typedef struct {
    const cd_binding *b;
    int32_t frames, panels; /* panels of ZCOLS columns */
    int32_t kblock;         /* cage vertices per K block: m in equal blocks of at most ZKBLOCK */
    const float *packed;    /* [panel][vertex][ZCOLS] */
    float *out;
    int tiles_per_job;
} zjob;

/* Floats of a thread's scratch: the job's blocks of C (where there are
 * several K blocks), two staging areas of a panel's 4 frames and the rest
 * points. */
static size_t zscratch_floats(const zjob *j)
{
    const size_t acc = j->kblock < j->b->cage_vertex_count ? (size_t)j->panels * ZACC : 0;
    return (size_t)j->tiles_per_job * (acc + 8 * 3 * CD_TILE + 3 * CD_TILE);
}

/* The output of a job's tiles: frames f0 .. f1-1 of panel p, from the
 * panel's staging area. */
typedef struct {
    const zjob *j;
    int64_t p0, points; /* the job's first point, its point count */
    size_t stride;      /* floats of a frame in the staging area */
} zout;

ZATTR static void zflush(const zout *o, const float *stage, int32_t p, int f0, int f1)
{
    const size_t n = (size_t)o->j->b->point_count;
    for (int f = f0; f < f1; f++)
        zstore_run(o->j->out + ((size_t)(4 * p + f) * n + (size_t)o->p0) * 3, stage + (size_t)f * o->stride,
                   3 * (size_t)o->points);
}

/* Tiles first .. first+count-1 (count <= tiles_per_job): K blocks outer,
 * then D's panels (the panel's K slice stays in L1 for the tiles), then
 * pairs of tiles.  The last K block finishes each panel's frames into one
 * of two staging areas and, between the pairs of the next panel, streams
 * the other one out: streaming stores in bursts fill the store buffer and
 * stall the FMAs, spread out they run alongside. */
ZATTR static void zjob_tiles(const zjob *j, int64_t first, int count, float *scratch)
{
    const cd_binding *b = j->b;
    const int32_t m = b->cage_vertex_count;
    const int64_t n = b->point_count, p0 = first * CD_TILE;
    const zout o = {j, p0, n - p0 < (int64_t)count * CD_TILE ? n - p0 : (int64_t)count * CD_TILE,
                    (size_t)count * 3 * CD_TILE};
    float *acc = scratch, *stage = acc + (j->kblock < m ? (size_t)count * (size_t)j->panels * ZACC : 0);
    float *rest = stage + 8 * o.stride;
    memset(rest, 0, sizeof(float) * o.stride);
    for (int64_t i = 0; i < 3 * o.points; i++) rest[i] = (float)b->rest_points[3 * (size_t)p0 + (size_t)i];
    const float *w = (const float *)b->weights + (size_t)first * (size_t)m * CD_TILE;
    const int pairs = (count + 1) / 2;
    for (int32_t k0 = 0;; k0 += j->kblock) {
        const int32_t kn = m - k0 < j->kblock ? m - k0 : j->kblock;
        const int last = k0 + kn >= m;
        for (int32_t p = 0; p < j->panels; p++) {
            zblock z;
            memset(&z, 0, sizeof z);
            z.bp = j->packed + ((size_t)p * (size_t)m + (size_t)k0) * ZCOLS;
            z.stride = o.stride;
            z.k = kn;
            z.frames = j->frames - 4 * p < 4 ? j->frames - 4 * p : 4;
            z.load = k0 > 0;
            float *st = stage + (size_t)(p & 1) * 4 * o.stride, *prev = stage + (size_t)(~p & 1) * 4 * o.stride;
            for (int t = 0, q = 0; t < count; t += 2, q++) {
                for (int u = 0; u < 2 && t + u < count; u++) {
                    z.a[u] = w + ((size_t)(t + u) * (size_t)m + (size_t)k0) * CD_TILE;
                    z.c[u] = acc + ((size_t)(t + u) * (size_t)j->panels + (size_t)p) * ZACC;
                }
                z.rest = last ? rest + (size_t)t * 3 * CD_TILE : NULL;
                /* one K block: the first panel takes each pair of tiles from memory, so it fetches the next */
                z.pf = p == 0 && kn == m && t + 2 < count ? (const char *)(z.a[0] + 2 * (size_t)m * CD_TILE) : NULL;
                z.stage = st + (size_t)t * 3 * CD_TILE;
                if (t + 1 < count) zmicro2(&z);
                else zmicro1(&z);
                if (last && p > 0) zflush(&o, prev, p - 1, 4 * q / pairs, 4 * (q + 1) / pairs); /* a full panel */
            }
            if (last && p == j->panels - 1) zflush(&o, st, p, 0, z.frames);
        }
        if (last) break;
    }
}

typedef struct {
    const zjob *job;
    float *scratch[64];
    int64_t tiles, next_job;
} zctx;

ZATTR static void zworker(void *arg, int index, int thread)
{
    zctx *x = arg;
    (void)index;
    for (;;) {
        const int per = x->job->tiles_per_job;
        const int64_t first = per * __atomic_fetch_add(&x->next_job, 1, __ATOMIC_RELAXED);
        if (first >= x->tiles) break;
        const int64_t left = x->tiles - first;
        zjob_tiles(x->job, first, left < per ? (int)left : per, x->scratch[thread]);
    }
    _mm_sfence(); /* the streaming stores visible before the thread is joined */
}
#ifndef __clang__
#pragma GCC pop_options
#endif
#endif

typedef enum { ISA_GENERIC, ISA_AVX2, ISA_AVX512 } batch_isa;

/* The variant this CPU runs: AVX-512F, else AVX2 + FMA, else the baseline
 * ISA; CAGEDEFORM_HOST_BATCH_ISA=avx512|avx2|generic forces one (the
 * baseline where the CPU lacks it): tests and benchmarks. */
static batch_isa batch_isa_choice(void)
{
#ifdef HAVE_AVX512_VARIANT
    __builtin_cpu_init();
    const int avx512 = __builtin_cpu_supports("avx512f");
    const int avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    const char *force = getenv("CAGEDEFORM_HOST_BATCH_ISA");
    if (force && *force) {
        if (!strcmp(force, "avx512")) return avx512 ? ISA_AVX512 : ISA_GENERIC;
        if (!strcmp(force, "avx2")) return avx2 ? ISA_AVX2 : ISA_GENERIC;
        return ISA_GENERIC;
    }
    return avx512 ? ISA_AVX512 : avx2 ? ISA_AVX2 : ISA_GENERIC;
#else
    return ISA_GENERIC;
#endif
}

const char *cd_host_batch_path(void)
{
    switch (batch_isa_choice()) {
    case ISA_AVX512: return "host GEMM over the tiled weights (AVX-512F micro-kernel, 2 tiles x 12 columns)";
    case ISA_AVX2: return "host GEMM over the tiled weights (AVX2+FMA micro-kernel)";
    default: return "host GEMM over the tiled weights (baseline-ISA micro-kernel)";
    }
}

/* D = the frames' cage displacements as float, packed in panels of cols
 * columns: packed[panel][vertex][cols], column 3 f + k of frame f. */
static void pack_displacements(const cd_binding *b, int32_t frames, const double *cages, int cols, float *packed)
{
    const int32_t m = b->cage_vertex_count;
    for (int32_t f = 0; f < frames; f++)
        for (int32_t v = 0; v < m; v++)
            for (int k = 0; k < 3; k++) {
                const int32_t col = 3 * f + k;
                packed[((size_t)(col / cols) * (size_t)m + (size_t)v) * (size_t)cols + (size_t)(col % cols)] =
                    (float)(cages[((size_t)f * (size_t)m + (size_t)v) * 3 + (size_t)k] - b->rest_cage[3 * v + k]);
            }
}

/* m in equal K blocks of at most max vertices. */
static int32_t kblock_of(int32_t m, int32_t max)
{
    const int32_t blocks = (m + max - 1) / max;
    return blocks ? (m + blocks - 1) / blocks : 1;
}

int cd_host_batch(cd_host_pool *pool, const cd_binding *b, int32_t frames, const double *cages, float *out)
{
    const batch_isa isa = batch_isa_choice();
    const int cols = isa == ISA_AVX512 ? 12 : COLS;
    const int32_t m = b->cage_vertex_count, panels = (3 * frames + cols - 1) / cols;
    float *packed = calloc((size_t)panels * (size_t)m * (size_t)cols, sizeof(float));
    const int threads = cd_host_threads();
    float *scratch[64] = {NULL};
    /* AVX2 and baseline: up to TILES_PER_JOB tiles a job, their staging area
     * within STAGE_BYTES, at least 8 jobs a thread where the tiles allow */
    int per = (int)(STAGE_BYTES / ((size_t)(frames > 0 ? frames : 1) * 3 * CD_TILE * sizeof(float)));
    per = per < 1 ? 1 : per > TILES_PER_JOB ? TILES_PER_JOB : per;
    while (per > 1 && b->tile_count < (int64_t)per * 8 * threads) per /= 2;
    /* a tile's C, and the staging area of a job's output */
    size_t scratch_floats = (size_t)panels * COLS * CD_TILE + (size_t)frames * (size_t)per * 3 * CD_TILE;
#ifdef HAVE_AVX512_VARIANT
    const int32_t zkblock = kblock_of(m, ZKBLOCK);
    zjob job512 = {b, frames, panels, zkblock, packed, out, zkblock < m ? ZTILES_PER_JOB : ZTILES_ONE_BLOCK};
    /* at least 8 jobs a thread where the tiles allow: the threads finish together */
    while (job512.tiles_per_job > ZTILES_PER_JOB && b->tile_count < (int64_t)job512.tiles_per_job * 8 * threads)
        job512.tiles_per_job /= 2;
    if (isa == ISA_AVX512) scratch_floats = zscratch_floats(&job512);
#endif
    int ok = packed != NULL;
    for (int t = 0; t < threads && ok; t++) ok = (scratch[t] = malloc(sizeof(float) * scratch_floats)) != NULL;
    if (ok) pack_displacements(b, frames, cages, cols, packed);
#ifdef HAVE_AVX512_VARIANT
    if (ok && isa == ISA_AVX512) {
        zctx x;
        memset(&x, 0, sizeof x);
        x.job = &job512;
        x.tiles = b->tile_count;
        memcpy(x.scratch, scratch, sizeof scratch);
        const int64_t jobs = (b->tile_count + job512.tiles_per_job - 1) / job512.tiles_per_job;
        cd_host_parallel(pool, jobs < threads ? (int)jobs : threads, zworker, &x);
    } else
#endif
        if (ok) {
        batch_job job = {b, frames, panels, kblock_of(m, KBLOCK), packed, out, micro_generic, assemble_generic, per};
#ifdef HAVE_AVX2_VARIANT
        if (isa == ISA_AVX2) job.micro = micro_avx2, job.assemble = assemble_avx2;
#endif
        batch_ctx x;
        memset(&x, 0, sizeof x);
        x.job = &job;
        x.tiles = b->tile_count;
        memcpy(x.scratch, scratch, sizeof scratch);
        const int64_t jobs = (b->tile_count + per - 1) / per;
        cd_host_parallel(pool, jobs < threads ? (int)jobs : threads, batch_worker, &x);
    }
    for (int t = 0; t < threads; t++) free(scratch[t]);
    free(packed);
    return ok ? 0 : -1;
}
