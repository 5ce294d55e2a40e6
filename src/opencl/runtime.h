/* OpenCL set-up shared by the OpenCL evaluators. */
#ifndef CD_CL_RUNTIME_H
#define CD_CL_RUNTIME_H
#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>
#ifndef CL_PLATFORM_NOT_FOUND_KHR
#define CL_PLATFORM_NOT_FOUND_KHR -1001 /* cl_khr_icd: no platform installed */
#endif
#include "internal.h"
#include <stdint.h>

/* What one context keeps for one binding it evaluated (evaluate.c): the
 * kernels and device buffers, made on first use and reused while the
 * binding lives (serial: the binding's, 0 for an empty slot). */
typedef struct {
    uint64_t serial;
    unsigned last_use;
    cl_mem weights;      /* zero-copy on CPU devices (CL_MEM_USE_HOST_PTR) */
    cl_mem rest;         /* rest points in double, for mvc_interpolate_absolute */
    cl_mem displacement; /* P* - P of one frame, over displacement_host */
    void *displacement_host;
    cl_mem out; /* the last output array (the caller's, zero-copy) */
    void *out_host;
    size_t out_bytes;
    cl_kernel interpolate, absolute, batch;
} cd_cl_binding_cache;
#define CD_CL_CACHE_SLOTS 4

/* Per context: the device (platform, device and OpenCL context shared by
 * every cd_context of the process on that device, programs built once per
 * process and device: runtime.c), its own queue and binding cache. */
struct cd_cl_state {
    cl_platform_id platform;
    cl_device_id device;
    cl_context context; /* shared (the process-wide device entry), not owned */
    cl_command_queue queue;
    struct cd_cl_device_entry *shared;
    int has_fp64;
    int is_cpu;
    int host_unified; /* the device reads and writes host memory directly */
    int host_kernels; /* a CPU device on host memory: the host kernels (src/host) run instead of
                               * some OpenCL ones; CAGEDEFORM_HOST_KERNELS=0 turns them off (tests) */
    int is_pocl;
    char description[512];
    cd_cl_binding_cache cache[CD_CL_CACHE_SLOTS];
    unsigned clock;
    /* timings of the one-time set-up, reported by the call that did it */
    double setup_seconds; /* cd_cl_ensure: platforms, context, queue */
    int bind_warmed[2];   /* the bind kernels have run once on this context (opencl/warm.c) */
};

/* One argument for cd_cl_set_args: CD_ARG(variable). */
typedef struct {
    size_t size;
    const void *value;
} cd_cl_arg;
#define CD_ARG(x) ((cd_cl_arg){sizeof(x), &(x)})
/* Sets arguments first, first + 1, ... of kernel `name`; on failure records
 * which argument failed and returns CD_ERR_DEVICE. */
cd_status cd_cl_set_args(cd_context *ctx, cl_kernel k, const char *name, cl_uint first, const cd_cl_arg *args,
                         size_t count);
#define CD_CL_SET_ARGS(ctx, k, name, first, ...)                                                      \
    do {                                                                                              \
        const cd_cl_arg cd_args_[] = {__VA_ARGS__};                                                   \
        status = cd_cl_set_args(ctx, k, name, first, cd_args_, sizeof cd_args_ / sizeof cd_args_[0]); \
        if (status != CD_OK) goto done;                                                               \
    } while (0)
/* Releases the cached objects of one slot. */
void cd_cl_cache_clear(cd_cl_binding_cache *c);

/* Sets up the context's device on first use. */
cd_status cd_cl_ensure(cd_context *ctx, struct cd_cl_state **out);
/* CD_ERR_MEMORY with a message when an address-space limit leaves too little
 * room to load the OpenCL runtime (headroom.c). */
cd_status cd_cl_check_headroom(cd_context *ctx);
uint64_t cd_cl_address_limit(void);
/* The program for the precision, built on first use (build log in error). */
cd_status cd_cl_program(cd_context *ctx, int use_double, cl_program *out);
const char *cd_cl_error_name(cl_int code);
/* Whether PoCL's kernel cache was written since the wall-clock time `since`
 * (CD_KERNELS_BUILT) or not (CD_KERNELS_CACHED); CD_KERNELS_UNKNOWN for
 * another implementation or a cache that cannot be found (kcache.c). */
cd_kernel_cache cd_cl_kernel_cache_state(const struct cd_cl_state *cl, double since);
/* Records "what: CL_ERROR_NAME (code)" and returns CD_ERR_DEVICE. */
cd_status cd_cl_fail(cd_context *ctx, const char *what, cl_int code);
/* Packed geometry for the kernels (tiles.c).  A triangle record holds its
 * corners and edges relative to the cage centre, its normal and tau^2|n|^2. */
#define CD_TRI_STRIDE 22
struct cd_cage_geometry;
/* Work-group size for the per-tile kernels (NULL: the device chooses). */
const size_t *cd_cl_group_size(const struct cd_cl_state *cl);
/* Tiles of CD_TILE points, x[] y[] z[] relative to center, times scale;
 * padding repeats the last point; on the pool's threads (pool may be NULL).
 * *largest (largest may be NULL) receives the largest |packed coordinate|. */
struct cd_host_pool;
void *cd_cl_pack_points(struct cd_host_pool *pool, const double *pts, int64_t n, int64_t tiles, int dbl,
                        const double center[3], double scale, double *largest);
/* The same with whole float tiles packed by the variant given (tests): 2
 * AVX-512F, 1 AVX2, 0 the scalar loop (one this CPU lacks: the next below;
 * the same bits). */
void *cd_cl_pack_points_on(int isa, struct cd_host_pool *pool, const double *pts, int64_t n, int64_t tiles, int dbl,
                           const double center[3], double scale, double *largest);
void *cd_cl_pack_triangles(const struct cd_cage_geometry *g, int dbl, double tau);
/* A cl_int result under the library's cleanup convention (CD_TRY,
 * internal.h): anything but CL_SUCCESS sets status to CD_ERR_DEVICE with a
 * message naming what and the OpenCL error, and jumps to done. */
#define CD_CL_CHECK(ctx, call, what)                                         \
    do {                                                                     \
        cl_int cd_rc_ = (call);                                              \
        if (cd_rc_ != CL_SUCCESS) CD_TRY(cd_cl_fail((ctx), (what), cd_rc_)); \
    } while (0)
#endif
