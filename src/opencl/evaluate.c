/* OpenCL interpolation: one frame (double or float out) and batches of frames. */
#include "bind/binding.h"
#include "opencl/runtime.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The binding's weights as a device buffer (zero-copy on CPU devices). */
static cl_mem weights_buffer(const struct cd_cl_state *cl, const cd_binding *b, cl_int *err)
{
    return clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_USE_HOST_PTR,
                          (size_t)cd_binding_bytes(b->point_count, b->cage_vertex_count, b->precision),
                          b->weights, err);
}

/* One work-item per tile.  On CPU devices, work-groups of 64: many small
 * groups cost PoCL more than the streaming itself (the kernels return early
 * for the padding). */
static cl_int enqueue_tiles(const struct cd_cl_state *cl, cl_kernel k, int64_t tiles)
{
    size_t group = cl->is_cpu ? 64 : 0;
    size_t gsize = group ? ((size_t)tiles + group - 1) / group * group : (size_t)tiles;
    return clEnqueueNDRangeKernel(cl->queue, k, 1, NULL, &gsize, group ? &group : NULL, 0, NULL, NULL);
}

cd_status cd_evaluate_opencl(cd_context *ctx, const cd_binding *b, const double *deformed,
                             double *out_d, float *out_f)
{
    const int dbl = b->precision == CD_PRECISION_DOUBLE;
    const size_t rs = dbl ? sizeof(double) : sizeof(float);
    cl_program prog;
    cd_status status = cd_cl_program(ctx, dbl, &prog);
    if (status != CD_OK) return status;
    struct cd_cl_state *cl = ctx->cl;
    cl_int err;
    cl_kernel k = NULL;
    cl_mem mw = NULL, mdisp = NULL, mout = NULL, mrest = NULL;
    const int32_t m = b->cage_vertex_count;
    const size_t count = 3 * (size_t)b->point_count;
    /* The kernel writes the displacements straight into the caller's array
     * (zero-copy on CPU devices; a float delta fits in the first half of a
     * double array); only a double binding with float output needs a temporary. */
    void *delta = (dbl && !out_d) ? cd_malloc_array(count, sizeof(double)) : (out_d ? (void *)out_d : (void *)out_f);
    void *disp = cd_malloc_array((size_t)m * 3, rs);
    if (!disp || !delta) { status = cd_fail(ctx, CD_ERR_MEMORY, "out of memory"); goto done; }
    for (int32_t i = 0; i < 3 * m; i++) {
        double d = deformed[i] - b->rest_cage[i];
        if (dbl) ((double *)disp)[i] = d;
        else ((float *)disp)[i] = (float)d;
    }
    /* double output on a device with doubles: the kernel adds the rest points */
    const int absolute = out_d && (dbl || cl->has_fp64);
    k = clCreateKernel(prog, absolute ? "mvc_interpolate_absolute" : "mvc_interpolate", &err);
    CD_CL_CHECK(ctx, err, "clCreateKernel(mvc_interpolate)");
    mw = weights_buffer(cl, b, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(weights)");
    mdisp = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (size_t)m * 3 * rs, disp, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(displacement)");
    const size_t out_bytes = count * (absolute ? sizeof(double) : rs);
    mout = clCreateBuffer(cl->context, CL_MEM_WRITE_ONLY | CL_MEM_USE_HOST_PTR, out_bytes, delta, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(output)");
    if (absolute) {
        mrest = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_USE_HOST_PTR, count * sizeof(double),
                               b->rest_points, &err);
        CD_CL_CHECK(ctx, err, "clCreateBuffer(rest points)");
    }
    cl_int a_m = m, a_n = (cl_int)b->point_count, arg = 0;
    CD_CL_CHECK(ctx, clSetKernelArg(k, arg++, sizeof mw, &mw), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(k, arg++, sizeof a_m, &a_m), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(k, arg++, sizeof mdisp, &mdisp), "clSetKernelArg");
    if (absolute) CD_CL_CHECK(ctx, clSetKernelArg(k, arg++, sizeof mrest, &mrest), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(k, arg++, sizeof mout, &mout), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(k, arg++, sizeof a_n, &a_n), "clSetKernelArg");
    CD_CL_CHECK(ctx, enqueue_tiles(cl, k, b->tile_count), "clEnqueueNDRangeKernel(mvc_interpolate)");
    void *mapped = clEnqueueMapBuffer(cl->queue, mout, CL_TRUE, CL_MAP_READ, 0, out_bytes, 0, NULL, NULL, &err);
    CD_CL_CHECK(ctx, err, "clEnqueueMapBuffer(output)");
    if (mapped != delta) memcpy(delta, mapped, out_bytes);
    CD_CL_CHECK(ctx, clEnqueueUnmapMemObject(cl->queue, mout, mapped, 0, NULL, NULL), "clEnqueueUnmapMemObject(output)");
    CD_CL_CHECK(ctx, clFinish(cl->queue), "clFinish");
    /* V + delta in double: the rounding is relative to the displacement */
    const double *rest = b->rest_points;
    if (absolute)
        ; /* done on the device */
    else if (dbl && out_d)
        for (size_t i = 0; i < count; i++) out_d[i] += rest[i];
    else if (dbl)
        for (size_t i = 0; i < count; i++) out_f[i] = (float)(rest[i] + ((const double *)delta)[i]);
    else if (out_d) /* widen in place, from the end: double i overwrites floats 2i and 2i+1, already used */
        for (size_t i = count; i-- > 0;) out_d[i] = rest[i] + (double)((const float *)out_d)[i];
    else
        for (size_t i = 0; i < count; i++) out_f[i] = (float)(rest[i] + (double)out_f[i]);
done:
    if (k) clReleaseKernel(k);
    if (mw) clReleaseMemObject(mw);
    if (mdisp) clReleaseMemObject(mdisp);
    if (mout) clReleaseMemObject(mout);
    if (mrest) clReleaseMemObject(mrest);
    free(disp);
    if (delta != (void *)out_d && delta != (void *)out_f) free(delta);
    return status;
}

#define CD_BATCH 8 /* kernels/interpolate.cl */

cd_status cd_evaluate_batch_opencl(cd_context *ctx, const cd_binding *b, int32_t frames, const double *cages,
                                   float *out)
{
    const int dbl = b->precision == CD_PRECISION_DOUBLE;
    const size_t rs = dbl ? sizeof(double) : sizeof(float);
    cl_program prog;
    cd_status status = cd_cl_program(ctx, dbl, &prog);
    if (status != CD_OK) return status;
    struct cd_cl_state *cl = ctx->cl;
    cl_int err;
    cl_kernel k = NULL;
    cl_mem mw = NULL, mrest = NULL, mdisp = NULL, mout = NULL;
    const int32_t m = b->cage_vertex_count;
    const int64_t n = b->point_count;
    const int32_t groups = (frames + CD_BATCH - 1) / CD_BATCH;
    static const double origin[3] = {0, 0, 0};
    void *rest = cd_cl_pack_points(b->rest_points, n, b->tile_count, dbl, origin);
    void *disp = cd_calloc_array((size_t)groups * (size_t)m * 3 * CD_BATCH, rs);
    void *dout = dbl ? cd_malloc_array((size_t)frames * (size_t)n * 3, rs) : NULL;
    if (!rest || !disp || (dbl && !dout)) { status = cd_fail(ctx, CD_ERR_MEMORY, "out of memory"); goto done; }
    for (int32_t f = 0; f < frames; f++)
        for (int32_t v = 0; v < m; v++)
            for (int j = 0; j < 3; j++) {
                double d = cages[((size_t)f * (size_t)m + (size_t)v) * 3 + (size_t)j] - b->rest_cage[3 * v + j];
                size_t at = (((size_t)(f / CD_BATCH) * (size_t)m + (size_t)v) * CD_BATCH + (size_t)(f % CD_BATCH)) * 3 + (size_t)j;
                if (dbl) ((double *)disp)[at] = d;
                else ((float *)disp)[at] = (float)d;
            }
    k = clCreateKernel(prog, "mvc_interpolate_batch", &err);
    CD_CL_CHECK(ctx, err, "clCreateKernel(mvc_interpolate_batch)");
    mw = weights_buffer(cl, b, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(weights)");
    mrest = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (size_t)b->tile_count * 3 * CD_TILE * rs, rest, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(rest points)");
    mdisp = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (size_t)groups * (size_t)m * 3 * CD_BATCH * rs, disp, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(displacement)");
    const size_t out_bytes = (size_t)frames * (size_t)n * 3 * rs;
    mout = clCreateBuffer(cl->context, CL_MEM_WRITE_ONLY | CL_MEM_USE_HOST_PTR, out_bytes, dbl ? dout : (void *)out, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(output)");
    cl_int a_m = m, a_n = (cl_int)n;
    CD_CL_CHECK(ctx, clSetKernelArg(k, 0, sizeof mw, &mw), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(k, 1, sizeof a_m, &a_m), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(k, 2, sizeof mrest, &mrest), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(k, 3, sizeof mdisp, &mdisp), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(k, 4, sizeof mout, &mout), "clSetKernelArg");
    CD_CL_CHECK(ctx, clSetKernelArg(k, 5, sizeof a_n, &a_n), "clSetKernelArg");
    for (cl_int g = 0; g < groups; g++) {
        cl_int count = frames - g * CD_BATCH < CD_BATCH ? frames - g * CD_BATCH : CD_BATCH;
        CD_CL_CHECK(ctx, clSetKernelArg(k, 6, sizeof g, &g), "clSetKernelArg");
        CD_CL_CHECK(ctx, clSetKernelArg(k, 7, sizeof count, &count), "clSetKernelArg");
        CD_CL_CHECK(ctx, enqueue_tiles(cl, k, b->tile_count), "clEnqueueNDRangeKernel(mvc_interpolate_batch)");
    }
    void *mapped = clEnqueueMapBuffer(cl->queue, mout, CL_TRUE, CL_MAP_READ, 0, out_bytes, 0, NULL, NULL, &err);
    CD_CL_CHECK(ctx, err, "clEnqueueMapBuffer(output)");
    void *host = dbl ? dout : (void *)out;
    if (mapped != host) memcpy(host, mapped, out_bytes);
    CD_CL_CHECK(ctx, clEnqueueUnmapMemObject(cl->queue, mout, mapped, 0, NULL, NULL), "clEnqueueUnmapMemObject(output)");
    CD_CL_CHECK(ctx, clFinish(cl->queue), "clFinish");
    if (dbl)
        for (size_t i = 0; i < (size_t)frames * (size_t)n * 3; i++) out[i] = (float)((double *)dout)[i];
done:
    if (k) clReleaseKernel(k);
    if (mw) clReleaseMemObject(mw);
    if (mrest) clReleaseMemObject(mrest);
    if (mdisp) clReleaseMemObject(mdisp);
    if (mout) clReleaseMemObject(mout);
    free(rest);
    free(disp);
    free(dout);
    return status;
}
