/* Packing points and triangles for the kernels (kernels/mvc.cl), shared by the
 * bind and the winding number. */
#include "bind/binding.h"
#include "opencl/runtime.h"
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
 * of two: exact); padding repeats the last point. */
void *cd_cl_pack_points(const double *pts, int64_t n, int64_t tiles, int dbl, const double center[3], double scale)
{
    size_t count = (size_t)tiles * 3 * CD_TILE;
    void *buf = cd_malloc_array(count, dbl ? sizeof(double) : sizeof(float));
    if (!buf) return NULL;
    for (int64_t t = 0; t < tiles; t++)
        for (int l = 0; l < CD_TILE; l++) {
            int64_t i = t * CD_TILE + l;
            if (i >= n) i = n - 1;
            for (int j = 0; j < 3; j++) {
                size_t k = (size_t)t * 3 * CD_TILE + (size_t)j * CD_TILE + (size_t)l;
                if (dbl) ((double *)buf)[k] = (pts[3 * i + j] - center[j]) * scale;
                else ((float *)buf)[k] = (float)((pts[3 * i + j] - center[j]) * scale);
            }
        }
    return buf;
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
