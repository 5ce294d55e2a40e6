/* The OpenCL bind: the MVC kernel over tiles of points, then the careful host
 * path for the pairs the kernel hands back (hard pairs). */
#include "bind/binding.h"
#include "opencl/runtime.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Sine of the elevation over a triangle's plane below which the kernel
 * hands the pair to the double/quad host path (its error grows as
 * eps / elevation). */
#define CD_HARD_ELEVATION_FLOAT 0.02
#define CD_HARD_ELEVATION_DOUBLE 1e-4

typedef struct { int32_t point, tri; } hard_pair;

static void add_weight(cd_binding *b, int64_t point, int32_t v, double w)
{
    size_t k = cd_weight_index(point, v, b->cage_vertex_count);
    if (b->precision == CD_PRECISION_DOUBLE) ((double *)b->weights)[k] += w;
    else ((float *)b->weights)[k] += (float)w;
}

static void set_row(cd_binding *b, int64_t point, const double *row)
{
    for (int32_t v = 0; v < b->cage_vertex_count; v++) {
        size_t k = cd_weight_index(point, v, b->cage_vertex_count);
        if (b->precision == CD_PRECISION_DOUBLE) ((double *)b->weights)[k] = row[v];
        else ((float *)b->weights)[k] = (float)row[v];
    }
}

cd_status cd_bind_opencl(cd_context *ctx, const cd_cage_geometry *g, cd_binding *b)
{
    const int dbl = b->precision == CD_PRECISION_DOUBLE;
    const size_t rs = dbl ? sizeof(double) : sizeof(float);
    cl_program prog;
    cd_status status = cd_cl_program(ctx, dbl, &prog);
    if (status != CD_OK) return status;
    struct cd_cl_state *cl = ctx->cl;
    cl_int err;
    cl_kernel kbind = NULL, knorm = NULL;
    cl_mem mpts = NULL, mtris = NULL, mverts = NULL, mw = NULL, mcount = NULL, mhard = NULL, mflags = NULL;
    void *pts = NULL, *tris = NULL;
    int32_t *flags = NULL, *tri_vertices = NULL;
    hard_pair *hard = NULL, *all_hard = NULL;
    double *row = NULL;
    char *near_mark = NULL;
    size_t all_count = 0, all_cap = 0;
    const int64_t tiles = b->tile_count, npad = tiles * CD_TILE;
    const int32_t m = g->vertex_count, nt = g->triangle_count;

    pts = cd_cl_pack_points(b->rest_points, b->point_count, tiles, dbl, g->center);
    tris = cd_cl_pack_triangles(g, dbl, dbl ? CD_HARD_ELEVATION_DOUBLE : CD_HARD_ELEVATION_FLOAT);
    flags = cd_calloc_array((size_t)npad, sizeof *flags);
    tri_vertices = cd_malloc_array((size_t)nt * 3, sizeof *tri_vertices);
    row = cd_malloc_array((size_t)m, sizeof *row);
    /* work in chunks of about 2^25 pairs: progress, cancellation, bounded lists */
    int64_t chunk = ((int64_t)1 << 25) / ((int64_t)CD_TILE * nt) + 1;
    if (chunk < 64) chunk = 64;
    if (chunk > tiles) chunk = tiles;
    const int hard_capacity = (int)(chunk * CD_TILE * (nt / 8 + 16) < (1 << 22) ? chunk * CD_TILE * (nt / 8 + 16) : (1 << 22));
    hard = cd_malloc_array((size_t)hard_capacity, sizeof *hard);
    if (!pts || !tris || !flags || !tri_vertices || !row || !hard) {
        status = cd_fail(ctx, CD_ERR_MEMORY, "out of memory preparing the bind");
        goto done;
    }
    for (int32_t t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++) tri_vertices[3 * t + k] = g->tris[t].v[k];

    kbind = clCreateKernel(prog, "mvc_bind", &err);
    CD_CL_CHECK(ctx, err, "clCreateKernel(mvc_bind)");
    knorm = clCreateKernel(prog, "mvc_normalize", &err);
    CD_CL_CHECK(ctx, err, "clCreateKernel(mvc_normalize)");
    mpts = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (size_t)tiles * 3 * CD_TILE * rs, pts, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(points)");
    mtris = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (size_t)nt * CD_TRI_STRIDE * rs, tris, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(triangles)");
    mverts = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (size_t)nt * 3 * sizeof(cl_int), tri_vertices, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(triangle vertices)");
    const size_t wbytes = (size_t)cd_binding_bytes(b->point_count, m, b->precision);
    mw = clCreateBuffer(cl->context, CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR, wbytes, b->weights, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(weights)");
    cl_int zero = 0;
    mcount = clCreateBuffer(cl->context, CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, sizeof(cl_int), &zero, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(hard count)");
    mhard = clCreateBuffer(cl->context, CL_MEM_READ_WRITE, (size_t)hard_capacity * sizeof(cl_int2), NULL, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(hard pairs)");
    mflags = clCreateBuffer(cl->context, CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, (size_t)npad * sizeof(cl_int), flags, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(flags)");

    cl_int a_nt = nt, a_m = m, a_cap = hard_capacity;
    CD_CL_CHECK(ctx, clSetKernelArg(kbind, 0, sizeof mpts, &mpts), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(kbind, 1, sizeof mtris, &mtris), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(kbind, 2, sizeof mverts, &mverts), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(kbind, 3, sizeof a_nt, &a_nt), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(kbind, 4, sizeof a_m, &a_m), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(kbind, 5, sizeof mw, &mw), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(kbind, 7, sizeof mcount, &mcount), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(kbind, 8, sizeof mhard, &mhard), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(kbind, 9, sizeof a_cap, &a_cap), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(kbind, 10, sizeof mflags, &mflags), "clSetKernelArg");

    for (int64_t first = 0; first < tiles; first += chunk) {
        size_t count = (size_t)(first + chunk <= tiles ? chunk : tiles - first);
        cl_int offset = (cl_int)first;
        CD_CL_CHECK(ctx, clSetKernelArg(kbind, 6, sizeof offset, &offset), "clSetKernelArg");
        CD_CL_CHECK(ctx, clEnqueueWriteBuffer(cl->queue, mcount, CL_TRUE, 0, sizeof zero, &zero, 0, NULL, NULL), "clEnqueueWriteBuffer(hard count)");
        CD_CL_CHECK(ctx, clEnqueueNDRangeKernel(cl->queue, kbind, 1, NULL, &count, cd_cl_group_size(cl), 0, NULL, NULL), "clEnqueueNDRangeKernel(mvc_bind)");
        cl_int found = 0;
        CD_CL_CHECK(ctx, clEnqueueReadBuffer(cl->queue, mcount, CL_TRUE, 0, sizeof found, &found, 0, NULL, NULL), "clEnqueueReadBuffer(hard count)");
        if (found > hard_capacity) found = hard_capacity;
        if (found > 0) {
            CD_CL_CHECK(ctx, clEnqueueReadBuffer(cl->queue, mhard, CL_TRUE, 0, (size_t)found * sizeof(cl_int2), hard, 0, NULL, NULL), "clEnqueueReadBuffer(hard pairs)");
            if (all_count + (size_t)found > all_cap) {
                size_t cap = (all_cap + (size_t)found) * 2;
                hard_pair *grown = realloc(all_hard, cap * sizeof *grown);
                if (!grown) { status = cd_fail(ctx, CD_ERR_MEMORY, "out of memory for the careful pairs"); goto done; }
                all_hard = grown;
                all_cap = cap;
            }
            memcpy(all_hard + all_count, hard, (size_t)found * sizeof *hard);
            all_count += (size_t)found;
        }
        if (cd_report_progress(ctx, "bind", (double)(first + (int64_t)count) / (double)tiles)) {
            status = cd_fail(ctx, CD_ERR_CANCELLED, "bind cancelled");
            goto done;
        }
    }
    /* Careful path on the host: hard pairs in double/quad; points on the
     * cage (or whose list overflowed) recomputed whole, already normalised. */
    CD_CL_CHECK(ctx, clEnqueueReadBuffer(cl->queue, mflags, CL_TRUE, 0, (size_t)npad * sizeof(cl_int), flags, 0, NULL, NULL), "clEnqueueReadBuffer(flags)");
    void *mapped = clEnqueueMapBuffer(cl->queue, mw, CL_TRUE, CL_MAP_READ | CL_MAP_WRITE, 0, wbytes, 0, NULL, NULL, &err);
    CD_CL_CHECK(ctx, err, "clEnqueueMapBuffer(weights)");
    if (mapped != b->weights) memcpy(b->weights, mapped, wbytes);
    /* points near the surface: hard pairs include every pair closer than
     * the elevation threshold, so checking them finds all such points */
    near_mark = cd_calloc_array((size_t)npad, 1);
    if (!near_mark) { status = cd_fail(ctx, CD_ERR_MEMORY, "out of memory"); goto done; }
    for (size_t i = 0; i < all_count; i++) {
        int32_t p = all_hard[i].point;
        if (p < b->point_count && !near_mark[p] && cd_pair_near(g, all_hard[i].tri, b->rest_points + 3 * (size_t)p))
            near_mark[p] = 1;
    }
    for (size_t i = 0; i < all_count; i++) {
        int32_t p = all_hard[i].point;
        if (p >= b->point_count || flags[p]) continue;
        double w[3];
        if (cd_mvc_pair(g, all_hard[i].tri, b->rest_points + 3 * (size_t)p, w) == CD_PAIR_ON_SURFACE) {
            flags[p] = 1;
            continue;
        }
        for (int k = 0; k < 3; k++) add_weight(b, p, g->tris[all_hard[i].tri].v[k], w[k]);
    }
    for (int64_t p = 0; p < b->point_count; p++)
        if (flags[p]) {
            int near = 0;
            cd_mvc_point(g, b->rest_points + 3 * p, row, &near);
            set_row(b, p, row);
            flags[p] = 2;
            near_mark[p] |= (char)near;
        }
    for (int64_t p = 0; p < b->point_count; p++) b->near_surface_count += near_mark[p];
    if (mapped != b->weights) memcpy(mapped, b->weights, wbytes);
    CD_CL_CHECK(ctx, clEnqueueUnmapMemObject(cl->queue, mw, mapped, 0, NULL, NULL), "clEnqueueUnmapMemObject(weights)");
    CD_CL_CHECK(ctx, clEnqueueWriteBuffer(cl->queue, mflags, CL_TRUE, 0, (size_t)npad * sizeof(cl_int), flags, 0, NULL, NULL), "clEnqueueWriteBuffer(flags)");
    CD_CL_CHECK(ctx, clSetKernelArg(knorm, 0, sizeof mw, &mw), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(knorm, 1, sizeof a_m, &a_m), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(knorm, 2, sizeof mflags, &mflags), "clSetKernelArg");
    size_t gsize = (size_t)tiles;
    CD_CL_CHECK(ctx, clEnqueueNDRangeKernel(cl->queue, knorm, 1, NULL, &gsize, cd_cl_group_size(cl), 0, NULL, NULL), "clEnqueueNDRangeKernel(mvc_normalize)");
    CD_CL_CHECK(ctx, clEnqueueReadBuffer(cl->queue, mflags, CL_TRUE, 0, (size_t)npad * sizeof(cl_int), flags, 0, NULL, NULL), "clEnqueueReadBuffer(flags)");
    mapped = clEnqueueMapBuffer(cl->queue, mw, CL_TRUE, CL_MAP_READ, 0, wbytes, 0, NULL, NULL, &err);
    CD_CL_CHECK(ctx, err, "clEnqueueMapBuffer(weights)");
    if (mapped != b->weights) memcpy(b->weights, mapped, wbytes);
    CD_CL_CHECK(ctx, clEnqueueUnmapMemObject(cl->queue, mw, mapped, 0, NULL, NULL), "clEnqueueUnmapMemObject(weights)");
    CD_CL_CHECK(ctx, clFinish(cl->queue), "clFinish");
    /* ill-conditioned normalisations (well outside the cage): the reference */
    int64_t recomputed = 0;
    for (int64_t p = 0; p < b->point_count; p++)
        if (flags[p] == 4) {
            cd_mvc_point(g, b->rest_points + 3 * p, row, NULL);
            set_row(b, p, row);
            recomputed++;
        }
    if (recomputed)
        cd_log(ctx, CD_LOG_INFO, "bind: %lld points outside the cage recomputed in double", (long long)recomputed);
    /* zero the padding lanes so saved files are deterministic */
    for (int64_t p = b->point_count; p < npad; p++)
        for (int32_t v = 0; v < m; v++) {
            size_t k = cd_weight_index(p, v, m);
            if (dbl) ((double *)b->weights)[k] = 0;
            else ((float *)b->weights)[k] = 0;
        }
    cd_log(ctx, CD_LOG_INFO, "bind: %zu of %lld pairs took the careful path", all_count,
           (long long)b->point_count * nt);
done:
    if (kbind) clReleaseKernel(kbind);
    if (knorm) clReleaseKernel(knorm);
    cl_mem mems[] = {mpts, mtris, mverts, mw, mcount, mhard, mflags};
    for (size_t i = 0; i < sizeof mems / sizeof *mems; i++)
        if (mems[i]) clReleaseMemObject(mems[i]);
    if (status != CD_OK && cl) clFinish(cl->queue);
    free(pts);
    free(tris);
    free(flags);
    free(tri_vertices);
    free(hard);
    free(all_hard);
    free(row);
    free(near_mark);
    return status;
}
