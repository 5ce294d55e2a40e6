/* Host kernels for CPU devices: where the device is the host's own CPU and
 * the weights already live in host memory, some work runs faster on the
 * calling process's threads than through the OpenCL runtime. */
#ifndef CD_HOST_H
#define CD_HOST_H
#include "bind/binding.h"
#include "host/pool.h"
#include "opencl/runtime.h"

/* The vector variant asked for (2 AVX-512F, 1 AVX2, 0 none), or the next
 * below it that this CPU has: for the loops that take a variant (tests
 * force the lower ones). */
static inline int cd_host_vector_isa(int asked)
{
#if defined(__x86_64__) && defined(__GNUC__)
    __builtin_cpu_init();
    return asked >= 2 && __builtin_cpu_supports("avx512f") ? 2 : asked >= 1 && __builtin_cpu_supports("avx2") ? 1 : 0;
#else
    (void)asked;
    return 0;
#endif
}

/* Threads the host kernels use: POCL_MAX_PTHREAD_COUNT when set (the same
 * count as the OpenCL CPU device), else the cores the process may run on
 * (its CPU affinity); 1 .. 64.  The
 * one place a thread count is decided for host work. */
int cd_host_threads(void);

/* Runs fn(arg, index, thread) for index = 0 .. count-1 on up to
 * cd_host_threads() threads (the caller's included; thread = 0 .. threads-1,
 * one index at a time per thread): index i on thread i % threads.  On the
 * pool's workers where it can take the call (pool may be NULL), else on
 * threads started for the call; indices of a thread that could not be
 * started run on the calling thread. */
void cd_host_parallel(cd_host_pool *pool, int count, void (*fn)(void *arg, int index, int thread), void *arg);

/* Writes a zero every 4 KB over bytes at p on cd_host_parallel's threads,
 * so that fresh pages fault in (the operating system zeroing them) on
 * every core at once instead of on the one thread that fills them next. */
void cd_host_prefault(cd_host_pool *pool, void *p, size_t bytes);

/* Batched interpolation of a single-precision binding, out [frame][point][xyz]
 * = rest + W (P*_f - P), as the OpenCL batch kernel: a register-blocked
 * matrix product over the tiled weights, which are already in the packed
 * layout a GEMM wants (16 points x one cage vertex contiguous).  Returns
 * non-zero if memory ran out. */
int cd_host_batch(cd_host_pool *pool, const cd_binding *b, int32_t frames, const double *cages, float *out);
/* One frame of a single-precision binding into out_d or out_f (the other
 * NULL): the same results as the OpenCL kernel mvc_interpolate plus the
 * rest points in double.  Returns non-zero if memory ran out. */
int cd_host_interpolate(cd_host_pool *pool, const cd_binding *b, const double *deformed, double *out_d, float *out_f);
/* The same with the variant given (tests): 0 the baseline code; 1 the AVX2
 * kernels with the compiler-vectorised epilogue (add_rest); 2 and 3 those
 * kernels with the epilogue in AVX2 or AVX-512F registers (the same bits as
 * 1).  Where this CPU lacks AVX2 it runs 0; where it lacks AVX-512F, 3 is 2. */
int cd_host_interpolate_on(int isa, cd_host_pool *pool, const cd_binding *b, const double *deformed, double *out_d,
                           float *out_f);
/* Which variant cd_host_batch runs on this CPU, and on how many threads. */
const char *cd_host_batch_path(void);
/* The MVC bind on the host (bind_kernel.c): kernels/mvc.cl's mvc_bind for
 * single-precision bindings, the same hard pairs handed to the careful path. */
typedef enum { CD_HOST_ISA_NONE = 0, CD_HOST_ISA_AVX2 = 1, CD_HOST_ISA_AVX512 = 2 } cd_host_isa;
/* The variant this CPU runs: AVX-512F, else AVX2+FMA, else none (the OpenCL
 * kernel runs).  CAGEDEFORM_HOST_BIND_ISA=avx512|avx2|none forces one (none
 * where the CPU lacks it): tests and benchmarks. */
cd_host_isa cd_host_bind_isa(void);
const char *cd_host_isa_name(cd_host_isa isa);
typedef struct {
    int32_t point, tri;
} cd_hard_pair;
/* Coordinates (relative to the cage centre, times kernel_scale: the cage
 * itself within about [-1, 1]) up to which the host kernel's squares (d^2,
 * |c|^2 < 2e38) stay finite: points farther than ~1e9 cage sizes away take
 * the OpenCL kernel. */
#define CD_HOST_BIND_MAX_COORDINATE 1e9
/* The cage as the host kernel reads it (bind_plan.h): made once per cage
 * geometry (cd_geometry_cache). */
typedef struct cd_host_bind_plan cd_host_bind_plan;
/* NULL if memory ran out.  tris: cd_cl_pack_triangles's float records. */
cd_host_bind_plan *cd_host_bind_plan_create(const float *tris, const int32_t *tri_vertices, int32_t triangle_count);
/* The same with `slots` slots (6 .. CD_BIND_SLOTS; cd_host_bind_plan_create
 * takes CD_BIND_PLAN_SLOTS). */
cd_host_bind_plan *cd_host_bind_plan_create_with(const float *tris, const int32_t *tri_vertices, int32_t triangle_count,
                                                 int32_t slots);
void cd_host_bind_plan_destroy(cd_host_bind_plan *plan);
typedef struct {
    const cd_host_bind_plan *plan;
    const float *points; /* cd_cl_pack_points: tiles of x[16] y[16] z[16] */
    int32_t vertex_count;
    int64_t point_count;  /* hard pairs of padding lanes are not listed */
    float *weights;       /* the binding's tiled weights */
    int32_t *flags;       /* set to 1: the point's list ran out of memory, recompute it whole */
    int32_t *final_flags; /* mvc_normalize's flags of every tile, normalised in place */
    /* The careful path for the hard pairs of tiles[0 .. tile_count-1] (a
     * thread's, in increasing order; the pairs tile by tile, per point in
     * triangle order), run by the thread that bound them while their rows
     * are in cache; the tiles are then normalised with their flags
     * (flags_in of cd_host_normalize_tile: 2 leaves a point alone). */
    void (*careful)(void *arg, const int64_t *tiles, int tile_count, const cd_hard_pair *pairs, size_t count);
    void *careful_arg;
    cd_host_pool *pool; /* the context's workers (may be NULL) */
    float near_vertex2; /* the kernel's: pairs within sqrt of it of a corner are hard */
} cd_host_bind_job;

/* What cd_host_bind_tiles adds up of the careful path. */
typedef struct {
    int64_t careful_pairs;
    double careful_seconds; /* summed over the threads and divided by their count */
} cd_host_bind_stats;
/* Binds tiles first .. first+count-1 on every thread (weight rows zeroed
 * and filled), the careful path and the normalisation tile by tile
 * (counted into *stats).  Returns non-zero if memory ran out. */
int cd_host_bind_tiles(const cd_host_bind_job *job, cd_host_isa isa, int64_t first, int64_t count,
                       cd_host_bind_stats *stats);
/* kernels/mvc.cl's CD_CANCEL_RATIO: a point whose float weights have sum |w|
 * above this times |sum w| is recomputed in double (flag 4). */
#define CD_CANCEL_RATIO 2.0f
/* mvc_normalize on one tile's row (vectorised for isa), the same float arithmetic: flags_in 2 is
 * left alone (flags_in NULL: all 0), otherwise flags_out gets 4 (sum cancels) or the side flag. */
void cd_host_normalize_tile(cd_host_isa isa, float *w, int32_t m, const int32_t *flags_in, int32_t *flags_out);
#endif
