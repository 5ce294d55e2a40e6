/* Context: options, last-error message, log and progress callbacks. */
#include "internal.h"
#include "host/host.h"
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

void cd_cl_release(struct cd_cl_state *cl); /* cl_runtime.c */

const char *cd_version(void)
{
#define CD_STR2(x) #x
#define CD_STR(x) CD_STR2(x)
    return CD_STR(CAGEDEFORM_VERSION_MAJOR) "." CD_STR(CAGEDEFORM_VERSION_MINOR) "." CD_STR(CAGEDEFORM_VERSION_PATCH);
}

const char *cd_status_name(cd_status status)
{
    switch (status) {
    case CD_OK: return "ok";
    case CD_ERR_ARGUMENT: return "invalid argument";
    case CD_ERR_INPUT: return "bad input";
    case CD_ERR_IO: return "i/o error";
    case CD_ERR_MEMORY: return "out of memory";
    case CD_ERR_DEVICE: return "OpenCL device error";
    case CD_ERR_SOLVER: return "solver error";
    case CD_ERR_CANCELLED: return "cancelled";
    case CD_ERR_INTERNAL: return "internal error";
    }
    return "unknown status";
}

void cd_context_options_init(cd_context_options *o)
{
    if (!o) return;
    memset(o, 0, sizeof *o);
    o->struct_size = sizeof *o;
    o->backend = CD_BACKEND_OPENCL;
    o->precision = CD_PRECISION_SINGLE;
    o->device_index = -1;
}

cd_status cd_context_create(const cd_context_options *options, cd_context **out, char *err, size_t err_size)
{
    if (err && err_size) err[0] = 0;
    if (!out) {
        if (err && err_size) snprintf(err, err_size, "cd_context_create: out is NULL");
        return CD_ERR_ARGUMENT;
    }
    *out = NULL;
    cd_context *ctx = calloc(1, sizeof *ctx);
    if (!ctx) {
        if (err && err_size) snprintf(err, err_size, "cd_context_create: out of memory allocating a context");
        return CD_ERR_MEMORY;
    }
    cd_context_options_init(&ctx->options);
    if (options) {
        if (cd_struct_size_check(NULL, err, err_size, "cd_context_create: options", options,
                                 CD_STRUCT_MIN(cd_context_options, memory_limit), sizeof *options) != CD_OK) {
            free(ctx);
            return CD_ERR_ARGUMENT;
        }
        cd_struct_read(&ctx->options, sizeof ctx->options, options);
    }
    if (ctx->options.backend != CD_BACKEND_OPENCL && ctx->options.backend != CD_BACKEND_REFERENCE) {
        if (err && err_size)
            snprintf(err, err_size, "cd_context_create: unknown backend %d", (int)ctx->options.backend);
        free(ctx);
        return CD_ERR_ARGUMENT;
    }
    if (ctx->options.precision != CD_PRECISION_SINGLE && ctx->options.precision != CD_PRECISION_DOUBLE) {
        if (err && err_size)
            snprintf(err, err_size, "cd_context_create: unknown precision %d", (int)ctx->options.precision);
        free(ctx);
        return CD_ERR_ARGUMENT;
    }
    ctx->spare = cd_block_cache_create(); /* none (out of memory): binds allocate afresh */
    *out = ctx;
    return CD_OK;
}

void cd_context_trim(cd_context *ctx)
{
    if (ctx) cd_block_cache_drop(ctx->spare);
}

void cd_context_destroy(cd_context *ctx)
{
    if (!ctx) return;
    if (ctx->cl) cd_cl_release(ctx->cl);
    cd_host_pool_destroy(ctx->pool);
    cd_block_cache_close(ctx->spare);
    cd_block_cache_unref(ctx->spare);
    free(ctx);
}

/* Not thread safe, as nothing on one context is (two threads misusing a
 * context could both start a pool). */
cd_host_pool *cd_context_pool(cd_context *ctx)
{
    if (!ctx) return NULL;
    if (!ctx->pool_tried) {
        ctx->pool_tried = 1;
        ctx->pool = cd_host_pool_create(cd_host_threads());
    }
    return ctx->pool;
}

const char *cd_last_error(const cd_context *ctx) { return ctx ? ctx->error : "no context"; }

void cd_clear_error(cd_context *ctx)
{
    if (ctx) ctx->error[0] = 0;
}

cd_status cd_fail(cd_context *ctx, cd_status status, const char *fmt, ...)
{
    if (ctx) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(ctx->error, sizeof ctx->error, fmt, ap);
        va_end(ap);
    }
    return status;
}

double cd_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

double cd_bbox(const double *xyz, int64_t n, double lo[3], double hi[3])
{
    for (int k = 0; k < 3; k++) {
        lo[k] = INFINITY;
        hi[k] = -INFINITY;
    }
    for (int64_t i = 0; i < n; i++)
        for (int k = 0; k < 3; k++) {
            lo[k] = fmin(lo[k], xyz[3 * i + k]);
            hi[k] = fmax(hi[k], xyz[3 * i + k]);
        }
    return sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                (hi[2] - lo[2]) * (hi[2] - lo[2]));
}

cd_status cd_fail_alloc(cd_context *ctx, const char *what, size_t count, size_t size)
{
    if (size == 1) return cd_fail(ctx, CD_ERR_MEMORY, "out of memory allocating %s (%zu bytes)", what, count);
    return cd_fail(ctx, CD_ERR_MEMORY, "out of memory allocating %s (%zu x %zu bytes)", what, count, size);
}

void cd_append_error(cd_context *ctx, const char *text)
{
    if (!ctx || !text) return;
    size_t len = strlen(ctx->error);
    if (len + 1 < sizeof ctx->error) snprintf(ctx->error + len, sizeof ctx->error - len, "%s", text);
}

void cd_log(cd_context *ctx, cd_log_level level, const char *fmt, ...)
{
    if (!ctx || !ctx->options.log) return;
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    ctx->options.log(ctx->options.log_user, level, msg);
}

int cd_report_progress(cd_context *ctx, const char *what, double fraction)
{
    if (!ctx || !ctx->options.progress) return 0;
    return ctx->options.progress(ctx->options.progress_user, what, fraction);
}

void *cd_malloc_array(size_t count, size_t size)
{
    if (size && count > (size_t)-1 / size) return NULL;
    size_t bytes = count * size;
    return malloc(bytes ? bytes : 1);
}

void *cd_calloc_array(size_t count, size_t size)
{
    if (size && count > (size_t)-1 / size) return NULL;
    return calloc(count ? count : 1, size ? size : 1);
}

uint64_t cd_physical_memory(void)
{
    long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
    if (pages <= 0 || page <= 0) return 0;
    return (uint64_t)pages * (uint64_t)page;
}
