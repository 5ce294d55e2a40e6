/* Streamed evaluation: model positions for many deformed cages without the
 * dense weight matrix.  The points are bound tile by tile into one reused
 * tile binding (the same bind kernel and careful host path as cd_bind, with
 * the same cage geometry, so every weight is the one the dense bind makes),
 * each tile's weights are multiplied at once by the displacements of a chunk
 * of frames, the positions go to the caller's sink, and the tile is dropped.
 * Nothing of size points x cage vertices is ever held. */
#include "bind/binding.h"
#include <inttypes.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Weights of one tile: large enough that the per-tile set-up (kernel launch,
 * packing) is noise next to the bind, small enough to leave the memory limit
 * to everything else. */
#define STREAM_TILE_BYTES_MAX ((uint64_t)96 << 20)
#define STREAM_POINT_QUANTUM 1024 /* 64 kernel tiles: one work-group's worth on CPU devices */
#define STREAM_BATCH 8            /* frames per pass of the batch kernel */

typedef struct stream_plan {
    int64_t tile_points; /* points per tile (a multiple of CD_TILE) */
    int32_t frame_chunk; /* frames per product */
    uint64_t tile_bytes; /* weights of one tile */
} stream_plan;

static int tile_progress(void *user, const char *what, double fraction)
{
    cd_tile_callbacks *cb = user;
    (void)what;
    if (!cb->saved.progress) return 0;
    return cb->saved.progress(cb->saved.progress_user, cb->what, cb->base + cb->span * fraction);
}

static void tile_log(void *user, cd_log_level level, const char *message)
{
    cd_tile_callbacks *cb = user;
    /* per-tile notes (careful pairs of one tile) would repeat for every tile */
    if (level == CD_LOG_WARNING && cb->saved.log) cb->saved.log(cb->saved.log_user, level, message);
}

void cd_tile_callbacks_enter(cd_tile_callbacks *cb, cd_context *ctx)
{
    cb->ctx = ctx;
    cb->saved = ctx->options;
    ctx->options.progress = tile_progress;
    ctx->options.progress_user = cb;
    ctx->options.log = tile_log;
    ctx->options.log_user = cb;
}

void cd_tile_callbacks_leave(cd_tile_callbacks *cb)
{
    cb->ctx->options.progress = cb->saved.progress;
    cb->ctx->options.progress_user = cb->saved.progress_user;
    cb->ctx->options.log = cb->saved.log;
    cb->ctx->options.log_user = cb->saved.log_user;
}

static size_t weight_bytes(cd_precision p) { return p == CD_PRECISION_DOUBLE ? sizeof(double) : sizeof(float); }

static stream_plan make_plan(const cd_context *ctx, int64_t n, int32_t m, int32_t frames, int double_output)
{
    stream_plan plan;
    uint64_t limit = cd_memory_limit(ctx);
    uint64_t row = (uint64_t)m * weight_bytes(ctx->options.precision);
    uint64_t budget = limit / 8;
    if (budget > STREAM_TILE_BYTES_MAX) budget = STREAM_TILE_BYTES_MAX;
    /* below one work-group of points the launches cost more than the pairs */
    if (budget < row * STREAM_POINT_QUANTUM && limit / 2 >= row * STREAM_POINT_QUANTUM)
        budget = row * STREAM_POINT_QUANTUM;
    int64_t p = (int64_t)(budget / row);
    p = p / STREAM_POINT_QUANTUM * STREAM_POINT_QUANTUM;
    if (p < STREAM_POINT_QUANTUM) p = p / CD_TILE * CD_TILE;
    if (p < CD_TILE) p = CD_TILE;
    int64_t npad = (n + CD_TILE - 1) / CD_TILE * CD_TILE;
    if (p > npad) p = npad;
    plan.tile_points = p;
    plan.tile_bytes = cd_binding_bytes(p, m, ctx->options.precision);
    /* positions of one tile for a chunk of frames: within the same budget */
    uint64_t per_frame = (uint64_t)p * 3 * (double_output ? sizeof(double) : sizeof(float));
    uint64_t f = budget / per_frame;
    f = f / STREAM_BATCH * STREAM_BATCH;
    if (f < STREAM_BATCH) f = STREAM_BATCH;
    if (f > (uint64_t)frames) f = (uint64_t)frames;
    plan.frame_chunk = (int32_t)f;
    return plan;
}

static cd_status check_arguments(cd_context *ctx, const cd_cage *cage, const double *points, int64_t n, int64_t frames,
                                 const double *cages, size_t cages_len, cd_stream_sink sink)
{
    if (!ctx || !cage || !points || !cages || !sink)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_evaluate_streamed: NULL context, cage, points, cages or sink");
    if (n < 1 || n > (int64_t)INT32_MAX - CD_TILE)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_evaluate_streamed: point count %" PRId64 " out of range (1 .. %d)", n,
                       INT32_MAX - CD_TILE);
    if (frames < 1 || frames > INT32_MAX)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_evaluate_streamed: frame count %" PRId64 " out of range (1 .. %d)",
                       frames, INT32_MAX);
    const cd_status points_ok = cd_check_points(ctx, cage, points, n);
    if (points_ok != CD_OK) return points_ok;
    const size_t per_cage = 3 * (size_t)cage->vertex_count;
    if (cages_len / per_cage < (size_t)frames)
        return cd_fail(ctx, CD_ERR_ARGUMENT,
                       "cd_evaluate_streamed: the deformed cages have %zu values, %" PRId64
                       " frames x %lld vertices x 3 needed",
                       cages_len, frames, (long long)cage->vertex_count);
    for (size_t i = 0; i < (size_t)frames * per_cage; i++)
        if (!isfinite(cages[i]))
            return cd_fail(ctx, CD_ERR_INPUT, "frame %zu: deformed cage vertex %zu has a non-finite coordinate",
                           i / per_cage, i % per_cage / 3);
    return CD_OK;
}

cd_status cd_stream_bind_tile(cd_context *ctx, const cd_cage_geometry *g, const double *points, int64_t first,
                              int64_t count, cd_binding *tb)
{
    tb->point_count = count;
    tb->tile_count = (count + CD_TILE - 1) / CD_TILE;
    tb->near_surface_count = 0;
    free(tb->side); /* each bind allocates the tile's sides afresh */
    tb->side = NULL;
    memcpy(tb->rest_points, points + 3 * first, sizeof(double) * 3 * (size_t)count);
    return ctx->options.backend == CD_BACKEND_REFERENCE ? cd_bind_reference(ctx, g, tb) : cd_bind_opencl(ctx, g, tb);
}

/* Positions of the tile for frames [f0, f0 + count) into out (frame after frame). */
static cd_status evaluate_tile(cd_context *ctx, const cd_binding *tb, const double *cages, int32_t f0, int32_t count,
                               int double_output, float *out_f, double *out_d)
{
    const size_t per_cage = 3 * (size_t)tb->cage_vertex_count, per_frame = 3 * (size_t)tb->point_count;
    const double *c = cages + (size_t)f0 * per_cage;
    if (!double_output && ctx->options.backend == CD_BACKEND_OPENCL)
        return cd_evaluate_batch_opencl(ctx, tb, count, c, out_f);
    for (int32_t f = 0; f < count; f++) {
        cd_status st;
        double *od = double_output ? out_d + (size_t)f * per_frame : NULL;
        float *of = double_output ? NULL : out_f + (size_t)f * per_frame;
        if (ctx->options.backend == CD_BACKEND_REFERENCE)
            st = cd_evaluate_reference(ctx, tb, c + (size_t)f * per_cage, od, of);
        else st = cd_evaluate_opencl(ctx, tb, c + (size_t)f * per_cage, od, of);
        if (st != CD_OK) return st;
    }
    return CD_OK;
}

typedef struct stream_run {
    cd_context *ctx;
    const cd_cage_geometry *g;
    const double *points;
    int64_t n;
    int32_t frames;
    const double *cages;
    int double_output;
    cd_stream_sink sink;
    void *user;
    stream_plan plan;
    cd_binding *tile;
    float *out_f;
    double *out_d;
    int64_t near_surface;
} stream_run;

/* One tile: bind, then every chunk of frames to the sink. */
static cd_status run_tile(stream_run *r, int64_t first, cd_tile_callbacks *cb)
{
    int64_t count = r->n - first < r->plan.tile_points ? r->n - first : r->plan.tile_points;
    double tiles = (double)((r->n + r->plan.tile_points - 1) / r->plan.tile_points);
    cb->base = (double)(first / r->plan.tile_points) / tiles;
    cb->span = 0.9 / tiles; /* the bind; the products take the rest */
    cd_tile_callbacks_enter(cb, r->ctx);
    cd_status st = cd_stream_bind_tile(r->ctx, r->g, r->points, first, count, r->tile);
    cd_tile_callbacks_leave(cb);
    if (st != CD_OK) return st;
    r->near_surface += r->tile->near_surface_count;
    for (int32_t f0 = 0; f0 < r->frames; f0 += r->plan.frame_chunk) {
        int32_t fc = r->frames - f0 < r->plan.frame_chunk ? r->frames - f0 : r->plan.frame_chunk;
        st = evaluate_tile(r->ctx, r->tile, r->cages, f0, fc, r->double_output, r->out_f, r->out_d);
        if (st != CD_OK) return st;
        cd_stream_block blk = {
            first, count, f0, fc, r->double_output ? NULL : r->out_f, r->double_output ? r->out_d : NULL};
        if (r->sink(r->user, &blk))
            return cd_fail(r->ctx, CD_ERR_IO,
                           "the output sink failed on points %" PRId64 " to %" PRId64 ", frames %d to %d", first,
                           first + count - 1, f0, f0 + fc - 1);
    }
    if (cd_report_progress(r->ctx, "streamed evaluation", cb->base + 1.0 / tiles))
        return cd_fail(r->ctx, CD_ERR_CANCELLED, "streamed evaluation cancelled at point %" PRId64, first + count);
    return CD_OK;
}

static cd_status alloc_run_buffers(stream_run *r, const cd_cage *cage)
{
    cd_status st = cd_binding_alloc(r->ctx, r->plan.tile_points, cage->vertex_count, cage->triangle_count,
                                    r->ctx->options.precision, &r->tile);
    if (st != CD_OK) return st;
    cd_binding_keep_no_weights(r->tile);
    memcpy(r->tile->rest_cage, cage->vertices, sizeof(double) * 3 * (size_t)cage->vertex_count);
    memcpy(r->tile->cage_triangles, cage->triangles, sizeof(int32_t) * 3 * (size_t)cage->triangle_count);
    size_t values = (size_t)r->plan.tile_points * 3 * (size_t)r->plan.frame_chunk;
    if (r->double_output) r->out_d = cd_malloc_array(values, sizeof(double));
    else r->out_f = cd_malloc_array(values, sizeof(float));
    if (!r->out_d && !r->out_f)
        return cd_fail(r->ctx, CD_ERR_MEMORY, "out of memory for the streamed positions (%.1f MiB)",
                       (double)values * (r->double_output ? 8 : 4) / 1048576.0);
    return CD_OK;
}

cd_status cd_evaluate_streamed(cd_context *ctx, const cd_cage *cage, const double *points, int64_t point_count,
                               int64_t frame_count, const double *cages, size_t cages_len, int double_output,
                               cd_stream_sink sink, void *user)
{
    cd_status st = check_arguments(ctx, cage, points, point_count, frame_count, cages, cages_len, sink);
    if (st != CD_OK) return st;
    cd_cage_geometry g;
    st = cd_geometry_build(ctx, cage->vertices, cage->vertex_count, cage->triangles, cage->triangle_count, &g);
    if (st != CD_OK) return st;
    stream_run r;
    memset(&r, 0, sizeof r);
    r.ctx = ctx;
    r.g = &g;
    r.points = points;
    r.n = point_count;
    r.frames = (int32_t)frame_count;
    r.cages = cages;
    r.double_output = double_output != 0;
    r.sink = sink;
    r.user = user;
    r.plan = make_plan(ctx, point_count, (int32_t)cage->vertex_count, (int32_t)frame_count, r.double_output);
    st = alloc_run_buffers(&r, cage);
    cd_tile_callbacks cb;
    memset(&cb, 0, sizeof cb);
    cb.what = "streamed evaluation";
    for (int64_t first = 0; st == CD_OK && first < point_count; first += r.plan.tile_points)
        st = run_tile(&r, first, &cb);
    if (st == CD_OK) {
        cd_log(ctx, CD_LOG_INFO,
               "streamed evaluation: %" PRId64 " points in tiles of %" PRId64 " (%.1f MiB of weights each), "
               "%d frames in chunks of %d",
               point_count, r.plan.tile_points, r.plan.tile_bytes / 1048576.0, r.frames, r.plan.frame_chunk);
        if (r.near_surface > 0)
            cd_log(ctx, CD_LOG_WARNING,
                   "%" PRId64 " of %" PRId64 " points lie within 1e-6 of the cage's diagonal of its surface: their "
                   "weights change steeply with position (on the surface they are the surface interpolation)",
                   r.near_surface, point_count);
    }
    cd_binding_destroy(r.tile);
    free(r.out_f);
    free(r.out_d);
    cd_geometry_free(&g);
    return st;
}

int64_t cd_stream_tile_points(const cd_context *ctx, int64_t point_count, int64_t cage_vertex_count)
{
    if (!ctx || point_count < 1 || cage_vertex_count < 1 || cage_vertex_count > INT32_MAX) return 0;
    return make_plan(ctx, point_count, (int32_t)cage_vertex_count, 1, 0).tile_points;
}
