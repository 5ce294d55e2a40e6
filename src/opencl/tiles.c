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

static void pack_slice(void *arg, int slice, int thread)
{
    pack_job *p = arg;
    const int64_t first = (int64_t)slice * p->slice_tiles;
    const int64_t end = first + p->slice_tiles < p->tiles ? first + p->slice_tiles : p->tiles;
    double big[CD_TILE] = {0};
    for (int64_t t = first; t < end; t++) {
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
    size_t count = (size_t)tiles * 3 * CD_TILE;
    pack_job p = {pts, n,      tiles, PACK_SLICE_TILES,
                  dbl, center, scale, cd_malloc_large(count, dbl ? sizeof(double) : sizeof(float)),
                  {0}};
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
 * tau^2 |N|^2), lengths times g->kernel_scale (exact) as the points'. */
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
        rec[21] = tau * tau * normal_length * normal_length;
        for (int k = 0; k < CD_TRI_STRIDE; k++) {
            if (dbl) ((double *)buf)[(size_t)t * CD_TRI_STRIDE + k] = rec[k];
            else ((float *)buf)[(size_t)t * CD_TRI_STRIDE + k] = (float)rec[k];
        }
    }
    return buf;
}
