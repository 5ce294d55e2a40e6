/* One-time set-up of the bind on a context, timed apart from the bind: the
 * device, the kernel build, and a first run of the bind on one tile, where
 * PoCL compiles each kernel for the device (on a cold cache that costs as
 * much as the build itself, and would otherwise land in the first bind). */
#include "bind/binding.h"
#include "opencl/runtime.h"
#include <string.h>

cd_status cd_bind_opencl_prepare(cd_context *ctx, const cd_cage_geometry *g, const cd_binding *b, cd_bind_timings *t)
{
    const int dbl = b->precision == CD_PRECISION_DOUBLE;
    const int had_device = ctx->cl != NULL;
    struct cd_cl_state *cl;
    cd_status st = cd_cl_ensure(ctx, &cl);
    if (st != CD_OK) return st;
    if (!had_device) t->device = cl->setup_seconds;
    if (cl->bind_warmed[dbl]) return CD_OK;
    const double started = cd_now();
    const double since = cd_wall_clock(); /* before the build, if this call builds */
    cl_program prog;
    st = cd_cl_program(ctx, dbl, &prog);
    if (st != CD_OK) return st;
    cd_binding *tile = NULL;
    st = cd_binding_alloc(ctx, CD_TILE, b->cage_vertex_count, b->cage_triangle_count, b->precision, &tile);
    if (st != CD_OK) return st;
    for (int64_t i = 0; i < CD_TILE; i++) {
        int64_t from = i < b->point_count ? i : b->point_count - 1;
        memcpy(tile->rest_points + 3 * i, b->rest_points + 3 * from, 3 * sizeof(double));
    }
    /* the caller's callbacks hear of the real bind only */
    const cd_context_options saved = ctx->options;
    ctx->options.log = NULL;
    ctx->options.progress = NULL;
    st = cd_bind_opencl(ctx, g, tile);
    ctx->options.log = saved.log;
    ctx->options.progress = saved.progress;
    cd_binding_destroy(tile);
    if (st != CD_OK) return st;
    cl->bind_warmed[dbl] = 1;
    t->kernels = cd_now() - started;
    t->kernel_cache = cd_cl_kernel_cache_state(cl, since);
    return CD_OK;
}
