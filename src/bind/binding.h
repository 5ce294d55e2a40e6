/* The binding object: tiled weight storage shared by both evaluators. */
#ifndef CD_BINDING_H
#define CD_BINDING_H
#include "internal.h"
#include "mvc/mvc.h"

#define CD_TILE 16

struct cd_binding {
    int64_t point_count;
    int64_t tile_count; /* ceil(point_count / CD_TILE) */
    int32_t cage_vertex_count;
    int32_t cage_triangle_count;
    cd_precision precision;
    void *weights;            /* tile_count * cage_vertex_count * CD_TILE floats or doubles */
    size_t weights_capacity;  /* its bytes (a reused block may be larger) */
    cd_block_cache *spare;    /* where destroy gives the weights (its context's; NULL: free them) */
    double *rest_points;      /* point_count x 3 */
    double *rest_cage;        /* cage_vertex_count x 3 */
    int32_t *cage_triangles;  /* cage_triangle_count x 3 */
    int32_t *model_triangles; /* optional, model_triangle_count x 3 */
    int64_t model_triangle_count;
    int64_t near_surface_count; /* points within 1e-6 of the cage diagonal of its surface (bind only) */
    uint64_t serial;            /* unique in the process: keys the contexts' device caches */
    cd_bind_timings timings;    /* of the bind that made it (zero if loaded); the backends fill
                                   kernel, careful, normalize and the counts */
    unsigned char *side;        /* CD_SIDE_* per point, as the OpenCL bind's weight sums tell it
                                   (outside.c); NULL if unknown (other backends, bind files) */
};

enum { CD_SIDE_UNKNOWN = 0, CD_SIDE_INSIDE = 1, CD_SIDE_OUTSIDE = 2 };

/* The bound points copied into out (3 n values, from pd in double or pf
 * in float) on the pool's threads, checked on the way: 0 if some value is
 * not finite, else 1 and *max_abs the largest |value|.  isa (tests): 2
 * AVX-512F, 1 AVX2, 0 the scalar loop (one this CPU lacks: the next below);
 * the binds take 2. */
struct cd_host_pool;
int cd_copy_points_on(int isa, struct cd_host_pool *pool, double *out, const double *pd, const float *pf, int64_t n,
                      double *max_abs);

static inline size_t cd_weight_index(int64_t point, int32_t vertex, int32_t vertex_count)
{
    return ((size_t)(point / CD_TILE) * (size_t)vertex_count + (size_t)vertex) * CD_TILE + (size_t)(point % CD_TILE);
}

/* Weight k (cd_weight_index) of a binding in double, whatever its precision;
 * the store rounds to float for a single-precision binding. */
static inline double cd_weight_load(const cd_binding *b, size_t k)
{
    if (b->precision == CD_PRECISION_DOUBLE) return ((const double *)b->weights)[k];
    return (double)((const float *)b->weights)[k];
}
static inline void cd_weight_store(cd_binding *b, size_t k, double w)
{
    if (b->precision == CD_PRECISION_DOUBLE) ((double *)b->weights)[k] = w;
    else ((float *)b->weights)[k] = (float)w;
}

/* Allocates an empty binding (weights uninitialised); copies cage and points. */
cd_status cd_binding_alloc(cd_context *ctx, int64_t point_count, int32_t cage_vertex_count, int32_t cage_triangle_count,
                           cd_precision precision, cd_binding **out);
/* The weights of b are freed when it is destroyed, not kept for its
 * context's next binding: for the internal tiles of streamed calls, whose
 * block (up to 96 MiB) would only have raised the peak memory of what
 * follows (the whole dragon's streamed animate: 336 -> 424 MB). */
void cd_binding_keep_no_weights(cd_binding *b);
/* Checks that the weights fit in memory before allocating them. */
/* Replaces *triangles (count x 3 indices below point_count, copied; NULL
 * when count is 0) for fn's set_triangles: CD_ERR_ARGUMENT, CD_ERR_INPUT
 * naming the triangle, CD_ERR_MEMORY; on failure nothing changes. */
cd_status cd_model_triangles_replace(cd_context *ctx, const char *fn, const int32_t *tris, int64_t count,
                                     int64_t point_count, int32_t **triangles, int64_t *triangle_count);
cd_status cd_binding_check_memory(cd_context *ctx, int64_t point_count, int32_t cage_vertex_count,
                                  cd_precision precision);

/* Backends (mvc_reference.c / cl_mvc.c). */
/* Streamed work tile by tile (stream.c): binds points [first, first + count)
 * into the reused tile binding tb (allocated for at least count points),
 * the same weights as a dense bind of all points. */
/* Checks of the points to bind (point_checks.c).  cd_check_far_points:
 * CD_ERR_INPUT naming the first point farther from the cage's centre than
 * cd_far_limit cage diagonals (by the precision), where its weights can no
 * longer be stored; max_abs: the points' largest |coordinate| if known (no
 * pass over them where no point can be that far), else negative.
 * cd_check_points: a non-finite coordinate or a point too far, in one pass
 * (the streamed calls; cd_bind checks as it copies). */
double cd_far_limit(cd_precision precision);
cd_status cd_check_far_points(cd_context *ctx, const cd_cage *cage, cd_precision precision, const double *pd,
                              const float *pf, int64_t n, double max_abs);
cd_status cd_check_points(cd_context *ctx, const cd_cage *cage, const double *points, int64_t n);
cd_status cd_stream_bind_tile(cd_context *ctx, const cd_cage_geometry *g, const double *points, int64_t first,
                              int64_t count, cd_binding *tb);
/* cd_binding_outside's parts (outside.c), for callers that ask per tile
 * (bindfile_stream.c): whether the cage's winding number is 0 or 1
 * everywhere (one connected surface without self-intersections: then the
 * bind's side flags decide most points), worked out once; the count for b
 * with the cage's geometry g (outside: NULL or point_count flags). */
int cd_cage_winding_zero_or_one(const cd_binding *b, const cd_cage_geometry *g);
cd_status cd_outside_of(cd_context *ctx, const cd_binding *b, const cd_cage_geometry *g, int zero_or_one,
                        int64_t *outside_count, int64_t *winding_count, unsigned char *outside);
/* The per-tile binds' progress folded into the whole call as `what` over
 * [base, base + span], their notes dropped (warnings kept): enter before a
 * tile's bind, leave after it. */
typedef struct cd_tile_callbacks {
    cd_context *ctx;
    cd_context_options saved;
    const char *what;
    double base, span;
} cd_tile_callbacks;
void cd_tile_callbacks_enter(cd_tile_callbacks *cb, cd_context *ctx);
void cd_tile_callbacks_leave(cd_tile_callbacks *cb);
cd_status cd_bind_reference(cd_context *ctx, const cd_cage_geometry *g, cd_binding *b);
cd_status cd_bind_opencl(cd_context *ctx, const cd_cage_geometry *g, cd_binding *b);
/* Sets up the device and, on the context's first bind in b's precision,
 * builds the kernels and runs them once on one tile (opencl/warm.c):
 * fills t->device, t->kernels and t->kernel_cache for what it did. */
cd_status cd_bind_opencl_prepare(cd_context *ctx, const cd_cage_geometry *g, const cd_binding *b, cd_bind_timings *t);
cd_status cd_evaluate_reference(cd_context *ctx, const cd_binding *b, const double *deformed, double *out_d,
                                float *out_f);
cd_status cd_evaluate_opencl(cd_context *ctx, const cd_binding *b, const double *deformed, double *out_d, float *out_f);
cd_status cd_evaluate_batch_opencl(cd_context *ctx, const cd_binding *b, int32_t frames, const double *cages,
                                   float *out);
/* How the normalising kernel flags a point (kernels/mvc.cl): 0 inside, 8
 * outside, 16 side unknown; a point to recompute in double (its sum
 * cancelled) has bit 4, with its side where the float sum still tells it:
 * 5 inside, 12 outside, 4 unknown. */
#define CD_FLAG_SIDE_OUTSIDE 8
#define CD_FLAG_RECOMPUTE 4
#define CD_FLAG_RECOMPUTE_INSIDE 5
#define CD_FLAG_RECOMPUTE_OUTSIDE 12
cd_status cd_winding_opencl(cd_context *ctx, const cd_cage_geometry *g, const double *points, int64_t point_count,
                            double *winding);
#endif
