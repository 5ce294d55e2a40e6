/* Machine limits measured in the same run as the kernels: memory read
 * bandwidth (a multi-accumulator sum over a buffer, 1, 2 or 4 streams per
 * thread, whichever is fastest, all threads) and the single-precision FMA peak (a
 * register-resident FMA loop, all threads).
 *
 * Both loops are chosen at run time from the ISA (__builtin_cpu_supports):
 * AVX-512 (zmm, 32 registers: 24 independent accumulators), AVX2 + FMA (ymm,
 * 16 registers: 12 accumulators + multiplier + addend = 14, no spills),
 * else SSE2 (xmm, 16 registers: 12 accumulators, multiply and add).  An FMA
 * unit of latency L and throughput P per cycle needs L x P independent
 * chains (Zen 2: 5 x 2 = 10; Skylake-X: 4 x 2 = 8): 12 and 24 cover them.
 * Checked in the generated code: `objdump -d build/bench_limits` shows
 * the loops of bench_fma_avx2 / bench_fma_avx512 as 12 / 24 vfmadd on
 * registers with no stack access (no spill). */
#ifndef CD_BENCH_LIMITS_H
#define CD_BENCH_LIMITS_H
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

static double bench_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

typedef float bench_f4 __attribute__((vector_size(16)));
typedef float bench_f8 __attribute__((vector_size(32)));
typedef float bench_f16 __attribute__((vector_size(64)));

#if defined(__x86_64__) || defined(__i386__)
#define BENCH_X86 1
#define BENCH_TARGET(isa) __attribute__((target(isa), noinline))
#else
#define BENCH_X86 0
#define BENCH_TARGET(isa) __attribute__((noinline))
#endif

/* iters x ACC vectors of FMAs a = a * m + c on registers; returns a sum of
 * the accumulators (so the loop is not dead code). */
#define BENCH_FMA_LOOP(name, isa, vec, lanes, acc)                                      \
    BENCH_TARGET(isa) static float name(long iters)                                     \
    {                                                                                   \
        vec a[acc], m, c;                                                               \
        for (int k = 0; k < lanes; k++) m[k] = 0.999999f, c[k] = 1e-7f;                 \
        for (int i = 0; i < acc; i++) a[i] = m * (float)(i + 1);                        \
        for (long it = 0; it < iters; it++) {                                           \
            _Pragma("GCC unroll 32") for (int i = 0; i < acc; i++) a[i] = a[i] * m + c; \
        }                                                                               \
        vec s = a[0];                                                                   \
        for (int i = 1; i < acc; i++) s += a[i];                                        \
        float r = 0;                                                                    \
        for (int k = 0; k < lanes; k++) r += s[k];                                      \
        return r;                                                                       \
    }
BENCH_FMA_LOOP(bench_fma_avx512, "avx512f,fma", bench_f16, 16, 24)
BENCH_FMA_LOOP(bench_fma_avx2, "avx2,fma", bench_f8, 8, 12)
BENCH_FMA_LOOP(bench_fma_sse2, "sse2", bench_f4, 4, 12)

/* Sum over n floats (n a multiple of 8 vectors), 8 independent accumulators,
 * the share read as `streams` streams at once (its parts): bound by the
 * loads, not by the add latency.  How many streams a core reads fastest
 * depends on its prefetchers: one stream reads 15-25% less than two or four
 * on a 2-core EPYC, and 5-10% more than four on a Rocket Lake Xeon, so the
 * probe runs 1, 2 and 4 and keeps the best. */
#define BENCH_READ_LOOP(name, isa, vec, streams)                                   \
    BENCH_TARGET(isa) static float name(const float *data, size_t n, int reps)     \
    {                                                                              \
        enum { S = streams, STEP = 8 / streams };                                  \
        const vec *p = (const vec *)(const void *)data;                            \
        const size_t part = n / (sizeof(vec) / sizeof(float)) / 8 * 8 / S;         \
        vec a[8] = {{0}};                                                          \
        for (int r = 0; r < reps; r++)                                             \
            for (size_t i = 0; i + STEP <= part; i += STEP) {                      \
                _Pragma("GCC unroll 8") for (int k = 0; k < 8; k++)                \
                    a[k] += p[(size_t)(k / STEP) * part + i + (size_t)(k % STEP)]; \
            }                                                                      \
        vec s = ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7])); \
        float r = 0;                                                               \
        for (size_t k = 0; k < sizeof(vec) / sizeof(float); k++) r += s[k];        \
        return r;                                                                  \
    }
BENCH_READ_LOOP(bench_read_avx512_1, "avx512f", bench_f16, 1)
BENCH_READ_LOOP(bench_read_avx512_2, "avx512f", bench_f16, 2)
BENCH_READ_LOOP(bench_read_avx512_4, "avx512f", bench_f16, 4)
BENCH_READ_LOOP(bench_read_avx2_1, "avx2", bench_f8, 1)
BENCH_READ_LOOP(bench_read_avx2_2, "avx2", bench_f8, 2)
BENCH_READ_LOOP(bench_read_avx2_4, "avx2", bench_f8, 4)
BENCH_READ_LOOP(bench_read_sse2_1, "sse2", bench_f4, 1)
BENCH_READ_LOOP(bench_read_sse2_2, "sse2", bench_f4, 2)
BENCH_READ_LOOP(bench_read_sse2_4, "sse2", bench_f4, 4)

typedef enum { BENCH_ISA_SSE2, BENCH_ISA_AVX2, BENCH_ISA_AVX512 } bench_isa;

static bench_isa bench_detect_isa(void)
{
#if BENCH_X86
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("fma")) return BENCH_ISA_AVX512;
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return BENCH_ISA_AVX2;
#endif
    return BENCH_ISA_SSE2;
}

/* The ISA the probes use, for the report. */
static const char *bench_isa_name(void)
{
    switch (bench_detect_isa()) {
    case BENCH_ISA_AVX512: return "AVX-512 (zmm, 24 FMA accumulators)";
    case BENCH_ISA_AVX2: return "AVX2+FMA (ymm, 12 FMA accumulators)";
    default: return BENCH_X86 ? "SSE2 (xmm, 12 multiply-add accumulators)" : "generic 128-bit vectors";
    }
}

/* FLOP per iteration of the FMA loop (an FMA counts 2). */
static double bench_fma_flop_per_iter(bench_isa isa)
{
    return isa == BENCH_ISA_AVX512 ? 24.0 * 16 * 2 : isa == BENCH_ISA_AVX2 ? 12.0 * 8 * 2 : 12.0 * 4 * 2;
}

typedef struct {
    bench_isa isa;
    long iters;
    const float *data;
    size_t n; /* floats of a chunk (read) */
    int reps; /* passes over the buffer (read) */
    float result;
    size_t chunks; /* chunks of the buffer (read) */
    size_t *next;  /* the next chunk no thread has taken (read: shared) */
    int streams;   /* 0, 1, 2: 1, 2 or 4 streams a chunk (read) */
} bench_job;

static void *bench_fma_thread(void *arg)
{
    bench_job *j = arg;
    j->result = j->isa == BENCH_ISA_AVX512 ? bench_fma_avx512(j->iters)
                : j->isa == BENCH_ISA_AVX2 ? bench_fma_avx2(j->iters)
                                           : bench_fma_sse2(j->iters);
    return NULL;
}

/* Chunks taken one at a time from the shared counter until every pass is
 * read: a thread on a slower (shared) core takes fewer, as the kernels'
 * threads do, so the probe measures what the cores read together. */
static void *bench_read_thread(void *arg)
{
    bench_job *j = arg;
    float sum = 0;
    for (;;) {
        const size_t c = __atomic_fetch_add(j->next, 1, __ATOMIC_RELAXED);
        if (c >= j->chunks * (size_t)j->reps) break;
        static float (*const loops[3][3])(const float *, size_t,
                                          int) = {{bench_read_sse2_1, bench_read_sse2_2, bench_read_sse2_4},
                                                  {bench_read_avx2_1, bench_read_avx2_2, bench_read_avx2_4},
                                                  {bench_read_avx512_1, bench_read_avx512_2, bench_read_avx512_4}};
        sum += loops[j->isa][j->streams](j->data + (c % j->chunks) * j->n, j->n, 1);
    }
    j->result = sum;
    return NULL;
}

/* Runs fn on `threads` threads (job t gets jobs[t]); returns the seconds
 * from the first start to the last join. */
static double bench_run_threads(int threads, void *(*fn)(void *), bench_job *jobs)
{
    pthread_t tid[64];
    if (threads > 64) threads = 64;
    double t0 = bench_now();
    int started = 0;
    for (int t = 0; t < threads; t++)
        if (pthread_create(&tid[t], NULL, fn, &jobs[t]) == 0) started++;
        else fn(&jobs[t]);
    for (int t = 0; t < started; t++) pthread_join(tid[t], NULL);
    return bench_now() - t0;
}

/* fp32 FMA peak in GFLOP/s with `threads` threads: the best of `trials`
 * (another tenant can only lower it); *median (may be NULL) the median. */
static double bench_fma_gflops(int threads, int trials, double *median)
{
    bench_isa isa = bench_detect_isa();
    bench_job jobs[64];
    double g[32], best = 0;
    if (trials > 32) trials = 32;
    if (threads > 64) threads = 64;
    long iters = isa == BENCH_ISA_AVX512 ? 2500000 : isa == BENCH_ISA_AVX2 ? 5000000 : 10000000;
    for (int r = 0; r < trials; r++) {
        for (int t = 0; t < threads; t++) jobs[t] = (bench_job){isa, iters, NULL, 0, 0, 0, 0, NULL, 0};
        double s = bench_run_threads(threads, bench_fma_thread, jobs);
        g[r] = (double)threads * (double)iters * bench_fma_flop_per_iter(isa) / s / 1e9;
        if (g[r] > best) best = g[r];
    }
    if (median) {
        for (int i = 1; i < trials; i++) /* insertion sort: trials <= 32 */
            for (int k = i; k > 0 && g[k] < g[k - 1]; k--) {
                double x = g[k];
                g[k] = g[k - 1];
                g[k - 1] = x;
            }
        *median = trials % 2 ? g[trials / 2] : 0.5 * (g[trials / 2 - 1] + g[trials / 2]);
    }
    return best;
}

/* A read probe's buffer (faulted in) and its chunking: the threads take 4
 * MB chunks (fewer for small buffers: at least four a thread) from a shared
 * counter; the passes per trial grow for small buffers so a trial reads
 * ~2 GB.  (Fixed halves per thread measured twice the slower core: 27.8
 * GB/s on a virtual machine where the interpolation, taking jobs
 * dynamically, read 31.3.) */
typedef struct {
    bench_isa isa;
    int threads, reps;
    float *data;
    size_t per, chunks, total;
} bench_read_probe;

/* 0 when the buffer cannot be allocated. */
static int bench_read_probe_open(bench_read_probe *p, int threads, size_t bytes)
{
    memset(p, 0, sizeof *p);
    p->isa = bench_detect_isa();
    p->threads = threads > 64 ? 64 : threads;
    const size_t block = 8 * 64 / sizeof(float); /* 8 zmm-sized vectors */
    p->per = ((size_t)4 << 20) / sizeof(float);  /* floats of a chunk */
    if (p->per * 4 * (size_t)p->threads > bytes / sizeof(float))
        p->per = bytes / sizeof(float) / 4 / (size_t)p->threads;
    p->per = p->per / block * block;
    if (p->per == 0) return 0;
    p->chunks = bytes / sizeof(float) / p->per;
    p->total = p->per * p->chunks * sizeof(float);
    if (posix_memalign((void **)&p->data, 2 << 20, p->total) != 0) return 0;
#ifdef MADV_HUGEPAGE
    madvise(p->data, p->total, MADV_HUGEPAGE); /* fewer TLB misses, as for any large buffer the kernels read */
#endif
    memset(p->data, 0, p->total); /* faulted in before timing */
    p->reps = (int)(((size_t)2 << 30) / p->total);
    if (p->reps < 1) p->reps = 1;
    return 1;
}

/* One trial: 1, 2 and 4 streams a thread, the best, in GB/s. */
static double bench_read_probe_trial(const bench_read_probe *p)
{
    bench_job jobs[64];
    double best = 0;
    for (int streams = 0; streams < 3; streams++) {
        size_t next = 0;
        for (int t = 0; t < p->threads; t++)
            jobs[t] = (bench_job){p->isa, 0, p->data, p->per, p->reps, 0, p->chunks, &next, streams};
        const double s = bench_run_threads(p->threads, bench_read_thread, jobs);
        if (p->reps * (double)p->total / s / 1e9 > best) best = p->reps * (double)p->total / s / 1e9;
    }
    return best;
}

static void bench_read_probe_close(bench_read_probe *p)
{
    free(p->data);
    p->data = NULL;
}

/* Read bandwidth in GB/s with `threads` threads over `bytes`: the best of
 * `trials` probe trials; *median (may be NULL) the median.  0 when the
 * buffer cannot be allocated. */
static double bench_read_gbs_isa(int threads, size_t bytes, int trials, double *median)
{
    bench_read_probe p;
    if (!bench_read_probe_open(&p, threads, bytes)) return 0;
    double g[32], best = 0;
    if (trials > 32) trials = 32;
    for (int r = 0; r < trials; r++) {
        g[r] = bench_read_probe_trial(&p);
        if (g[r] > best) best = g[r];
    }
    bench_read_probe_close(&p);
    if (median) {
        for (int i = 1; i < trials; i++)
            for (int k = i; k > 0 && g[k] < g[k - 1]; k--) {
                double x = g[k];
                g[k] = g[k - 1];
                g[k - 1] = x;
            }
        *median = trials % 2 ? g[trials / 2] : 0.5 * (g[trials / 2 - 1] + g[trials / 2]);
    }
    return best;
}
#endif
