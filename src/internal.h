/* Internal definitions shared by the library's translation units. */
#ifndef CD_INTERNAL_H
#define CD_INTERNAL_H

#include "cagedeform.h"
#include <stdarg.h>
#include <stddef.h>

#if defined(__GNUC__)
#define CD_PRINTF(a, b) __attribute__((format(printf, a, b)))
#else
#define CD_PRINTF(a, b)
#endif

struct cd_cl_state; /* OpenCL device, queue, programs (cl_runtime.c) */

typedef struct cd_block_cache cd_block_cache; /* block_cache.c, below */
struct cd_context {
    cd_context_options options;
    char error[CD_ERROR_SIZE];
    struct cd_cl_state *cl;    /* NULL until first OpenCL use */
    struct cd_host_pool *pool; /* the host kernels' worker threads, from the first parallel call */
    int pool_tried;
    cd_block_cache *spare; /* the last destroyed binding's weights (NULL: none kept, out of memory) */
};
/* The context's worker pool (started on the first call; NULL on one core
 * or where its threads could not be started: calls start their own). */
struct cd_host_pool *cd_context_pool(cd_context *ctx);

/* Records a message for ctx (may be NULL) and returns status. */
cd_status cd_fail(cd_context *ctx, cd_status status, const char *fmt, ...) CD_PRINTF(3, 4);
/* Records "out of memory allocating WHAT (COUNT x SIZE bytes)" and returns
 * CD_ERR_MEMORY: the one form of out-of-memory messages (they say what was
 * being allocated). */
cd_status cd_fail_alloc(cd_context *ctx, const char *what, size_t count, size_t size);
/* Appends to the existing message (for build logs). */
void cd_append_error(cd_context *ctx, const char *text);
void cd_log(cd_context *ctx, cd_log_level level, const char *fmt, ...) CD_PRINTF(3, 4);
/* Returns non-zero if the caller asked to cancel. */
int cd_report_progress(cd_context *ctx, const char *what, double fraction);
void cd_clear_error(cd_context *ctx);

/* The one cleanup convention for a function that holds resources: its
 * result lives in a cd_status named `status`, and every failure jumps to
 * its single `done:` label, which releases what the function still holds
 * and returns status.  CD_TRY takes a call's status; CD_TRY_ALLOC allocates
 * count elements of *ptr (cd_malloc_array) and fails naming what; the
 * OpenCL code adds CD_CL_CHECK for cl_int results (opencl/runtime.h). */
#define CD_TRY(expr)                    \
    do {                                \
        status = (expr);                \
        if (status != CD_OK) goto done; \
    } while (0)
#define CD_TRY_ALLOC(ctx, ptr, count, what)                                        \
    do {                                                                           \
        (ptr) = cd_malloc_array((size_t)(count), sizeof *(ptr));                   \
        if (!(ptr)) {                                                              \
            status = cd_fail_alloc((ctx), (what), (size_t)(count), sizeof *(ptr)); \
            goto done;                                                             \
        }                                                                          \
    } while (0)

struct cd_cage {
    int32_t vertex_count;
    int32_t triangle_count;
    double *vertices;   /* vertex_count x 3 */
    int32_t *triangles; /* triangle_count x 3, outward oriented */
    double diagonal;    /* bounding-box diagonal */
    double volume;
};

/* Versioned structs (struct_size.c).  CD_STRUCT_MIN: the bytes up to and
 * including the last field of the 0.2.0 layout; fields added later go after it. */
#define CD_STRUCT_MIN(type, last_field) (offsetof(type, last_field) + sizeof(((type *)0)->last_field))
/* CD_ERR_ARGUMENT with a message (to ctx and, if not NULL, err) unless the
 * caller's struct_size is in min_size..full_size. */
cd_status cd_struct_size_check(cd_context *ctx, char *err, size_t err_size, const char *what, const void *caller_struct,
                               size_t min_size, size_t full_size);
/* Copies the caller's first struct_size bytes over dst (which holds the
 * defaults); dst->struct_size becomes full_size. */
void cd_struct_read(void *dst, size_t full_size, const void *caller_struct);
/* Copies a filled report into the caller's struct, struct_size bytes at most
 * (the caller's struct_size is kept). */
void cd_struct_write(void *caller_struct, const void *full, size_t full_size);

/* CD_ERR_ARGUMENT ("FN: WHAT count N is above CD_MAX_COUNT") for a count
 * above CD_MAX_COUNT; negative counts are left to the caller. */
cd_status cd_check_max_count(cd_context *ctx, const char *fn, const char *what, int64_t count);

#define CD_PI 3.14159265358979323846

/* Monotonic seconds (timings in reports and logs). */
double cd_now(void);
/* The bounding box of n points (x y z interleaved) and its diagonal, the
 * library's length scale (n = 0: lo = +inf, hi = -inf, diagonal NaN). */
double cd_bbox(const double *xyz, int64_t n, double lo[3], double hi[3]);

/* Checked allocation helpers: NULL on overflow or failure. */
void *cd_malloc_array(size_t count, size_t size);
void *cd_calloc_array(size_t count, size_t size);
/* An array of count x size bytes written once (large_alloc.c): 128-byte
 * aligned (OpenCL zero-copy), its whole 2 MB pages on huge pages from 4 MB
 * up.  Freed with free(); NULL on overflow or failure. */
void *cd_malloc_large(size_t count, size_t size);

/* A context's spare weight block (block_cache.c): the weights of the last
 * binding destroyed (from CD_BLOCK_CACHE_MIN bytes up), kept for its next
 * bind of about the same size, their pages marked for the system to take
 * back when short of memory.  Reference counted (the context and each of
 * its bindings hold one); thread safe. */
#define CD_BLOCK_CACHE_MIN ((size_t)4 << 20)
cd_block_cache *cd_block_cache_create(void); /* one reference; NULL if out of memory */
cd_block_cache *cd_block_cache_ref(cd_block_cache *c);
void cd_block_cache_unref(cd_block_cache *c); /* the last one frees the kept block */
void cd_block_cache_drop(cd_block_cache *c);  /* frees the kept block (cd_context_trim) */
void cd_block_cache_close(cd_block_cache *c); /* the context is gone: frees the kept block and every later one */
/* The kept block if it holds bytes and at most a quarter more (its size
 * into *capacity), else NULL (an unfit block is freed). */
void *cd_block_cache_take(cd_block_cache *c, size_t bytes, size_t *capacity);
/* Keeps block (capacity bytes; the one kept before is freed), or frees it
 * (small, c NULL or closed). */
void cd_block_cache_give(cd_block_cache *c, void *block, size_t bytes);

/* Physical memory in bytes (0 if unknown). */
uint64_t cd_physical_memory(void);

/* Seconds on the wall clock (compared with file times: the kernel cache check, clock.c). */
double cd_wall_clock(void);

#endif
