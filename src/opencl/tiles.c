/* Packing points and triangles for the kernels (kernels/mvc.cl), shared by the
 * bind and the winding number. */
#include "bind/binding.h"
#include "opencl/runtime.h"
#include "host/host.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Work-group size: each work-item already does 16-wide vector arithmetic,
 * so on CPU devices one work-item per group stops PoCL from packing work-
 * items into (much slower) wider vectors; 3x faster measured.  Other
 * devices choose their own. */
const size_t *cd_cl_group_size(const struct cd_cl_state *cl)
{
    static const size_t one = 1;
    return cl->is_cpu ? &one : NULL;
}

/* Tiles of 16 points, x[16] y[16] z[16], relative to center (so that float
 * results do not depend on where the cage sits) and times scale (a power
 * of two: exact); padding repeats the last point.  Slices of tiles on the
 * pool's threads: the copy writes fresh memory, and its page faults and
 * conversions had been 8% of a 44-triangle bind on one thread. */
#define PACK_SLICE_TILES 2048

typedef struct {
    const double *pts;
    int64_t n, tiles, slice_tiles;
    int dbl;
    const double *center;
    double scale;
    void *buf;
    double largest[64]; /* per thread: the largest |packed coordinate| */
    int isa;            /* 2 AVX-512F, 1 AVX2, 0 the scalar loop */
} pack_job;

/* One tile's coordinates into its x[16] y[16] z[16] (T: float or double),
 * each lane's largest |value| into big[] (16 short chains of max instead
 * of one long one, which had made the packing 4% of a 44-triangle bind). */
#define PACK_TILE(T)                                                                                       \
    do {                                                                                                   \
        T *restrict out = (T *)p->buf + (size_t)t * 3 * CD_TILE;                                           \
        for (int l = 0; l < CD_TILE; l++) {                                                                \
            const int64_t i = t * CD_TILE + l < p->n ? t * CD_TILE + l : p->n - 1; /* padding: the last */ \
            for (int j = 0; j < 3; j++) {                                                                  \
                const double v = (p->pts[3 * i + j] - p->center[j]) * p->scale;                            \
                out[j * CD_TILE + l] = (T)v;                                                               \
                big[l] = fabs(v) > big[l] ? fabs(v) : big[l];                                              \
            }                                                                                              \
        }                                                                                                  \
    } while (0)

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define HAVE_PACK_VARIANTS 1

/* PACK_TILE(float) for a whole tile, the same arithmetic on vectors: the
 * interleaved x y z of 16 points deinterleaved in registers, (v - c) s in
 * double, converted (rounded as the scalar cast), |v| folded into *big.
 * (The scalar loop had been 4-5% of a tight cage's bind.) */
__attribute__((target("avx512f"))) static void pack_tile_avx512(const double *pts, const double *center, double scale,
                                                                float *out, double *big)
{
    /* 8 points = d0 d1 d2: x from d0/d1 lanes 0 3 6 9 12 15 and d2's 2 5; y 1 4 7 10 13 and 0 3 6; z 2 5 8 11 14
     * and 1 4 7 */
    const __m512i from01[3] = {_mm512_setr_epi64(0, 3, 6, 9, 12, 15, 0, 0), _mm512_setr_epi64(1, 4, 7, 10, 13, 0, 0, 0),
                               _mm512_setr_epi64(2, 5, 8, 11, 14, 0, 0, 0)};
    const __m512i from2[3] = {_mm512_setr_epi64(0, 0, 0, 0, 0, 0, 2, 5), _mm512_setr_epi64(0, 0, 0, 0, 0, 0, 3, 6),
                              _mm512_setr_epi64(0, 0, 0, 0, 0, 1, 4, 7)};
    const __mmask8 lanes2[3] = {0xC0, 0xE0, 0xE0};
    __m512d m = _mm512_loadu_pd(big);
    for (int h = 0; h < CD_TILE; h += 8) {
        const __m512d d0 = _mm512_loadu_pd(pts + 3 * h), d1 = _mm512_loadu_pd(pts + 3 * h + 8);
        const __m512d d2 = _mm512_loadu_pd(pts + 3 * h + 16);
        for (int j = 0; j < 3; j++) {
            const __m512d c = _mm512_mask_permutexvar_pd(_mm512_permutex2var_pd(d0, from01[j], d1), lanes2[j], from2[j],
                                                         d2);
            const __m512d v = _mm512_mul_pd(_mm512_sub_pd(c, _mm512_set1_pd(center[j])), _mm512_set1_pd(scale));
            m = _mm512_max_pd(_mm512_abs_pd(v), m); /* a NaN |v| left out, as the scalar test does */
            _mm256_storeu_ps(out + j * CD_TILE + h, _mm512_cvtpd_ps(v));
        }
    }
    _mm512_storeu_pd(big, m);
}

__attribute__((target("avx2"))) static void pack_tile_avx2(const double *pts, const double *center, double scale,
                                                           float *out, double *big)
{
    const __m256d sign = _mm256_set1_pd(-0.0);
    __m256d m[2] = {_mm256_loadu_pd(big), _mm256_loadu_pd(big + 4)};
    for (int h = 0; h < CD_TILE; h += 4) {
        /* 4 points = d0 d1 d2 = x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3 */
        const __m256d d0 = _mm256_loadu_pd(pts + 3 * h), d1 = _mm256_loadu_pd(pts + 3 * h + 4);
        const __m256d d2 = _mm256_loadu_pd(pts + 3 * h + 8);
        const __m256d c[3] = {
            _mm256_permute4x64_pd(_mm256_blend_pd(_mm256_blend_pd(d0, d1, 0x4), d2, 0x2), 0x6C), /* x0 x3 x2 x1 */
            _mm256_blend_pd(_mm256_blend_pd(_mm256_permute_pd(d0, 0x5), _mm256_permute_pd(d1, 0x5), 0x6),
                            _mm256_permute_pd(d2, 0x5), 0x8),
            _mm256_blend_pd(_mm256_blend_pd(_mm256_permute2f128_pd(d0, d2, 0x21), d1, 0x2), d2, 0x8)};
        for (int j = 0; j < 3; j++) {
            const __m256d v = _mm256_mul_pd(_mm256_sub_pd(c[j], _mm256_set1_pd(center[j])), _mm256_set1_pd(scale));
            m[(h / 4) % 2] = _mm256_max_pd(_mm256_andnot_pd(sign, v), m[(h / 4) % 2]); /* NaN left out */
            _mm_storeu_ps(out + j * CD_TILE + h, _mm256_cvtpd_ps(v));
        }
    }
    _mm256_storeu_pd(big, m[0]);
    _mm256_storeu_pd(big + 4, m[1]);
}
#endif

static void pack_slice(void *arg, int slice, int thread)
{
    pack_job *p = arg;
    const int64_t first = (int64_t)slice * p->slice_tiles;
    const int64_t end = first + p->slice_tiles < p->tiles ? first + p->slice_tiles : p->tiles;
    double big[CD_TILE] = {0};
    for (int64_t t = first; t < end; t++) {
#ifdef HAVE_PACK_VARIANTS
        if (!p->dbl && p->isa && (t + 1) * CD_TILE <= p->n) { /* a whole tile */
            const double *pts = p->pts + 3 * (size_t)t * CD_TILE;
            float *out = (float *)p->buf + (size_t)t * 3 * CD_TILE;
            if (p->isa == 2) pack_tile_avx512(pts, p->center, p->scale, out, big);
            else pack_tile_avx2(pts, p->center, p->scale, out, big);
            continue;
        }
#endif
        if (p->dbl) PACK_TILE(double);
        else PACK_TILE(float);
    }
    double largest = p->largest[thread];
    for (int l = 0; l < CD_TILE; l++) largest = big[l] > largest ? big[l] : largest;
    p->largest[thread] = largest;
}
#undef PACK_TILE

void *cd_cl_pack_points(cd_host_pool *pool, const double *pts, int64_t n, int64_t tiles, int dbl,
                        const double center[3], double scale, double *largest)
{
    return cd_cl_pack_points_on(2, pool, pts, n, tiles, dbl, center, scale, largest);
}

void *cd_cl_pack_points_on(int isa, cd_host_pool *pool, const double *pts, int64_t n, int64_t tiles, int dbl,
                           const double center[3], double scale, double *largest)
{
    size_t count = (size_t)tiles * 3 * CD_TILE;
    pack_job p = {pts, n,      tiles, PACK_SLICE_TILES,
                  dbl, center, scale, cd_malloc_large(count, dbl ? sizeof(double) : sizeof(float)),
                  {0}, 0};
    p.isa = cd_host_vector_isa(isa);
    if (!p.buf) return NULL;
    if (tiles / p.slice_tiles > 65536) p.slice_tiles = tiles / 65536 + 1; /* an int count of slices */
    cd_host_parallel(pool, (int)((tiles + p.slice_tiles - 1) / p.slice_tiles), pack_slice, &p); /* one: no thread */
    if (largest) {
        *largest = 0;
        for (int t = 0; t < 64; t++) *largest = p.largest[t] > *largest ? p.largest[t] : *largest;
    }
    return p.buf;
}

/* The triangles' records (corners relative to the centre, edges, normal,
 * tau^2 |N|^2 of the elevation test, infinite for a sliver: cd_is_sliver),
 * lengths times g->kernel_scale (exact) as the points'. */
void *cd_cl_pack_triangles(const cd_cage_geometry *g, int dbl, double tau)
{
    void *buf = cd_malloc_array((size_t)g->triangle_count * CD_TRI_STRIDE, dbl ? sizeof(double) : sizeof(float));
    if (!buf) return NULL;
    const double s = g->kernel_scale;
    for (int32_t t = 0; t < g->triangle_count; t++) {
        const cd_tri_geom *tg = &g->tris[t];
        double rec[CD_TRI_STRIDE];
        for (int k = 0; k < 3; k++)
            for (int j = 0; j < 3; j++) {
                rec[3 * k + j] = (tg->p[k][j] - g->center[j]) * s;
                rec[9 + 3 * k + j] = tg->edge[k][j] * s;
            }
        for (int j = 0; j < 3; j++) rec[18 + j] = tg->normal[j] * s * s;
        const double normal_length = tg->normal_length * s * s;
        rec[21] = cd_is_sliver(tg) ? INFINITY : tau * tau * normal_length * normal_length;
        for (int k = 0; k < CD_TRI_STRIDE; k++) {
            if (dbl) ((double *)buf)[(size_t)t * CD_TRI_STRIDE + k] = rec[k];
            else ((float *)buf)[(size_t)t * CD_TRI_STRIDE + k] = (float)rec[k];
        }
    }
    return buf;
}
