/* OpenCL interpolation: one frame (double or float out) and batches of frames.
 * Kernels and device buffers are made once per binding and context (the
 * context's cache, runtime.h) so a call on a small binding costs a few
 * microseconds: one write of the displacements, one kernel, one map. */
#include "bind/binding.h"
#include "host/host.h"
#include "opencl/runtime.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* One work-item per tile.  On CPU devices, work-groups of 64: many small
 * groups cost PoCL more than the streaming itself (the kernels return early
 * for the padding). */
static cl_int enqueue_tiles(const struct cd_cl_state *cl, cl_kernel k, int64_t tiles)
{
    size_t group = cl->is_cpu ? 64 : 0;
    size_t gsize = group ? ((size_t)tiles + group - 1) / group * group : (size_t)tiles;
    return clEnqueueNDRangeKernel(cl->queue, k, 1, NULL, &gsize, group ? &group : NULL, 0, NULL, NULL);
}

/* Fills an empty cache slot for binding b: the weights (zero-copy on CPU
 * devices), the displacement buffer, the rest points for the absolute
 * kernel, the kernels. */
static cd_status fill_slot(cd_context *ctx, struct cd_cl_state *cl, cl_program prog, const cd_binding *b,
                           cd_cl_binding_cache *c)
{
    const int dbl = b->precision == CD_PRECISION_DOUBLE;
    const size_t rs = dbl ? sizeof(double) : sizeof(float);
    const size_t disp_bytes = (size_t)b->cage_vertex_count * 3 * rs;
    cd_status status = CD_OK;
    cl_int err;
    c->serial = b->serial;
    c->weights = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_USE_HOST_PTR,
                                (size_t)cd_binding_bytes(b->point_count, b->cage_vertex_count, b->precision),
                                b->weights, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(weights)");
    if (posix_memalign(&c->displacement_host, 128, disp_bytes) != 0) {
        c->displacement_host = NULL;
        status = cd_fail_alloc(ctx, "the displacements", disp_bytes, 1);
        goto done;
    }
    c->displacement = clCreateBuffer(cl->context, CL_MEM_READ_ONLY, disp_bytes, NULL, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(displacement)");
    c->interpolate = clCreateKernel(prog, "mvc_interpolate", &err);
    CD_CL_CHECK(ctx, err, "clCreateKernel(mvc_interpolate)");
    c->batch = clCreateKernel(prog, "mvc_interpolate_batch", &err);
    CD_CL_CHECK(ctx, err, "clCreateKernel(mvc_interpolate_batch)");
    if (dbl || cl->has_fp64) {
        c->absolute = clCreateKernel(prog, "mvc_interpolate_absolute", &err);
        CD_CL_CHECK(ctx, err, "clCreateKernel(mvc_interpolate_absolute)");
        c->rest = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_USE_HOST_PTR,
                                 3 * (size_t)b->point_count * sizeof(double), b->rest_points, &err);
        CD_CL_CHECK(ctx, err, "clCreateBuffer(rest points)");
    }
done:
    if (status != CD_OK) cd_cl_cache_clear(c);
    return status;
}

/* The context's cache slot for binding b, filled on first use (the least
 * recently used slot is recycled). */
static cd_status cache_slot(cd_context *ctx, struct cd_cl_state *cl, cl_program prog, const cd_binding *b,
                            cd_cl_binding_cache **out)
{
    cd_cl_binding_cache *c = NULL;
    for (int i = 0; i < CD_CL_CACHE_SLOTS && !c; i++)
        if (cl->cache[i].serial == b->serial) c = &cl->cache[i];
    if (!c) {
        c = &cl->cache[0];
        for (int i = 1; i < CD_CL_CACHE_SLOTS; i++)
            if (cl->cache[i].last_use < c->last_use) c = &cl->cache[i];
        if (c->serial) {
            clFinish(cl->queue); /* its buffers may still be in use by queued commands */
            cd_cl_cache_clear(c);
        }
        cd_status st = fill_slot(ctx, cl, prog, b, c);
        if (st != CD_OK) return st;
    }
    c->last_use = ++cl->clock;
    *out = c;
    return CD_OK;
}

/* The slot's output buffer over the caller's array (kept while the caller
 * passes the same array). */
static cd_status output_buffer(cd_context *ctx, struct cd_cl_state *cl, cd_cl_binding_cache *c, void *host,
                               size_t bytes)
{
    if (c->out && c->out_host == host && c->out_bytes == bytes) return CD_OK;
    if (c->out) clReleaseMemObject(c->out);
    cl_int err;
    c->out = clCreateBuffer(cl->context, CL_MEM_WRITE_ONLY | CL_MEM_USE_HOST_PTR, bytes, host, &err);
    c->out_host = err == CL_SUCCESS ? host : NULL;
    c->out_bytes = err == CL_SUCCESS ? bytes : 0;
    if (err != CL_SUCCESS) {
        c->out = NULL;
        return cd_cl_fail(ctx, "clCreateBuffer(output)", err);
    }
    return CD_OK;
}

/* V = rest + delta in double on the host (the rounding is relative to the
 * displacement), for the outputs the device did not finish. */
static void add_rest(const cd_binding *b, int dbl, const void *delta, double *out_d, float *out_f)
{
    const size_t count = 3 * (size_t)b->point_count;
    const double *rest = b->rest_points;
    if (dbl && out_d)
        for (size_t i = 0; i < count; i++) out_d[i] += rest[i];
    else if (dbl)
        for (size_t i = 0; i < count; i++) out_f[i] = (float)(rest[i] + ((const double *)delta)[i]);
    else if (out_d) /* widen in place, from the end: double i overwrites floats 2i and 2i+1, already used */
        for (size_t i = count; i-- > 0;) out_d[i] = rest[i] + (double)((const float *)out_d)[i];
    else
        for (size_t i = 0; i < count; i++) out_f[i] = (float)(rest[i] + (double)out_f[i]);
}

/* Below this many weights a CPU device's kernel launch (15-40 us through
 * PoCL's scheduler) costs more than the arithmetic: the calling thread
 * interpolates instead (about 8 us at most). */
#define CD_HOST_INTERPOLATION_WEIGHTS 32768

/* The kernel's arithmetic on the host, in the same order and with the same
 * fused multiply-adds (the same results): W (P* - P) per point, then the
 * rest points in double. */
static void host_interpolate(const cd_binding *b, const double *deformed, double *out_d, float *out_f)
{
    const int32_t m = b->cage_vertex_count;
    const int dbl = b->precision == CD_PRECISION_DOUBLE;
    for (int64_t p = 0; p < b->point_count; p++) {
        double sd[3] = {0, 0, 0};
        float sf[3] = {0, 0, 0};
        for (int32_t v = 0; v < m; v++) {
            const size_t k = cd_weight_index(p, v, m);
            for (int j = 0; j < 3; j++) {
                const double d = deformed[3 * v + j] - b->rest_cage[3 * v + j];
                if (dbl) sd[j] = fma(((const double *)b->weights)[k], d, sd[j]);
                else sf[j] = fmaf(((const float *)b->weights)[k], (float)d, sf[j]);
            }
        }
        for (int j = 0; j < 3; j++) {
            const double v = b->rest_points[3 * p + j] + (dbl ? sd[j] : (double)sf[j]);
            if (out_d) out_d[3 * p + j] = v;
            else out_f[3 * p + j] = (float)v;
        }
    }
}

cd_status cd_evaluate_opencl(cd_context *ctx, const cd_binding *b, const double *deformed, double *out_d, float *out_f)
{
    const int dbl = b->precision == CD_PRECISION_DOUBLE;
    const size_t rs = dbl ? sizeof(double) : sizeof(float);
    struct cd_cl_state *cl;
    cd_status status = cd_cl_ensure(ctx, &cl);
    if (status != CD_OK) return status;
    /* a CPU device on host memory: the host streams the weights itself, at
     * the read bandwidth and without a kernel launch (src/host/interpolate.c) */
    if (cl->host_kernels && !dbl) {
        if (cd_host_interpolate(cd_context_pool(ctx), b, deformed, out_d, out_f) != 0)
            return cd_fail_alloc(ctx, "the displacements", 3 * (size_t)b->cage_vertex_count, sizeof(float));
        return CD_OK;
    }
    if (cl->host_kernels && (double)b->point_count * b->cage_vertex_count <= CD_HOST_INTERPOLATION_WEIGHTS) {
        host_interpolate(b, deformed, out_d, out_f);
        return CD_OK;
    }
    cl_program prog;
    status = cd_cl_program(ctx, dbl, &prog);
    if (status != CD_OK) return status;
    cd_cl_binding_cache *c;
    status = cache_slot(ctx, cl, prog, b, &c);
    if (status != CD_OK) return status;
    cl_int err;
    const int32_t m = b->cage_vertex_count;
    const size_t count = 3 * (size_t)b->point_count;
    /* The kernel writes the displacements straight into the caller's array
     * (zero-copy on CPU devices; a float delta fits in the first half of a
     * double array); only a double binding with float output needs a temporary. */
    void *delta = (dbl && !out_d) ? cd_malloc_array(count, sizeof(double)) : (out_d ? (void *)out_d : (void *)out_f);
    if (!delta) return cd_fail_alloc(ctx, "the float displacements of a double binding", count, sizeof(double));
    for (int32_t i = 0; i < 3 * m; i++) {
        double d = deformed[i] - b->rest_cage[i];
        if (dbl) ((double *)c->displacement_host)[i] = d;
        else ((float *)c->displacement_host)[i] = (float)d;
    }
    /* double output on a device with doubles: the kernel adds the rest points */
    const int absolute = out_d && c->absolute;
    cl_kernel k = absolute ? c->absolute : c->interpolate;
    const size_t out_bytes = count * (absolute ? sizeof(double) : rs);
    status = output_buffer(ctx, cl, c, delta, out_bytes);
    if (status != CD_OK) goto done;
    /* not blocking: the host copy stays untouched until the map below returns */
    CD_CL_CHECK(ctx,
                clEnqueueWriteBuffer(cl->queue, c->displacement, CL_FALSE, 0, (size_t)m * 3 * rs, c->displacement_host,
                                     0, NULL, NULL),
                "clEnqueueWriteBuffer(displacement)");
    cl_int a_m = m, a_n = (cl_int)b->point_count;
    if (absolute)
        CD_CL_SET_ARGS(ctx, k, "mvc_interpolate_absolute", 0, CD_ARG(c->weights), CD_ARG(a_m), CD_ARG(c->displacement),
                       CD_ARG(c->rest), CD_ARG(c->out), CD_ARG(a_n));
    else
        CD_CL_SET_ARGS(ctx, k, "mvc_interpolate", 0, CD_ARG(c->weights), CD_ARG(a_m), CD_ARG(c->displacement),
                       CD_ARG(c->out), CD_ARG(a_n));
    CD_CL_CHECK(ctx, enqueue_tiles(cl, k, b->tile_count), "clEnqueueNDRangeKernel(mvc_interpolate)");
    /* the one wait of the call: the result is in the caller's array once mapped */
    void *mapped = clEnqueueMapBuffer(cl->queue, c->out, CL_TRUE, CL_MAP_READ, 0, out_bytes, 0, NULL, NULL, &err);
    CD_CL_CHECK(ctx, err, "clEnqueueMapBuffer(output)");
    if (mapped != delta) memcpy(delta, mapped, out_bytes);
    CD_CL_CHECK(ctx, clEnqueueUnmapMemObject(cl->queue, c->out, mapped, 0, NULL, NULL),
                "clEnqueueUnmapMemObject(output)");
    if (!absolute) add_rest(b, dbl, delta, out_d, out_f);
done:
    if (status != CD_OK) clFinish(cl->queue);
    if (delta != (void *)out_d && delta != (void *)out_f) {
        clFinish(cl->queue); /* the temporary's buffer is released with the slot's next output */
        if (c->out_host == delta) {
            clReleaseMemObject(c->out);
            c->out = NULL;
            c->out_host = NULL;
            c->out_bytes = 0;
        }
        free(delta);
    }
    return status;
}

#define CD_BATCH 8 /* kernels/interpolate.cl */

/* Displacements of the frames for the batch kernel: per group of CD_BATCH
 * frames, [vertex][frame][xyz] (unused frames zero). */
static void *batch_displacements(const cd_binding *b, int32_t frames, const double *cages, int dbl)
{
    const int32_t m = b->cage_vertex_count, groups = (frames + CD_BATCH - 1) / CD_BATCH;
    void *disp = cd_calloc_array((size_t)groups * (size_t)m * 3 * CD_BATCH, dbl ? sizeof(double) : sizeof(float));
    if (!disp) return NULL;
    for (int32_t f = 0; f < frames; f++)
        for (int32_t v = 0; v < m; v++)
            for (int j = 0; j < 3; j++) {
                double d = cages[((size_t)f * (size_t)m + (size_t)v) * 3 + (size_t)j] - b->rest_cage[3 * v + j];
                size_t at = (((size_t)(f / CD_BATCH) * (size_t)m + (size_t)v) * CD_BATCH + (size_t)(f % CD_BATCH)) * 3 +
                            (size_t)j;
                if (dbl) ((double *)disp)[at] = d;
                else ((float *)disp)[at] = (float)d;
            }
    return disp;
}

cd_status cd_evaluate_batch_opencl(cd_context *ctx, const cd_binding *b, int32_t frames, const double *cages,
                                   float *out)
{
    const int dbl = b->precision == CD_PRECISION_DOUBLE;
    const size_t rs = dbl ? sizeof(double) : sizeof(float);
    struct cd_cl_state *cl;
    cd_status status = cd_cl_ensure(ctx, &cl);
    if (status != CD_OK) return status;
    /* The device is this CPU and the weights are in its memory: the host
     * GEMM over the tiled weights (src/host/batch.c) beats PoCL's kernel
     * 2-3x and OpenBLAS sgemm on a row-major copy (bench_peers). */
    if (!dbl && cl->host_kernels) {
        if (cd_host_batch(cd_context_pool(ctx), b, frames, cages, out) != 0)
            return cd_fail(ctx, CD_ERR_MEMORY, "out of memory allocating the packed displacements of %d frames",
                           frames);
        cd_log(ctx, CD_LOG_INFO, "batched interpolation: %s", cd_host_batch_path());
        return CD_OK;
    }
    cl_program prog;
    status = cd_cl_program(ctx, dbl, &prog);
    if (status != CD_OK) return status;
    cd_cl_binding_cache *c;
    status = cache_slot(ctx, cl, prog, b, &c);
    if (status != CD_OK) return status;
    cl_int err;
    cl_mem mrest = NULL, mdisp = NULL, mout = NULL;
    const int32_t m = b->cage_vertex_count;
    const int64_t n = b->point_count;
    const int32_t groups = (frames + CD_BATCH - 1) / CD_BATCH;
    static const double origin[3] = {0, 0, 0};
    void *rest = cd_cl_pack_points(cd_context_pool(ctx), b->rest_points, n, b->tile_count, dbl, origin, 1.0, NULL);
    void *disp = batch_displacements(b, frames, cages, dbl);
    void *dout = dbl ? cd_malloc_array((size_t)frames * (size_t)n * 3, rs) : NULL;
    if (!rest || !disp || (dbl && !dout)) {
        status = cd_fail(ctx, CD_ERR_MEMORY,
                         "out of memory allocating the rest points, displacements and outputs of %d frames", frames);
        goto done;
    }
    mrest = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                           (size_t)b->tile_count * 3 * CD_TILE * rs, rest, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(rest points)");
    mdisp = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                           (size_t)groups * (size_t)m * 3 * CD_BATCH * rs, disp, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(displacement)");
    const size_t out_bytes = (size_t)frames * (size_t)n * 3 * rs;
    mout = clCreateBuffer(cl->context, CL_MEM_WRITE_ONLY | CL_MEM_USE_HOST_PTR, out_bytes, dbl ? dout : (void *)out,
                          &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(output)");
    cl_int a_m = m, a_n = (cl_int)n;
    CD_CL_SET_ARGS(ctx, c->batch, "mvc_interpolate_batch", 0, CD_ARG(c->weights), CD_ARG(a_m), CD_ARG(mrest),
                   CD_ARG(mdisp), CD_ARG(mout), CD_ARG(a_n));
    for (cl_int g = 0; g < groups; g++) {
        cl_int count = frames - g * CD_BATCH < CD_BATCH ? frames - g * CD_BATCH : CD_BATCH;
        CD_CL_SET_ARGS(ctx, c->batch, "mvc_interpolate_batch", 6, CD_ARG(g), CD_ARG(count));
        CD_CL_CHECK(ctx, enqueue_tiles(cl, c->batch, b->tile_count), "clEnqueueNDRangeKernel(mvc_interpolate_batch)");
    }
    void *mapped = clEnqueueMapBuffer(cl->queue, mout, CL_TRUE, CL_MAP_READ, 0, out_bytes, 0, NULL, NULL, &err);
    CD_CL_CHECK(ctx, err, "clEnqueueMapBuffer(output)");
    void *host = dbl ? dout : (void *)out;
    if (mapped != host) memcpy(host, mapped, out_bytes);
    CD_CL_CHECK(ctx, clEnqueueUnmapMemObject(cl->queue, mout, mapped, 0, NULL, NULL),
                "clEnqueueUnmapMemObject(output)");
    CD_CL_CHECK(ctx, clFinish(cl->queue), "clFinish");
    if (dbl)
        for (size_t i = 0; i < (size_t)frames * (size_t)n * 3; i++) out[i] = (float)((double *)dout)[i];
done:
    if (status != CD_OK) clFinish(cl->queue);
    if (mrest) clReleaseMemObject(mrest);
    if (mdisp) clReleaseMemObject(mdisp);
    if (mout) clReleaseMemObject(mout);
    free(rest);
    free(disp);
    free(dout);
    return status;
}
