/* Bind files written tile by tile (cd_bind_save_streamed): the payload's
 * head (cage, points, model triangles), then for each tile of points a bind
 * into one of two reused tile bindings and its weight rows into the file
 * (by the row emitter's thread, while the next tile is bound into the other),
 * then the padding; the header last.  The same bytes as a dense bind and
 * save, without the weight matrix: no gigabytes to fault in (about 1.3 GB/s
 * per thread on a virtual machine) and the file's work beside the bind. */
#include "bind/binding.h"
#include "bind/bindfile_io.h"
#include "bind/row_emitter.h"
#include <inttypes.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    const cd_cage *cage;
    const cd_cage_geometry *g;
    const double *points;
    int64_t n;
    const int32_t *model_triangles;
    int64_t model_triangle_count;
    const cd_bind_header *header;
    cd_binding *tile[2];         /* tile[1]: NULL where one tile holds all points */
    int zero_or_one;             /* cd_cage_winding_zero_or_one, asked once */
    cd_bind_save_report *report; /* the full-size report being filled */
} save_run;

static cd_status check_arguments(cd_context *ctx, const cd_cage *cage, const double *points, int64_t n,
                                 const int32_t *tris, int64_t tri_count, const char *path,
                                 const cd_bind_save_report *report)
{
    if (!ctx || !cage || !points || !path)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_bind_save_streamed: NULL context, cage, points or path");
    if (n < 1 || n > (int64_t)INT32_MAX - CD_TILE)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_bind_save_streamed: point count %" PRId64 " out of range (1 .. %d)", n,
                       INT32_MAX - CD_TILE);
    if (tri_count < 0 || (tri_count > 0 && !tris) || tri_count > CD_MAX_COUNT)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_bind_save_streamed: bad model triangles (%" PRId64 ")", tri_count);
    if (report && cd_struct_size_check(ctx, NULL, 0, "cd_bind_save_streamed: report", report,
                                       CD_STRUCT_MIN(cd_bind_save_report, timings), sizeof *report) != CD_OK)
        return CD_ERR_ARGUMENT;
    const cd_status points_ok = cd_check_points(ctx, cage, points, n);
    if (points_ok != CD_OK) return points_ok;
    for (int64_t i = 0; i < 3 * tri_count; i++)
        if (tris[i] < 0 || tris[i] >= n)
            return cd_fail(ctx, CD_ERR_INPUT, "triangle %" PRId64 " refers to point %d, but there are %" PRId64, i / 3,
                           tris[i], n);
    return CD_OK;
}

/* The tile's bind into the report: its steps, counts and side of the cage. */
static cd_status add_tile_report(cd_context *ctx, const save_run *r, const cd_binding *tile, double seconds,
                                 cd_bind_save_report *rep)
{
    cd_bind_timings *t = &rep->timings;
    const cd_bind_timings *k = &tile->timings; /* the backend's own steps (binding.c adds up a dense bind's) */
    t->kernel += k->kernel;
    t->careful += k->careful;
    t->normalize += seconds - k->kernel - k->careful;
    t->careful_pairs += k->careful_pairs;
    t->recomputed_points += k->recomputed_points;
    rep->near_surface_count += tile->near_surface_count;
    int64_t outside = 0, winding = 0;
    const double started = cd_now();
    cd_status st = cd_outside_of(ctx, tile, r->g, r->zero_or_one, &outside, &winding, NULL);
    rep->outside_seconds += cd_now() - started;
    rep->outside_count += outside;
    rep->winding_points += winding;
    return st;
}

/* One tile's bind into tile (its progress folded into the call's) and report. */
static cd_status bind_one(cd_context *ctx, save_run *r, int64_t first, cd_binding *tile)
{
    const int64_t count = r->n - first < r->report->tile_points ? r->n - first : r->report->tile_points;
    cd_tile_callbacks cb = {NULL, {0}, "bind", (double)first / (double)r->n, (double)count / (double)r->n};
    const double started = cd_now();
    memset(&tile->timings, 0, sizeof tile->timings); /* the backend adds some counts up */
    cd_tile_callbacks_enter(&cb, ctx);
    cd_status st = cd_stream_bind_tile(ctx, r->g, r->points, first, count, tile);
    cd_tile_callbacks_leave(&cb);
    const double seconds = cd_now() - started;
    r->report->timings.bind += seconds; /* the tiles' binds (the caller takes them out of the writing) */
    if (st == CD_OK) st = add_tile_report(ctx, r, tile, seconds, r->report);
    if (st == CD_OK && cd_report_progress(ctx, "bind", (double)(first + count) / (double)r->n))
        st = cd_fail(ctx, CD_ERR_CANCELLED, "bind cancelled at point %" PRId64, first + count);
    return st;
}

/* The payload (cd_bind_save_file's emit): head, tiles, padding.  Tiles
 * alternate between the two tile bindings, the emitter writing one while
 * the other is bound (on the calling thread where it could not start). */
static cd_status emit_streamed(cd_context *ctx, const void *obj, cd_bind_sink *s)
{
    save_run *r = (save_run *)obj;
    const cd_cage *c = r->cage;
    cd_binding_emit_head(s, c->vertices, (int32_t)c->vertex_count, c->triangles, (int32_t)c->triangle_count, r->points,
                         r->n, r->model_triangles, r->model_triangle_count);
    cd_row_emitter *e = r->tile[1] ? cd_row_emitter_start(s, (int32_t)c->vertex_count,
                                                          r->tile[0]->precision == CD_PRECISION_DOUBLE)
                                   : NULL;
    cd_status st = CD_OK;
    int failed = s->failed;
    for (int64_t first = 0, k = 0; st == CD_OK && !failed && first < r->n; first += r->report->tile_points, k++) {
        cd_binding *tile = r->tile[e ? k & 1 : 0];
        st = bind_one(ctx, r, first, tile);
        if (st == CD_OK && e) failed = cd_row_emitter_post(e, tile);
        else if (st == CD_OK) st = cd_binding_emit_weights(ctx, tile, s), failed = s->failed;
    }
    if (e) cd_row_emitter_stop(e);
    if (st == CD_OK) cd_binding_emit_padding(s, r->header);
    return st;
}

/* The reused tile binding, with the cage. */
static cd_status make_tile(cd_context *ctx, const cd_cage *cage, int64_t tile_points, cd_binding **tile)
{
    cd_status st = cd_binding_alloc(ctx, tile_points, (int32_t)cage->vertex_count, (int32_t)cage->triangle_count,
                                    ctx->options.precision, tile);
    if (st != CD_OK) return st;
    cd_binding_keep_no_weights(*tile);
    memcpy((*tile)->rest_cage, cage->vertices, sizeof(double) * 3 * (size_t)cage->vertex_count);
    memcpy((*tile)->cage_triangles, cage->triangles, sizeof(int32_t) * 3 * (size_t)cage->triangle_count);
    return CD_OK;
}

cd_status cd_bind_save_streamed(cd_context *ctx, const cd_cage *cage, const double *points, int64_t point_count,
                                const int32_t *model_triangles, int64_t model_triangle_count, const char *path,
                                cd_bind_save_report *report)
{
    const double started = cd_now();
    cd_status st = check_arguments(ctx, cage, points, point_count, model_triangles, model_triangle_count, path, report);
    if (st != CD_OK) return st;
    cd_bind_save_report full;
    memset(&full, 0, sizeof full);
    full.struct_size = sizeof full;
    full.timings.struct_size = sizeof full.timings;
    full.timings.pairs = point_count * cage->triangle_count;
    full.tile_points = cd_stream_tile_points(ctx, point_count, cage->vertex_count);
    const cd_bind_header h = cd_binding_file_header(point_count, (int32_t)cage->vertex_count,
                                                    (int32_t)cage->triangle_count, model_triangle_count,
                                                    ctx->options.precision == CD_PRECISION_DOUBLE);
    full.file_bytes = CD_HEADER_BYTES + h.payload;
    cd_cage_geometry g;
    st = cd_geometry_build(ctx, cage->vertices, cage->vertex_count, cage->triangles, cage->triangle_count, &g);
    if (st != CD_OK) return st;
    save_run r = {cage, &g, points, point_count, model_triangles, model_triangle_count, &h, {NULL, NULL}, 0, &full};
    st = make_tile(ctx, cage, full.tile_points, &r.tile[0]);
    if (st == CD_OK && point_count > full.tile_points) st = make_tile(ctx, cage, full.tile_points, &r.tile[1]);
    if (st == CD_OK) r.zero_or_one = cd_cage_winding_zero_or_one(r.tile[0], &g);
    /* the device and its kernels first (timed apart, as cd_bind does) */
    if (st == CD_OK && ctx->options.backend == CD_BACKEND_OPENCL)
        st = cd_bind_opencl_prepare(ctx, &g, r.tile[0], &full.timings);
    const double file_started = cd_now();
    if (st == CD_OK) st = cd_bind_save_file(ctx, path, &h, emit_streamed, &r);
    /* writing: all of the file's time but the tiles' binds and outside tests */
    full.write_seconds = cd_now() - file_started - full.timings.bind - full.outside_seconds;
    cd_binding_destroy(r.tile[0]);
    cd_binding_destroy(r.tile[1]);
    cd_geometry_free(&g);
    if (st != CD_OK) return st;
    if (full.near_surface_count > 0)
        cd_log(ctx, CD_LOG_WARNING,
               "%" PRId64 " of %" PRId64 " points lie within 1e-6 of the cage's diagonal of its surface: their "
               "weights change steeply with position (on the surface they are the surface interpolation)",
               full.near_surface_count, point_count);
    cd_log(ctx, CD_LOG_INFO,
           "bind: %" PRId64 " points in tiles of %" PRId64 ", %" PRId64 " of %" PRId64 " pairs took the careful path",
           point_count, full.tile_points, full.timings.careful_pairs, full.timings.pairs);
    full.timings.total = cd_now() - started;
    /* as a dense bind's: bind = prepare + kernel + careful + normalize, the rest of the call apart */
    const double tiles = full.timings.bind;
    full.timings.bind = full.timings.total - full.timings.device - full.timings.kernels - full.write_seconds -
                        full.outside_seconds;
    full.timings.prepare = full.timings.bind - tiles;
    if (report) cd_struct_write(report, &full, sizeof full);
    return CD_OK;
}
