/* Winding numbers of points with respect to the cage, on the OpenCL device. */
#include "bind/binding.h"
#include "opencl/runtime.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

cd_status cd_winding_opencl(cd_context *ctx, const cd_cage_geometry *g, const double *points, int64_t n,
                            double *winding)
{
    cl_program prog;
    cd_status status = cd_cl_program(ctx, 0, &prog);
    if (status != CD_OK) return status;
    struct cd_cl_state *cl = ctx->cl;
    cl_int err;
    cl_kernel k = NULL;
    cl_mem mpts = NULL, mtris = NULL, mout = NULL;
    int64_t tiles = (n + CD_TILE - 1) / CD_TILE;
    float *pts = cd_cl_pack_points(cd_context_pool(ctx), points, n, tiles, 0, g->center, g->kernel_scale, NULL);
    float *tris = cd_cl_pack_triangles(g, 0, 0);
    float *out = cd_malloc_array((size_t)tiles * CD_TILE, sizeof(float));
    if (!pts || !tris || !out) {
        status = cd_fail(ctx, CD_ERR_MEMORY,
                         "out of memory allocating the packed points and triangles of the winding numbers");
        goto done;
    }
    k = clCreateKernel(prog, "cage_winding", &err);
    CD_CL_CHECK(ctx, err, "clCreateKernel(cage_winding)");
    mpts = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                          (size_t)tiles * 3 * CD_TILE * sizeof(float), pts, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(points)");
    mtris = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                           (size_t)g->triangle_count * CD_TRI_STRIDE * sizeof(float), tris, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(triangles)");
    mout = clCreateBuffer(cl->context, CL_MEM_WRITE_ONLY, (size_t)tiles * CD_TILE * sizeof(float), NULL, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(winding)");
    cl_int a_nt = g->triangle_count;
    CD_CL_SET_ARGS(ctx, k, "cage_winding", 0, CD_ARG(mpts), CD_ARG(mtris), CD_ARG(a_nt), CD_ARG(mout));
    size_t gsize = (size_t)tiles;
    CD_CL_CHECK(ctx, clEnqueueNDRangeKernel(cl->queue, k, 1, NULL, &gsize, cd_cl_group_size(cl), 0, NULL, NULL),
                "clEnqueueNDRangeKernel(cage_winding)");
    CD_CL_CHECK(
        ctx,
        clEnqueueReadBuffer(cl->queue, mout, CL_TRUE, 0, (size_t)tiles * CD_TILE * sizeof(float), out, 0, NULL, NULL),
        "clEnqueueReadBuffer(winding)");
    for (int64_t i = 0; i < n; i++) winding[i] = out[i];
done:
    if (k) clReleaseKernel(k);
    if (mpts) clReleaseMemObject(mpts);
    if (mtris) clReleaseMemObject(mtris);
    if (mout) clReleaseMemObject(mout);
    free(pts);
    free(tris);
    free(out);
    return status;
}
