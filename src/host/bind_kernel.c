/* The MVC bind on the host for CPU devices: kernels/mvc.cl's mvc_bind and
 * mvc_normalize hand-written with vector intrinsics (bind_body.h), all live
 * values in registers, one reciprocal square root an edge and one division
 * a triangle instead of PoCL's 7 divisions and 3 square roots per pair.
 * Variants chosen at run time: AVX-512F (16 lanes, one tile at a time) and
 * AVX2 + FMA (8 lanes, half a tile); without them the OpenCL kernel runs.
 * Tiles are shared out over cd_host_parallel's threads; a tile's weight row
 * stays in L2 while it is accumulated and is normalised right away (the row
 * still in cache); a tile with hard pairs waits for a few more of the
 * thread's (flush_pending) so that the careful path (job->careful) takes
 * their pairs in full batches, then is normalised. */
#include "host/host.h"
#include "host/bind_plan.h"
#include <stdlib.h>
#include <string.h>

/* Per-thread list of hard pairs (point, triangle), a cache line of its own
 * (tile_hard is written every tile: neighbours' lists on one line made the
 * threads take it from each other). */
typedef struct {
    cd_hard_pair *pairs;
    size_t count, cap;
    int64_t tile_hard; /* pairs of the tile being bound (real points only) */
    int64_t careful_pairs;
    uint64_t careful_ticks; /* cd_host_ticks */
} __attribute__((aligned(64))) host_pairs;

/* A cheap clock for the careful path's share of the bind, read twice for
 * every tile with hard pairs: the time-stamp counter where there is one
 * (clock_gettime through the vDSO had been 1.5% of a tight cage's bind),
 * converted to seconds by the bind's own wall time; else nanoseconds. */
static inline uint64_t host_ticks(void)
{
#if defined(__x86_64__) && defined(__GNUC__)
    return __builtin_ia32_rdtsc();
#else
    return (uint64_t)(cd_now() * 1e9);
#endif
}

/* Makes room for one more pair; 0 if out of memory.  Out of line: the
 * vector code that calls host_pairs_add keeps its registers where it does
 * not grow. */
static __attribute__((noinline, cold)) int host_pairs_grow(host_pairs *list)
{
    const size_t cap = list->cap ? 2 * list->cap : 4096;
    cd_hard_pair *grown = realloc(list->pairs, cap * sizeof *grown);
    if (!grown) return 0;
    list->pairs = grown;
    list->cap = cap;
    return 1;
}

/* Appends the hard lanes (bits) of the points from `first` on against
 * triangle t; out of memory: the point is flagged for a whole recomputation,
 * as the kernel does when its list is full.  Inlined into each ISA's code:
 * called there, it had cost a spill and reload of every live vector
 * register per call (5% of a tight cage's bind). */
static inline __attribute__((always_inline)) void host_pairs_add(const cd_host_bind_job *job, host_pairs *list,
                                                                 int64_t first, unsigned bits, int32_t t)
{
    for (; bits; bits &= bits - 1) {
        const int64_t point = first + __builtin_ctz(bits);
        if (point >= job->point_count) break; /* padding lanes (the last ones): zeroed by the caller */
        list->tile_hard++;
        if (list->count == list->cap && !host_pairs_grow(list)) {
            job->flags[point] = 1;
            continue;
        }
        list->pairs[list->count++] = (cd_hard_pair){(int32_t)point, t};
    }
}

/* mvc_normalize's flags of a tile's lanes from its tests (bit l for lane
 * l): flag 2 points left alone (scale 1), flag 4 where the sum cancels
 * (lost: sum |w| > CD_CANCEL_RATIO |sum w|), else the side flag (0 inside, 8 outside: sure,
 * 8 |sum w| >= sum |w| > 0, and positive, sum w > 0; 16 not sure).  flags_in
 * NULL: all 0.  Inlined into each ISA's code (a call from AVX-512 code into
 * SSE code without a vzeroupper cost a merge per instruction: 5% of a bind). */
static inline __attribute__((always_inline)) void normalize_flags(unsigned lost, unsigned sure, unsigned positive,
                                                                  const int32_t *flags_in, int32_t *flags_out,
                                                                  float *scale)
{
    for (int l = 0; l < CD_TILE; l++) {
        const unsigned bit = 1u << l;
        if (flags_in && flags_in[l] == 2) {
            scale[l] = 1;
            flags_out[l] = 2;
        } else {
            const int32_t side = !(sure & bit) ? 16 : positive & bit ? 8 : 0;
            flags_out[l] = !(lost & bit) ? side : side == 16 ? 4 : side == 8 ? 12 : 5;
        }
    }
}

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define HAVE_X86_VARIANTS 1

/* ---- AVX2 + FMA: 8 lanes, __m256 masks.  (prfchw: bind_tile's PREFETCHW,
 * which processors without it, the first AVX2 ones, execute as a NOP.) */
#ifndef __clang__ /* clang takes the functions' target attributes alone */
#pragma GCC push_options
#pragma GCC target("avx2,fma,prfchw")
#pragma GCC optimize("O3")
#endif
#define VF __m256
#define VM __m256
#define LANES 8
#define NAME(x) x##_avx2
#define ATTR __attribute__((target("avx2,fma,prfchw")))
#define B(p) _mm256_broadcast_ss(p)
#define C(k) _mm256_set1_ps(k)
#define LOAD(p) _mm256_loadu_ps(p)
#define STORE(p, v) _mm256_storeu_ps(p, v)
#define ADD _mm256_add_ps
#define SUB _mm256_sub_ps
#define MUL _mm256_mul_ps
#define DIV _mm256_div_ps
#define SQRT _mm256_sqrt_ps
#define RSQRT _mm256_rsqrt_ps
#define RSQRT_BITS 12
#define FMADD _mm256_fmadd_ps
#define FMSUB _mm256_fmsub_ps
#define FNMADD _mm256_fnmadd_ps
#define MIN _mm256_min_ps
#define MAX _mm256_max_ps
#define ABS(a) _mm256_andnot_ps(_mm256_set1_ps(-0.0f), a)
#define LT(a, b) _mm256_cmp_ps(a, b, _CMP_LT_OQ)
#define GT(a, b) _mm256_cmp_ps(a, b, _CMP_GT_OQ)
#define EQ(a, b) _mm256_cmp_ps(a, b, _CMP_EQ_OQ)
#define NLT_INF(a) _mm256_cmp_ps(a, _mm256_set1_ps(__builtin_inff()), _CMP_NLT_UQ)
#define MOR _mm256_or_ps
#define BLEND(m, f, t) _mm256_blendv_ps(f, t, m)
#define BITS(m) ((unsigned)_mm256_movemask_ps(m))
#define XOR _mm256_xor_ps
#define ANDNOT_MASK(a, b) _mm256_andnot_ps(a, b)
#include "host/bind_body.h"
#include "host/bind_undef.h"
#ifndef __clang__
#pragma GCC pop_options
#endif

/* ---- AVX-512F: 16 lanes (one tile), __mmask16 masks.  Chosen where the
 * CPU has it (the Intel Xeon machines); compiled everywhere. */
#ifndef __clang__
#pragma GCC push_options
#pragma GCC target("avx512f,prfchw")
#pragma GCC optimize("O3")
#endif
#define VF __m512
#define VM __mmask16
#define LANES 16
#define NAME(x) x##_avx512
#define ATTR __attribute__((target("avx512f,prfchw")))
#define B(p) _mm512_set1_ps(*(p))
#define C(k) _mm512_set1_ps(k)
#define LOAD(p) _mm512_loadu_ps(p)
#define STORE(p, v) _mm512_storeu_ps(p, v)
#define ADD _mm512_add_ps
#define SUB _mm512_sub_ps
#define MUL _mm512_mul_ps
#define DIV _mm512_div_ps
#define SQRT _mm512_sqrt_ps
#define RSQRT _mm512_rsqrt14_ps
#define RSQRT_BITS 14
#define FMADD _mm512_fmadd_ps
#define FMSUB _mm512_fmsub_ps
#define FNMADD _mm512_fnmadd_ps
#define MIN _mm512_min_ps
#define MAX _mm512_max_ps
#define ABS(a) _mm512_abs_ps(a)
#define LT(a, b) _mm512_cmp_ps_mask(a, b, _CMP_LT_OQ)
#define GT(a, b) _mm512_cmp_ps_mask(a, b, _CMP_GT_OQ)
#define EQ(a, b) _mm512_cmp_ps_mask(a, b, _CMP_EQ_OQ)
#define NLT_INF(a) _mm512_cmp_ps_mask(a, _mm512_set1_ps(__builtin_inff()), _CMP_NLT_UQ)
#define MOR(a, b) ((__mmask16)((a) | (b)))
#define BLEND(m, f, t) _mm512_mask_blend_ps(m, f, t)
#define BITS(m) ((unsigned)(m))
#define XOR(a, b) _mm512_castsi512_ps(_mm512_xor_epi32(_mm512_castps_si512(a), _mm512_castps_si512(b)))
#define ANDNOT_MASK(a, b) ((__mmask16)(~(a) & (b)))
#include "host/bind_body.h"
#include "host/bind_undef.h"
#ifndef __clang__
#pragma GCC pop_options
#endif
#endif

cd_host_isa cd_host_bind_isa(void)
{
#ifdef HAVE_X86_VARIANTS
    const char *force = getenv("CAGEDEFORM_HOST_BIND_ISA");
    __builtin_cpu_init();
    const int avx512 = __builtin_cpu_supports("avx512f");
    const int avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    if (force && *force) {
        if (!strcmp(force, "avx512")) return avx512 ? CD_HOST_ISA_AVX512 : CD_HOST_ISA_NONE;
        if (!strcmp(force, "avx2")) return avx2 ? CD_HOST_ISA_AVX2 : CD_HOST_ISA_NONE;
        return CD_HOST_ISA_NONE; /* "none" or anything else: the OpenCL kernel */
    }
    if (avx512) return CD_HOST_ISA_AVX512;
    if (avx2) return CD_HOST_ISA_AVX2;
#endif
    return CD_HOST_ISA_NONE;
}

const char *cd_host_isa_name(cd_host_isa isa)
{
    switch (isa) {
    case CD_HOST_ISA_AVX512: return "AVX-512F, 16 lanes";
    case CD_HOST_ISA_AVX2: return "AVX2+FMA, 8 lanes";
    default: return "none";
    }
}

/* mvc_normalize for one tile, the same float arithmetic in the same order:
 * sums and absolute sums over the row, then normalize_flags; flags_in and
 * flags_out may be the same array.  Vectorised where the host kernel runs
 * (tiles with hard pairs are normalised after the careful path). */
void cd_host_normalize_tile(cd_host_isa isa, float *w, int32_t m, const int32_t *flags_in, int32_t *flags_out)
{
#ifdef HAVE_X86_VARIANTS
    if (isa == CD_HOST_ISA_AVX512) {
        normalize_row_avx512(w, m, flags_in, flags_out);
        return;
    }
    if (isa == CD_HOST_ISA_AVX2) {
        normalize_row_avx2(w, m, flags_in, flags_out);
        return;
    }
#else
    (void)isa;
#endif
    float sum[CD_TILE] = {0}, asum[CD_TILE] = {0}, scale[CD_TILE];
    for (int32_t v = 0; v < m; v++)
        for (int l = 0; l < CD_TILE; l++) {
            const float x = w[(size_t)v * CD_TILE + (size_t)l];
            sum[l] += x;
            asum[l] += x < 0 ? -x : x;
        }
    unsigned lost = 0, sure = 0, positive = 0;
    for (int l = 0; l < CD_TILE; l++) {
        const float as = sum[l] < 0 ? -sum[l] : sum[l];
        lost |= (unsigned)(asum[l] > CD_CANCEL_RATIO * as) << l;
        sure |= (unsigned)(8.0f * as >= asum[l] && asum[l] > 0) << l;
        positive |= (unsigned)(sum[l] > 0) << l;
        scale[l] = 1.0f / sum[l];
    }
    normalize_flags(lost, sure, positive, flags_in, flags_out, scale);
    for (int32_t v = 0; v < m; v++)
        for (int l = 0; l < CD_TILE; l++) w[(size_t)v * CD_TILE + (size_t)l] *= scale[l];
}

typedef struct {
    const cd_host_bind_job *job;
    cd_host_isa isa;
    int64_t first, count, grab;                /* grab: tiles a thread takes at a time */
    int64_t next __attribute__((aligned(64))); /* the first tile no thread has taken yet */
    host_pairs lists[64];
    float *slots[64]; /* each thread's slot rows (bind_body.h) */
} bind_run;

/* The tiles a thread has bound whose hard pairs wait for the careful path
 * (their rows still in cache), so that it takes several tiles' pairs in
 * full batches at a time. */
#define PENDING_TILES 4
#define PENDING_BYTES ((size_t)256 << 10) /* rows held at most */
typedef struct {
    int64_t tile[PENDING_TILES];
    int count, limit;
} pending_tiles;

/* The careful path for the pending tiles' pairs (the list holds theirs
 * alone), then their normalisation with their flags. */
static void flush_pending(bind_run *r, host_pairs *list, pending_tiles *pending)
{
    const cd_host_bind_job *job = r->job;
    if (!pending->count) return;
    const uint64_t started = host_ticks();
    job->careful(job->careful_arg, pending->tile, pending->count, list->pairs, list->count);
    list->careful_ticks += host_ticks() - started;
    list->careful_pairs += (int64_t)list->count;
    list->count = 0;
    for (int i = 0; i < pending->count; i++) {
        const int64_t tile = pending->tile[i];
        cd_host_normalize_tile(r->isa, job->weights + (size_t)tile * (size_t)job->vertex_count * CD_TILE,
                               job->vertex_count, job->flags + tile * CD_TILE, job->final_flags + tile * CD_TILE);
    }
    pending->count = 0;
}

static void bind_tile(bind_run *r, int64_t tile, host_pairs *list, float *slots, int64_t next_tile,
                      pending_tiles *pending)
{
    const cd_host_bind_job *job = r->job;
    list->tile_hard = 0;
#ifdef HAVE_X86_VARIANTS
    if (r->isa == CD_HOST_ISA_AVX512) bind_tile_avx512(job, tile, list, slots, next_tile);
    else bind_tile_avx2(job, tile, list, slots, next_tile);
#else
    (void)slots, (void)next_tile;
#endif
    int any = list->tile_hard > 0;
    for (int l = 0; l < CD_TILE && !any; l++) any = job->flags[tile * CD_TILE + l] != 0;
    if (!any) { /* no hard pair: normalised now, while the row is in cache */
        cd_host_normalize_tile(r->isa, job->weights + (size_t)tile * (size_t)job->vertex_count * CD_TILE,
                               job->vertex_count, NULL, job->final_flags + tile * CD_TILE);
        return;
    }
    pending->tile[pending->count++] = tile;
    if (pending->count == pending->limit || list->count >= 4 * CD_PAIR_BATCH) flush_pending(r, list, pending);
}

/* One thread: runs of tiles taken from a shared counter, so a thread
 * slowed by other work on its core takes fewer (the machine is shared);
 * each thread's tiles come in increasing order, so every point's hard
 * pairs stay in triangle order.  The next run is taken before the last
 * tile of this one, so that every tile knows the tile that follows it
 * (bind_tile fetches its row); a slowed thread may then hold one run more
 * than it would have, at most one tile for the largest cages. */
static void bind_worker(void *arg, int index, int thread)
{
    bind_run *r = arg;
    (void)index;
    const size_t row_bytes = (size_t)r->job->vertex_count * CD_TILE * sizeof(float);
    pending_tiles pending = {{0}, 0, PENDING_BYTES / row_bytes < 1 ? 1 : PENDING_BYTES / row_bytes};
    if (pending.limit > PENDING_TILES) pending.limit = PENDING_TILES;
    int64_t run = __atomic_fetch_add(&r->next, r->grab, __ATOMIC_RELAXED);
    while (run < r->count) {
        const int64_t end = run + r->grab < r->count ? run + r->grab : r->count;
        int64_t next_run = r->count;
        for (int64_t k = run; k < end; k++) {
            if (k + 1 == end) next_run = __atomic_fetch_add(&r->next, r->grab, __ATOMIC_RELAXED);
            const int64_t next = k + 1 < end ? k + 1 : next_run;
            bind_tile(r, r->first + k, &r->lists[thread], r->slots[thread], next < r->count ? r->first + next : -1,
                      &pending);
        }
        run = next_run;
    }
    flush_pending(r, &r->lists[thread], &pending);
}

int cd_host_bind_tiles(const cd_host_bind_job *job, cd_host_isa isa, int64_t first, int64_t count,
                       cd_host_bind_stats *stats)
{
    bind_run *r = NULL;
    if (posix_memalign((void **)&r, 64, sizeof *r) != 0) return -1; /* its lines are the threads' own */
    memset(r, 0, sizeof *r);
    r->job = job;
    r->isa = isa;
    r->first = first;
    r->count = count;
    /* about 4096 triangle-tiles a take (at most 16 tiles): one atomic on a
     * shared line per few microseconds of work, even for small cages */
    const int64_t tris = job->plan->chunk_tri[job->plan->chunk_count];
    r->grab = tris >= 4096 ? 1 : tris > 256 ? 4096 / tris : 16;
    const int threads = cd_host_threads(), used = count < threads ? (int)count : threads;
    int failed = 0;
    for (int t = 0; t < used && !failed; t++)
        failed = posix_memalign((void **)&r->slots[t], 64,
                                sizeof(float) * CD_BIND_SLOTS * CD_BIND_SLOT_ROWS * CD_TILE) != 0;
    const double wall0 = cd_now();
    const uint64_t ticks0 = host_ticks();
    if (!failed) cd_host_parallel(job->pool, used, bind_worker, r);
    const uint64_t ticks = host_ticks() - ticks0;
    const double seconds_per_tick = ticks > 0 ? (cd_now() - wall0) / (double)ticks : 0;
    for (int t = 0; t < 64; t++) {
        host_pairs *l = &r->lists[t];
        free(r->slots[t]);
        stats->careful_pairs += l->careful_pairs;
        stats->careful_seconds += (double)l->careful_ticks * seconds_per_tick / (used > 0 ? used : 1);
        free(l->pairs);
    }
    free(r);
    return failed ? -1 : 0;
}
