/* Single-frame interpolation on the host for CPU devices: V = rest + W d per
 * tile, streaming the tiled weights once (16 floats per cage vertex: two
 * ymm loads, three broadcasts, six FMAs), tiles shared out over the
 * threads.  The same arithmetic, in the same order, as the OpenCL kernel
 * mvc_interpolate (fused multiply-adds in float, the rest points added in
 * double), so the results are the same. */
#include "host/host.h"
#include <stdlib.h>
#include <string.h>

#define TILES_PER_JOB 64
/* below this many weight bytes one thread does it (a thread start costs
 * more than the streaming) */
#define PARALLEL_BYTES ((size_t)1 << 20)

typedef float v8f __attribute__((vector_size(32), aligned(32)));

/* d[0..2] = W_tile d for the 16 points of one tile: dx[16] dy[16] dz[16]. */
#define TILE_KERNEL(name, attr)                                                                           \
    attr static void name(const float *restrict w, const float *restrict d, int32_t m, float *restrict o) \
    {                                                                                                     \
        v8f x0 = {0}, x1 = {0}, y0 = {0}, y1 = {0}, z0 = {0}, z1 = {0};                                   \
        for (int32_t v = 0; v < m; v++) {                                                                 \
            v8f a0, a1;                                                                                   \
            memcpy(&a0, w + 16 * (size_t)v, 32);                                                          \
            memcpy(&a1, w + 16 * (size_t)v + 8, 32);                                                      \
            const float *dv = d + 3 * (size_t)v;                                                          \
            x0 += a0 * dv[0], x1 += a1 * dv[0];                                                           \
            y0 += a0 * dv[1], y1 += a1 * dv[1];                                                           \
            z0 += a0 * dv[2], z1 += a1 * dv[2];                                                           \
        }                                                                                                 \
        memcpy(o, &x0, 32), memcpy(o + 8, &x1, 32), memcpy(o + 16, &y0, 32);                              \
        memcpy(o + 24, &y1, 32), memcpy(o + 32, &z0, 32), memcpy(o + 40, &z1, 32);                        \
    }

#if defined(__x86_64__) && defined(__GNUC__)
#ifndef __clang__ /* clang takes the target attributes alone */
#pragma GCC push_options
#pragma GCC optimize("O3", "fp-contract=fast")
#endif
TILE_KERNEL(tile_avx2, __attribute__((target("avx2,fma"))))
#ifndef __clang__
#pragma GCC pop_options
#endif
#define HAVE_AVX2_VARIANT 1
#endif
TILE_KERNEL(tile_generic, )

typedef void (*tile_fn)(const float *, const float *, int32_t, float *);

typedef struct {
    const cd_binding *b;
    const float *d;
    double *out_d;
    float *out_f;
    tile_fn kernel;
} interp_job;

static void interp_chunk(void *arg, int index, int thread)
{
    const interp_job *j = arg;
    const cd_binding *b = j->b;
    const int32_t m = b->cage_vertex_count;
    const int64_t n = b->point_count;
    float o[3 * CD_TILE];
    (void)thread;
    for (int64_t t = (int64_t)index * TILES_PER_JOB; t < b->tile_count && t < ((int64_t)index + 1) * TILES_PER_JOB;
         t++) {
        j->kernel((const float *)b->weights + (size_t)t * (size_t)m * CD_TILE, j->d, m, o);
        const int64_t first = t * CD_TILE;
        const int lanes = n - first < CD_TILE ? (int)(n - first) : CD_TILE;
        const double *r = b->rest_points + 3 * (size_t)first;
        if (j->out_d) {
            double *out = j->out_d + 3 * (size_t)first;
            for (int l = 0; l < lanes; l++)
                for (int k = 0; k < 3; k++) out[3 * l + k] = r[3 * l + k] + (double)o[k * CD_TILE + l];
        } else {
            float *out = j->out_f + 3 * (size_t)first;
            for (int l = 0; l < lanes; l++)
                for (int k = 0; k < 3; k++) out[3 * l + k] = (float)(r[3 * l + k] + (double)o[k * CD_TILE + l]);
        }
    }
}

int cd_host_interpolate(const cd_binding *b, const double *deformed, double *out_d, float *out_f)
{
    const int32_t m = b->cage_vertex_count;
    float *d = malloc(sizeof(float) * 3 * (size_t)(m > 0 ? m : 1));
    if (!d) return -1;
    for (int32_t i = 0; i < 3 * m; i++) d[i] = (float)(deformed[i] - b->rest_cage[i]);
    interp_job j = {b, d, out_d, out_f, tile_generic};
#ifdef HAVE_AVX2_VARIANT
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) j.kernel = tile_avx2;
#endif
    const int jobs = (int)((b->tile_count + TILES_PER_JOB - 1) / TILES_PER_JOB);
    const size_t bytes = (size_t)b->tile_count * (size_t)m * CD_TILE * sizeof(float);
    if (bytes < PARALLEL_BYTES)
        for (int i = 0; i < jobs; i++) interp_chunk(&j, i, 0);
    else cd_host_parallel(jobs, interp_chunk, &j);
    free(d);
    return 0;
}
