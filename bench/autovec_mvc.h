/* The gcc-vectorised C peer of the bind (bench_core): src/mvc/formula.h's
 * mean-vector MVC in float, written as a user of a vectorising compiler
 * would write it: triangles outer, points inner over structure-of-arrays
 * coordinates, every branch a select, the kernel's atan2 polynomial inline
 * (a libm call stops the vectoriser), compiled like the benchmarks with
 * -O3 -march=native -fno-math-errno (a sqrtf that may set errno is not
 * vectorised either) and, for its three functions, -fno-trapping-math:
 * without AVX-512's masks GCC keeps the selects after comparisons that may
 * trap as branches and vectorised nothing (AVX2: "control flow in loop",
 * 48-60 M pairs/s on 2 cores, the loop scalar); no careful path and no
 * normalisation (the sums are normalised for the check).  On the threads
 * of the run, points split in equal ranges. */
#ifndef BENCH_AUTOVEC_MVC_H
#define BENCH_AUTOVEC_MVC_H
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdlib.h>

/* A triangle as the peer reads it: corners, edges p_{k+1} - p_k, normal, its vertices. */
typedef struct {
    float p[3][3], e[3][3], n[3];
    int32_t v[3];
} autovec_tri;

typedef struct {
    const float *x, *y, *z; /* the points */
    int64_t first, count;
    const autovec_tri *tris;
    int32_t tri_count;
    float *w; /* cage vertices x points (vertex-major: the point loop writes in order) */
    int64_t stride;
} autovec_job;

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC push_options
#pragma GCC optimize("no-trapping-math")
#endif

/* atan2(s, d) for s >= 0: kernels/mvc.cl's angle(). */
static inline float autovec_angle(float s, float d)
{
    const float ad = fabsf(d), lo = ad < s ? ad : s, hi = ad < s ? s : ad;
    const int reduce = lo > hi * 0.41421356237f;
    const float t = (reduce ? lo - hi : lo) / (reduce ? lo + hi : hi), z = t * t;
    float r = (((8.05374449538e-2f * z - 1.38776856032e-1f) * z + 1.99777106478e-1f) * z - 3.33329491539e-1f) * z * t +
              t;
    r = reduce ? r + 0.78539816339744831f : r;
    r = s > ad ? 1.5707963267948966f - r : r;
    return d < 0 ? 3.1415926535897931f - r : r;
}

/* theta_k / |c_k| for c = (cx, cy, cz) and dot = a_k . a_{k+1} (formula.h's g_k) */
static inline float autovec_g(float cx, float cy, float cz, float dot)
{
    const float s = sqrtf(cx * cx + cy * cy + cz * cz);
    const float by_s = autovec_angle(s, dot) / s, by_dot = 1 / dot; /* both, then a select */
    return s > 0 ? by_s : (dot > 0 ? by_dot : 0);
}

/* One triangle for count points; restrict parameters (gcc gives up on more
 * than 10 run-time alias checks, and restrict on locals does not count). */
static void autovec_points(const autovec_tri *t, const float *restrict x, const float *restrict y,
                           const float *restrict z, int64_t count, float *restrict w0, float *restrict w1,
                           float *restrict w2)
{
    /* the triangle in scalars: no reloads through a pointer the stores may alias */
    const float p0x = t->p[0][0], p0y = t->p[0][1], p0z = t->p[0][2], p1x = t->p[1][0], p1y = t->p[1][1];
    const float p1z = t->p[1][2], p2x = t->p[2][0], p2y = t->p[2][1], p2z = t->p[2][2];
    const float e0x = t->e[0][0], e0y = t->e[0][1], e0z = t->e[0][2], e1x = t->e[1][0], e1y = t->e[1][1];
    const float e1z = t->e[1][2], e2x = t->e[2][0], e2y = t->e[2][1], e2z = t->e[2][2];
    const float nx = t->n[0], ny = t->n[1], nz = t->n[2];
    for (int64_t i = 0; i < count; i++) {
        const float a0x = p0x - x[i], a0y = p0y - y[i], a0z = p0z - z[i];
        const float a1x = p1x - x[i], a1y = p1y - y[i], a1z = p1z - z[i];
        const float a2x = p2x - x[i], a2y = p2y - y[i], a2z = p2z - z[i];
        /* c_k = a_k x e_k */
        const float c0x = a0y * e0z - a0z * e0y, c0y = a0z * e0x - a0x * e0z, c0z = a0x * e0y - a0y * e0x;
        const float c1x = a1y * e1z - a1z * e1y, c1y = a1z * e1x - a1x * e1z, c1z = a1x * e1y - a1y * e1x;
        const float c2x = a2y * e2z - a2z * e2y, c2y = a2z * e2x - a2x * e2z, c2z = a2x * e2y - a2y * e2x;
        const float g0 = autovec_g(c0x, c0y, c0z, a0x * a1x + a0y * a1y + a0z * a1z);
        const float g1 = autovec_g(c1x, c1y, c1z, a1x * a2x + a1y * a2y + a1z * a2z);
        const float g2 = autovec_g(c2x, c2y, c2z, a2x * a0x + a2y * a0y + a2z * a0z);
        const float mx = -0.5f * (g0 * c0x + g1 * c1x + g2 * c2x);
        const float my = -0.5f * (g0 * c0y + g1 * c1y + g2 * c2y);
        const float mz = -0.5f * (g0 * c0z + g1 * c1z + g2 * c2z);
        const float inv = 1 / (a0x * nx + a0y * ny + a0z * nz);
        w0[i] += (mx * c1x + my * c1y + mz * c1z) * inv;
        w1[i] += (mx * c2x + my * c2y + mz * c2z) * inv;
        w2[i] += (mx * c0x + my * c0y + mz * c0z) * inv;
    }
}

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC pop_options
#endif

static void *autovec_thread(void *arg)
{
    const autovec_job *j = arg;
    const size_t at = (size_t)j->first, stride = (size_t)j->stride;
    for (int32_t k = 0; k < j->tri_count; k++) {
        const autovec_tri *t = &j->tris[k];
        autovec_points(t, j->x + at, j->y + at, j->z + at, j->count, j->w + (size_t)t->v[0] * stride + at,
                       j->w + (size_t)t->v[1] * stride + at, j->w + (size_t)t->v[2] * stride + at);
    }
    return NULL;
}

/* Unnormalised weights w (cage vertices x n, zeroed here) of n points
 * (x, y, z) in the cage (vertices v, triangles tv) on `threads` threads. */
static void autovec_bind(const float *x, const float *y, const float *z, int64_t n, const double *v, const int32_t *tv,
                         int32_t tri_count, int32_t vertex_count, int threads, float *w)
{
    autovec_tri *tris = malloc(sizeof *tris * (size_t)tri_count);
    if (!tris) return;
    for (int32_t t = 0; t < tri_count; t++) {
        double p[3][3];
        for (int k = 0; k < 3; k++)
            for (int q = 0; q < 3; q++) p[k][q] = v[3 * tv[3 * t + k] + q];
        for (int k = 0; k < 3; k++) {
            tris[t].v[k] = tv[3 * t + k];
            for (int q = 0; q < 3; q++) {
                tris[t].p[k][q] = (float)p[k][q];
                tris[t].e[k][q] = (float)(p[(k + 1) % 3][q] - p[k][q]);
            }
        }
        const double *e0 = &p[1][0], *e1 = &p[2][0];
        double u[3] = {e0[0] - p[0][0], e0[1] - p[0][1], e0[2] - p[0][2]};
        double s[3] = {e1[0] - p[0][0], e1[1] - p[0][1], e1[2] - p[0][2]};
        tris[t].n[0] = (float)(u[1] * s[2] - u[2] * s[1]);
        tris[t].n[1] = (float)(u[2] * s[0] - u[0] * s[2]);
        tris[t].n[2] = (float)(u[0] * s[1] - u[1] * s[0]);
    }
    for (size_t i = 0; i < (size_t)vertex_count * (size_t)n; i++) w[i] = 0;
    if (threads < 1) threads = 1;
    if (threads > 64) threads = 64;
    autovec_job jobs[64];
    pthread_t tid[64];
    for (int k = 0; k < threads; k++) {
        const int64_t a = n * k / threads, b = n * (k + 1) / threads;
        jobs[k] = (autovec_job){x, y, z, a, b - a, tris, tri_count, w, n};
    }
    int started = 1;
    for (int k = 1; k < threads; k++, started++)
        if (pthread_create(&tid[k], NULL, autovec_thread, &jobs[k]) != 0) break;
    for (int k = started; k < threads; k++) autovec_thread(&jobs[k]);
    autovec_thread(&jobs[0]);
    for (int k = 1; k < started; k++) pthread_join(tid[k], NULL);
    free(tris);
}
#endif
