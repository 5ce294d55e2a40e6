/* The reference backend: plain double-precision C bind and interpolation. */
#include "bind/binding.h"
#include <assert.h>
#include <stdlib.h>
#include <string.h>

cd_status cd_bind_reference(cd_context *ctx, const cd_cage_geometry *g, cd_binding *b)
{
    assert(g->vertex_count == b->cage_vertex_count && b->point_count > 0);
    const double started = cd_now();
    double *row = cd_malloc_array((size_t)g->vertex_count, sizeof(double));
    if (!row) return cd_fail_alloc(ctx, "a row of weights", (size_t)g->vertex_count, sizeof(double));
    const int32_t m = g->vertex_count;
    int64_t step = b->point_count / 100 + 1;
    for (int64_t i = 0; i < b->point_count; i++) {
        if (i % step == 0 && cd_report_progress(ctx, "bind", (double)i / (double)b->point_count)) {
            free(row);
            return cd_fail(ctx, CD_ERR_CANCELLED, "bind cancelled at point %lld", (long long)i);
        }
        int near = 0;
        cd_mvc_point(g, b->rest_points + 3 * i, row, &near);
        b->near_surface_count += near;
        for (int32_t v = 0; v < m; v++) cd_weight_store(b, cd_weight_index(i, v, m), row[v]);
    }
    /* padding lanes of the last tile: zero */
    for (int64_t i = b->point_count; i < b->tile_count * CD_TILE; i++)
        for (int32_t v = 0; v < m; v++) cd_weight_store(b, cd_weight_index(i, v, m), 0);
    cd_report_progress(ctx, "bind", 1.0);
    free(row);
    b->timings.kernel = cd_now() - started; /* all of it, in double precision */
    return CD_OK;
}

cd_status cd_evaluate_reference(cd_context *ctx, const cd_binding *b, const double *deformed, double *out_d,
                                float *out_f)
{
    const int32_t m = b->cage_vertex_count;
    double *disp = cd_malloc_array((size_t)m * 3, sizeof(double));
    if (!disp) return cd_fail_alloc(ctx, "the cage displacements", (size_t)m * 3, sizeof(double));
    for (int32_t i = 0; i < 3 * m; i++) disp[i] = deformed[i] - b->rest_cage[i];
    for (int64_t tile = 0; tile < b->tile_count; tile++) {
        double acc[CD_TILE][3];
        memset(acc, 0, sizeof acc);
        for (int32_t v = 0; v < m; v++) {
            size_t base = ((size_t)tile * (size_t)m + (size_t)v) * CD_TILE;
            for (int l = 0; l < CD_TILE; l++) {
                double w = cd_weight_load(b, base + l);
                acc[l][0] += w * disp[3 * v];
                acc[l][1] += w * disp[3 * v + 1];
                acc[l][2] += w * disp[3 * v + 2];
            }
        }
        for (int l = 0; l < CD_TILE; l++) {
            int64_t i = tile * CD_TILE + l;
            if (i >= b->point_count) break;
            for (int j = 0; j < 3; j++) {
                double p = b->rest_points[3 * i + j] + acc[l][j];
                if (out_d) out_d[3 * i + j] = p;
                else out_f[3 * i + j] = (float)p;
            }
        }
    }
    free(disp);
    return CD_OK;
}
