/* Dense or streamed: the decision and its one line, and the streamed deform. */
#include "streamed.h"
#include <string.h>

/* "1.50 GiB", "13.8 MiB", "96.0 KiB" */
static const char *size_text(uint64_t bytes, char *buf, size_t n)
{
    if (bytes >= ((uint64_t)1 << 30)) snprintf(buf, n, "%.2f GiB", bytes / 1073741824.0);
    else if (bytes >= ((uint64_t)1 << 20)) snprintf(buf, n, "%.1f MiB", bytes / 1048576.0);
    else snprintf(buf, n, "%.1f KiB", bytes / 1024.0);
    return buf;
}

int cli_use_streaming(const cli_options *o, cd_context *ctx, const char *cmd, uint64_t dense_bytes)
{
    uint64_t limit = cd_memory_limit(ctx);
    const char *whose = o->ctx.memory_limit ? "--memory-limit" : "available memory";
    char need[32], lim[32];
    size_text(dense_bytes, need, sizeof need);
    size_text(limit, lim, sizeof lim);
    if (o->streaming) {
        cli_note(o, "%s: streamed evaluation (--streaming; the dense weights would need %s)\n", cmd, need);
        return 1;
    }
    if (limit && dense_bytes > limit) {
        cli_note(o, "%s: streamed evaluation (the dense weights would need %s, more than the memory limit of %s, %s)\n",
                 cmd, need, lim, whose);
        return 1;
    }
    cli_note(o, "%s: dense evaluation (%s of weights within the memory limit of %s, %s)\n", cmd, need, lim, whose);
    return 0;
}

typedef struct deform_sink {
    double *pos;
} deform_sink;

static int copy_block(void *user, const cd_stream_block *b)
{
    deform_sink *s = user;
    memcpy(s->pos + 3 * b->first_point, b->positions_d, sizeof(double) * 3 * (size_t)b->point_count);
    return 0;
}

cd_status cli_stream_deform(cd_context *ctx, const cli_options *o, const cd_cage *cage, const cd_mesh *model,
                            const char *model_path, const double *deformed, double *pos)
{
    int32_t n = cd_mesh_vertex_count(model);
    const double *pts = cd_mesh_vertices(model);
    deform_sink sink = {pos};
    double t0 = cli_now();
    cd_status st = cd_evaluate_streamed(ctx, cage, pts, n, 1, deformed, 3 * (size_t)cd_cage_vertex_count(cage), 1,
                                        copy_block, &sink);
    if (st != CD_OK) return st;
    double t1 = cli_now();
    int64_t outside = 0;
    st = cd_cage_winding(ctx, cage, pts, n, NULL, &outside);
    if (st != CD_OK) return st;
    if (outside > 0)
        fprintf(stderr,
                "%s: warning: %lld of %d vertices of %s lie outside the cage; their coordinates are "
                "still defined (they follow the cage more loosely)\n",
                cli_program, (long long)outside, n, model_path);
    cli_note(o, "streamed bind and interpolation: %.3f s (%.1f M vertex-triangle pairs/s), tiles of %lld points\n",
             t1 - t0, (double)n * cd_cage_triangle_count(cage) / (t1 - t0) / 1e6,
             (long long)cd_stream_tile_points(ctx, n, cd_cage_vertex_count(cage)));
    return CD_OK;
}
