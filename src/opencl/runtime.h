/* OpenCL set-up shared by the OpenCL evaluators. */
#ifndef CD_CL_RUNTIME_H
#define CD_CL_RUNTIME_H
#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>
#ifndef CL_PLATFORM_NOT_FOUND_KHR
#define CL_PLATFORM_NOT_FOUND_KHR -1001 /* cl_khr_icd: no platform installed */
#endif
#include "internal.h"

struct cd_cl_state {
    cl_platform_id platform;
    cl_device_id device;
    cl_context context;
    cl_command_queue queue;
    cl_program program[2]; /* [0] float, [1] double; built on first use */
    int has_fp64;
    int is_cpu;
    char description[512];
};

/* Sets up the context's device on first use. */
cd_status cd_cl_ensure(cd_context *ctx, struct cd_cl_state **out);
/* The program for the precision, built on first use (build log in error). */
cd_status cd_cl_program(cd_context *ctx, int use_double, cl_program *out);
const char *cd_cl_error_name(cl_int code);
/* Records "what: CL_ERROR_NAME (code)" and returns CD_ERR_DEVICE. */
cd_status cd_cl_fail(cd_context *ctx, const char *what, cl_int code);
/* Packed geometry for the kernels (tiles.c).  A triangle record holds its
 * corners and edges relative to the cage centre, its normal and tau^2|n|^2. */
#define CD_TRI_STRIDE 22
struct cd_cage_geometry;
/* Work-group size for the per-tile kernels (NULL: the device chooses). */
const size_t *cd_cl_group_size(const struct cd_cl_state *cl);
/* Tiles of CD_TILE points, x[] y[] z[] relative to center; padding repeats the last point. */
void *cd_cl_pack_points(const double *pts, int64_t n, int64_t tiles, int dbl, const double center[3]);
void *cd_cl_pack_triangles(const struct cd_cage_geometry *g, int dbl, double tau);
#define CD_CL_CHECK(ctx, call, what)                                                               \
    do {                                                                                           \
        cl_int cd_rc_ = (call);                                                                    \
        if (cd_rc_ != CL_SUCCESS) { status = cd_cl_fail(ctx, what, cd_rc_); goto done; }          \
    } while (0)
#endif
