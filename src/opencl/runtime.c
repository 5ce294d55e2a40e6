/* OpenCL platform, device, queue and program set-up, with error names. */
#include "opencl/runtime.h"
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <errno.h>
#include <string.h>

extern const char cd_kernel_mvc[];         /* kernels/mvc.cl, embedded at build time */
extern const char cd_kernel_interpolate[]; /* kernels/interpolate.cl */

const char *cd_cl_error_name(cl_int code)
{
#define E(x)  \
    {         \
        x, #x \
    }
    static const struct {
        cl_int code;
        const char *name;
    } names[] = {E(CL_SUCCESS),
                 E(CL_DEVICE_NOT_FOUND),
                 E(CL_DEVICE_NOT_AVAILABLE),
                 E(CL_COMPILER_NOT_AVAILABLE),
                 E(CL_MEM_OBJECT_ALLOCATION_FAILURE),
                 E(CL_OUT_OF_RESOURCES),
                 E(CL_OUT_OF_HOST_MEMORY),
                 E(CL_PROFILING_INFO_NOT_AVAILABLE),
                 E(CL_MEM_COPY_OVERLAP),
                 E(CL_IMAGE_FORMAT_MISMATCH),
                 E(CL_IMAGE_FORMAT_NOT_SUPPORTED),
                 E(CL_BUILD_PROGRAM_FAILURE),
                 E(CL_MAP_FAILURE),
                 E(CL_MISALIGNED_SUB_BUFFER_OFFSET),
                 E(CL_INVALID_VALUE),
                 E(CL_INVALID_DEVICE_TYPE),
                 E(CL_INVALID_PLATFORM),
                 E(CL_INVALID_DEVICE),
                 E(CL_INVALID_CONTEXT),
                 E(CL_INVALID_QUEUE_PROPERTIES),
                 E(CL_INVALID_COMMAND_QUEUE),
                 E(CL_INVALID_HOST_PTR),
                 E(CL_INVALID_MEM_OBJECT),
                 E(CL_INVALID_BINARY),
                 E(CL_INVALID_BUILD_OPTIONS),
                 E(CL_INVALID_PROGRAM),
                 E(CL_INVALID_PROGRAM_EXECUTABLE),
                 E(CL_INVALID_KERNEL_NAME),
                 E(CL_INVALID_KERNEL_DEFINITION),
                 E(CL_INVALID_KERNEL),
                 E(CL_INVALID_ARG_INDEX),
                 E(CL_INVALID_ARG_VALUE),
                 E(CL_INVALID_ARG_SIZE),
                 E(CL_INVALID_KERNEL_ARGS),
                 E(CL_INVALID_WORK_DIMENSION),
                 E(CL_INVALID_WORK_GROUP_SIZE),
                 E(CL_INVALID_WORK_ITEM_SIZE),
                 E(CL_INVALID_GLOBAL_OFFSET),
                 E(CL_INVALID_EVENT_WAIT_LIST),
                 E(CL_INVALID_EVENT),
                 E(CL_INVALID_OPERATION),
                 E(CL_INVALID_BUFFER_SIZE),
                 E(CL_INVALID_GLOBAL_WORK_SIZE),
                 E(CL_PLATFORM_NOT_FOUND_KHR)};
#undef E
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (names[i].code == code) return names[i].name;
    return "unknown OpenCL error";
}

cd_status cd_cl_fail(cd_context *ctx, const char *what, cl_int code)
{
    return cd_fail(ctx, CD_ERR_DEVICE, "OpenCL: %s failed: %s (%d)", what, cd_cl_error_name(code), (int)code);
}

typedef struct {
    cl_platform_id platform;
    cl_device_id device;
} device_entry;

/* The process-wide device entries: one OpenCL context per device, and its
 * programs, built once per process and device and shared by every
 * cd_context on it (building takes 30-60 ms even from PoCL's cache).  The
 * only mutable state the library shares between contexts; guarded by
 * registry_lock.  Entries live until the process ends. */
struct cd_cl_device_entry {
    cl_device_id device;
    cl_context context;
    cl_program program[2]; /* [0] float, [1] double; built on first use */
};
#define CD_CL_MAX_DEVICES 16
static struct cd_cl_device_entry registry[CD_CL_MAX_DEVICES];
static int registry_count;
static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;

/* The entry of a device, made on first use (NULL with *err set on failure). */
static struct cd_cl_device_entry *device_entry_for(cl_platform_id platform, cl_device_id device, cl_int *err)
{
    struct cd_cl_device_entry *e = NULL;
    *err = CL_SUCCESS;
    pthread_mutex_lock(&registry_lock);
    for (int i = 0; i < registry_count && !e; i++)
        if (registry[i].device == device) e = &registry[i];
    if (!e && registry_count == CD_CL_MAX_DEVICES) *err = CL_OUT_OF_RESOURCES;
    if (!e && registry_count < CD_CL_MAX_DEVICES) {
        cl_context_properties props[] = {CL_CONTEXT_PLATFORM, (cl_context_properties)platform, 0};
        cl_context context = clCreateContext(props, 1, &device, NULL, NULL, err);
        if (*err == CL_SUCCESS) {
            e = &registry[registry_count++];
            e->device = device;
            e->context = context;
        }
    }
    pthread_mutex_unlock(&registry_lock);
    return e;
}

/* All devices of all platforms, in platform order. */
static cl_int enumerate(device_entry **out, int *count)
{
    *out = NULL;
    *count = 0;
    cl_uint np = 0;
    cl_int rc = clGetPlatformIDs(0, NULL, &np);
    if (rc == CL_PLATFORM_NOT_FOUND_KHR || np == 0) return CL_SUCCESS;
    if (rc != CL_SUCCESS) return rc;
    cl_platform_id *plats = calloc(np, sizeof *plats);
    if (!plats) return CL_OUT_OF_HOST_MEMORY;
    rc = clGetPlatformIDs(np, plats, NULL);
    int total = 0;
    device_entry *list = NULL;
    for (cl_uint p = 0; rc == CL_SUCCESS && p < np; p++) {
        cl_uint nd = 0;
        if (clGetDeviceIDs(plats[p], CL_DEVICE_TYPE_ALL, 0, NULL, &nd) != CL_SUCCESS || nd == 0) continue;
        cl_device_id *devs = calloc(nd, sizeof *devs);
        device_entry *grown = realloc(list, (size_t)(total + (int)nd) * sizeof *list);
        if (!devs || !grown) {
            free(devs);
            free(grown ? grown : list);
            list = NULL;
            rc = CL_OUT_OF_HOST_MEMORY;
            break;
        }
        list = grown;
        if (clGetDeviceIDs(plats[p], CL_DEVICE_TYPE_ALL, nd, devs, NULL) == CL_SUCCESS)
            for (cl_uint d = 0; d < nd; d++) list[total++] = (device_entry){plats[p], devs[d]};
        free(devs);
    }
    free(plats);
    if (rc != CL_SUCCESS) {
        free(list);
        return rc;
    }
    *out = list;
    *count = total;
    return CL_SUCCESS;
}

static void describe(cl_platform_id p, cl_device_id d, char *buf, size_t size, int *fp64, int *cpu)
{
    char pname[128] = "", dname[128] = "", ext[4096] = "";
    cl_device_type type = 0;
    cl_uint units = 0;
    clGetPlatformInfo(p, CL_PLATFORM_NAME, sizeof pname, pname, NULL);
    clGetDeviceInfo(d, CL_DEVICE_NAME, sizeof dname, dname, NULL);
    clGetDeviceInfo(d, CL_DEVICE_TYPE, sizeof type, &type, NULL);
    clGetDeviceInfo(d, CL_DEVICE_MAX_COMPUTE_UNITS, sizeof units, &units, NULL);
    clGetDeviceInfo(d, CL_DEVICE_EXTENSIONS, sizeof ext, ext, NULL);
    int has64 = strstr(ext, "cl_khr_fp64") != NULL;
    if (fp64) *fp64 = has64;
    if (cpu) *cpu = (type & CL_DEVICE_TYPE_CPU) != 0;
    snprintf(buf, size, "%s / %s (%s, %u compute units%s)", pname, dname,
             (type & CL_DEVICE_TYPE_CPU)   ? "CPU"
             : (type & CL_DEVICE_TYPE_GPU) ? "GPU"
                                           : "other",
             units, has64 ? ", fp64" : "");
}

/* Text outputs: copies text into buf (truncated, NUL-terminated), sets
 * *needed; CD_ERR_ARGUMENT with a message if buf is too small, CD_OK for a
 * query (buf NULL, buf_size 0). */
static cd_status put_text(cd_context *ctx, const char *fn, const char *text, char *buf, size_t buf_size, size_t *needed)
{
    size_t need = strlen(text) + 1;
    if (needed) *needed = need;
    if (!buf && buf_size == 0) return CD_OK;
    if (!buf) return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: buf is NULL with buf_size %zu", fn, buf_size);
    if (buf_size) snprintf(buf, buf_size, "%s", text);
    if (buf_size < need)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: the text needs %zu bytes (with its NUL), buf_size is %zu", fn, need,
                       buf_size);
    return CD_OK;
}

/* PoCL's CPU device reads POCL_MAX_PTHREAD_COUNT as it starts and crashes on
 * a negative or huge value (-1 and 999999999 a segmentation fault, 65536 an
 * abort): such a value is refused before any OpenCL call.  An empty or
 * non-numeric one PoCL ignores. */
#define POCL_THREADS_MAX 4096
static cd_status check_pocl_threads(cd_context *ctx)
{
    const char *v = getenv("POCL_MAX_PTHREAD_COUNT");
    if (!v || !*v) return CD_OK;
    char *end = NULL;
    errno = 0;
    const long long n = strtoll(v, &end, 10);
    if (end == v || *end) return CD_OK;
    if (errno == ERANGE || n < 0 || n > POCL_THREADS_MAX)
        return cd_fail(ctx, CD_ERR_DEVICE,
                       "POCL_MAX_PTHREAD_COUNT=%.64s is not a thread count PoCL can start with (0 to %d; it crashes "
                       "on others): unset it or give one in range",
                       v, POCL_THREADS_MAX);
    return CD_OK;
}

cd_status cd_list_devices(cd_context *ctx, char *buf, size_t buf_size, size_t *needed, int *count)
{
    if (buf && buf_size) buf[0] = 0;
    if (needed) *needed = 1;
    if (count) *count = 0;
    cd_status bad_env = check_pocl_threads(ctx);
    if (bad_env != CD_OK) return bad_env;
    device_entry *list;
    int n;
    cl_int rc = enumerate(&list, &n);
    if (count) *count = n;
    if (rc != CL_SUCCESS) return cd_cl_fail(ctx, "listing OpenCL platforms", rc);
    size_t cap = 1 + (size_t)n * 640, used = 0;
    char *text = cd_malloc_array(cap, 1);
    if (!text) {
        free(list);
        return cd_fail(ctx, CD_ERR_MEMORY, "cd_list_devices: out of memory");
    }
    text[0] = 0;
    for (int i = 0; i < n; i++) {
        char line[600];
        describe(list[i].platform, list[i].device, line, sizeof line, NULL, NULL);
        int w = snprintf(text + used, cap - used, "%d: %s\n", i, line);
        if (w > 0) used += (size_t)w < cap - used ? (size_t)w : cap - used - 1;
    }
    free(list);
    cd_status st = put_text(ctx, "cd_list_devices", text, buf, buf_size, needed);
    free(text);
    return st;
}

void cd_cl_cache_clear(cd_cl_binding_cache *c)
{
    cl_mem mems[] = {c->weights, c->rest, c->displacement, c->out};
    for (size_t i = 0; i < sizeof mems / sizeof *mems; i++)
        if (mems[i]) clReleaseMemObject(mems[i]);
    cl_kernel kernels[] = {c->interpolate, c->absolute, c->batch};
    for (size_t i = 0; i < sizeof kernels / sizeof *kernels; i++)
        if (kernels[i]) clReleaseKernel(kernels[i]);
    free(c->displacement_host);
    memset(c, 0, sizeof *c);
}

void cd_cl_release(struct cd_cl_state *cl)
{
    if (!cl) return;
    if (cl->queue) clFinish(cl->queue);
    for (int i = 0; i < CD_CL_CACHE_SLOTS; i++) cd_cl_cache_clear(&cl->cache[i]);
    if (cl->queue) clReleaseCommandQueue(cl->queue);
    free(cl);
}

cd_status cd_cl_set_args(cd_context *ctx, cl_kernel k, const char *name, cl_uint first, const cd_cl_arg *args,
                         size_t count)
{
    for (size_t i = 0; i < count; i++) {
        cl_int rc = clSetKernelArg(k, first + (cl_uint)i, args[i].size, args[i].value);
        if (rc != CL_SUCCESS)
            return cd_fail(ctx, CD_ERR_DEVICE, "OpenCL: clSetKernelArg(%s, argument %u) failed: %s (%d)", name,
                           first + (unsigned)i, cd_cl_error_name(rc), (int)rc);
    }
    return CD_OK;
}

cd_status cd_cl_ensure(cd_context *ctx, struct cd_cl_state **out)
{
    if (ctx->cl) {
        *out = ctx->cl;
        return CD_OK;
    }
    const double started = cd_now();
    cd_status room = check_pocl_threads(ctx);
    if (room == CD_OK) room = cd_cl_check_headroom(ctx);
    if (room != CD_OK) return room;
    device_entry *list;
    int n;
    cl_int rc = enumerate(&list, &n);
    if (rc != CL_SUCCESS) return cd_cl_fail(ctx, "listing OpenCL platforms", rc);
    if (n == 0 && cd_cl_address_limit())
        return cd_fail(ctx, CD_ERR_DEVICE,
                       "no OpenCL device could be loaded under the address-space limit of %llu KiB "
                       "(ulimit -v or -d): raise it, or use the reference backend (--backend reference)",
                       (unsigned long long)(cd_cl_address_limit() >> 10));
    if (n == 0)
        return cd_fail(ctx, CD_ERR_DEVICE,
                       "no OpenCL device found (is an ICD such as pocl-opencl-icd installed? "
                       "the reference backend, --backend reference, needs none)");
    int pick = ctx->options.device_index;
    if (pick >= n) {
        free(list);
        return cd_fail(ctx, CD_ERR_DEVICE, "OpenCL device %d does not exist (%d device%s found)", pick, n,
                       n == 1 ? "" : "s");
    }
    if (pick < 0) {
        pick = 0;
        for (int i = 0; i < n; i++) {
            cl_device_type type = 0;
            clGetDeviceInfo(list[i].device, CL_DEVICE_TYPE, sizeof type, &type, NULL);
            if (type & CL_DEVICE_TYPE_CPU) {
                pick = i;
                break;
            }
        }
    }
    struct cd_cl_state *cl = calloc(1, sizeof *cl);
    if (!cl) {
        free(list);
        return cd_fail_alloc(ctx, "the OpenCL state", 1, sizeof *cl);
    }
    cl->platform = list[pick].platform;
    cl->device = list[pick].device;
    free(list);
    describe(cl->platform, cl->device, cl->description, sizeof cl->description, &cl->has_fp64, &cl->is_cpu);
    cl_bool unified = CL_FALSE;
    clGetDeviceInfo(cl->device, CL_DEVICE_HOST_UNIFIED_MEMORY, sizeof unified, &unified, NULL);
    cl->host_unified = cl->is_cpu && unified == CL_TRUE;
    const char *hk = getenv("CAGEDEFORM_HOST_KERNELS");
    cl->host_kernels = cl->host_unified && !(hk && !strcmp(hk, "0"));
    char platform_name[128] = "";
    clGetPlatformInfo(cl->platform, CL_PLATFORM_NAME, sizeof platform_name, platform_name, NULL);
    cl->is_pocl = strstr(platform_name, "Portable Computing Language") != NULL;
    cd_status status = CD_OK;
    cl_int err = CL_SUCCESS;
    cl->shared = device_entry_for(cl->platform, cl->device, &err);
    CD_CL_CHECK(ctx, err, "clCreateContext");
    cl->context = cl->shared->context;
    cl->queue = clCreateCommandQueue(cl->context, cl->device, 0, &err);
    CD_CL_CHECK(ctx, err, "clCreateCommandQueue");
    cl->setup_seconds = cd_now() - started;
    ctx->cl = cl;
    *out = cl;
    return CD_OK;
done:
    cd_cl_release(cl);
    return status;
}

static cd_status build_program(cd_context *ctx, const struct cd_cl_state *cl, int use_double, cl_program *out);

cd_status cd_cl_program(cd_context *ctx, int use_double, cl_program *out)
{
    struct cd_cl_state *cl;
    cd_status status = cd_cl_ensure(ctx, &cl);
    if (status != CD_OK) return status;
    if (use_double && !cl->has_fp64)
        return cd_fail(ctx, CD_ERR_DEVICE, "double precision needs cl_khr_fp64, which %s lacks", cl->description);
    /* built once per process and device, under the registry lock (a second
     * context asking meanwhile waits for the first build) */
    pthread_mutex_lock(&registry_lock);
    cl_program *slot = &cl->shared->program[use_double];
    if (!*slot) status = build_program(ctx, cl, use_double, slot);
    *out = *slot;
    pthread_mutex_unlock(&registry_lock);
    return status;
}

/* Builds the float or double program of the kernels into *out. */
static cd_status build_program(cd_context *ctx, const struct cd_cl_state *cl, int use_double, cl_program *out)
{
    const char *sources[] = {cd_kernel_mvc, cd_kernel_interpolate};
    cl_int err;
    cl_program prog = clCreateProgramWithSource(cl->context, 2, sources, NULL, &err);
    if (err != CL_SUCCESS) return cd_cl_fail(ctx, "clCreateProgramWithSource", err);
    /* -w: PoCL's compiler would otherwise print warnings on stderr (the
     * library prints nothing); errors still reach the build log */
    const char *options = use_double ? "-DCD_DOUBLE=1 -cl-mad-enable -w" : "-cl-mad-enable -w";
    err = clBuildProgram(prog, 1, &cl->device, options, NULL, NULL);
    if (err != CL_SUCCESS) {
        size_t len = 0;
        clGetProgramBuildInfo(prog, cl->device, CL_PROGRAM_BUILD_LOG, 0, NULL, &len);
        char *log = malloc(len + 1);
        if (log) {
            log[0] = 0;
            clGetProgramBuildInfo(prog, cl->device, CL_PROGRAM_BUILD_LOG, len, log, NULL);
            log[len] = 0;
        }
        cd_fail(ctx, CD_ERR_DEVICE, "OpenCL: building the %s kernels for %s failed: %s (%d); build log:\n",
                use_double ? "double" : "float", cl->description, cd_cl_error_name(err), (int)err);
        cd_append_error(ctx, log ? log : "(no log)");
        free(log);
        clReleaseProgram(prog);
        return CD_ERR_DEVICE;
    }
    *out = prog;
    return CD_OK;
}

cd_status cd_device_name(cd_context *ctx, char *buf, size_t buf_size, size_t *needed)
{
    if (!ctx) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_device_name: NULL context");
    if (buf && buf_size) buf[0] = 0;
    if (ctx->options.backend == CD_BACKEND_REFERENCE)
        return put_text(ctx, "cd_device_name", "reference (double-precision C, no OpenCL)", buf, buf_size, needed);
    struct cd_cl_state *cl;
    cd_status st = cd_cl_ensure(ctx, &cl);
    if (st != CD_OK) return st;
    return put_text(ctx, "cd_device_name", cl->description, buf, buf_size, needed);
}
