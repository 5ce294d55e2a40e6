/* The OpenCL bind: the MVC kernel over tiles of points, then the careful host
 * path (on every core) for the pairs the kernel hands back (hard pairs),
 * then the normalisation kernel.  Steps: prepare_inputs, create_device_objects,
 * run_kernel_chunks, careful_path, normalize_weights, finish_weights.  On a
 * CPU device on host memory a single-precision bind runs the same two
 * kernels hand-written for the host instead (src/host/bind_kernel.c:
 * run_host_chunks, careful_on_host, normalize_on_host). */
#include "bind/binding.h"
#include "host/host.h"
#include "opencl/runtime.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Sine of the elevation over a triangle's plane below which the kernel
 * hands the pair to the double/quad host path (its error grows as
 * eps / elevation). */
#define CD_HARD_ELEVATION_FLOAT 0.02
#define CD_HARD_ELEVATION_DOUBLE 1e-4

typedef cd_hard_pair hard_pair;

/* Everything one bind works with, host and device side. */
typedef struct {
    cd_context *ctx;
    struct cd_cl_state *cl;
    const cd_cage_geometry *g;
    cd_binding *b;
    int dbl;
    size_t rs, wbytes;
    int64_t tiles, npad, chunk;
    int hard_capacity;
    void *pts, *tris;
    int32_t *flags, *tri_vertices;
    hard_pair *hard, *all_hard;
    size_t all_count, all_cap;
    char *near_mark;
    int64_t near_count;        /* points marked in near_mark (atomic: the careful path runs on every thread) */
    int careful_out_of_memory; /* a point could not be recomputed (flag 3) */
    double unscale;            /* 1 / g->kernel_scale: careful weights into the kernel's units */
    int64_t far_outside_count; /* points flagged 4: recomputed in double by finish_weights */
    double largest_coordinate; /* of the packed points (cd_cl_pack_points) */
    double near_vertex2;       /* (g->near / tau x kernel_scale)^2: pairs nearer a corner are hard */
    cd_host_isa host_isa;      /* not NONE: the host kernels run (no device objects) */
    int32_t *final_flags;      /* host: the flags of the host kernel's normalisation (flags keeps
                                 the careful path's until careful_on_host has read them) */
    int64_t careful_pairs;     /* host: the pairs it took (the list holds none) */
    double careful_seconds;    /* host: its time, summed over the threads and divided by their count */
    cl_kernel kbind, knorm;
    cl_mem mpts, mtris, mverts, mw, mcount, mhard, mflags;
} bind_job;

static void add_weight(cd_binding *b, int64_t point, int32_t v, double w)
{
    size_t k = cd_weight_index(point, v, b->cage_vertex_count);
    if (b->precision == CD_PRECISION_DOUBLE) ((double *)b->weights)[k] += w;
    else ((float *)b->weights)[k] += (float)w;
}

static void set_row(cd_binding *b, int64_t point, const double *row)
{
    for (int32_t v = 0; v < b->cage_vertex_count; v++) {
        size_t k = cd_weight_index(point, v, b->cage_vertex_count);
        if (b->precision == CD_PRECISION_DOUBLE) ((double *)b->weights)[k] = row[v];
        else ((float *)b->weights)[k] = (float)row[v];
    }
}

/* Packed points and triangles, flags, the hard-pair list; chunks of about
 * 2^25 pairs (progress, cancellation, bounded lists). */
static cd_status prepare_inputs(bind_job *j)
{
    const int32_t nt = j->g->triangle_count;
    j->tiles = j->b->tile_count;
    j->npad = j->tiles * CD_TILE;
    j->pts = cd_cl_pack_points(cd_context_pool(j->ctx), j->b->rest_points, j->b->point_count, j->tiles, j->dbl,
                               j->g->center, j->g->kernel_scale, &j->largest_coordinate);
    j->tris = cd_cl_pack_triangles(j->g, j->dbl, j->dbl ? CD_HARD_ELEVATION_DOUBLE : CD_HARD_ELEVATION_FLOAT);
    /* a point within the near-surface distance of the surface passes the elevation test (elevation below tau
     * times the nearest corner's distance) only if it is within that distance / tau of a corner: such pairs are
     * hard too, so that the careful path counts every near point and computes it in double (the float formula
     * had weights at 1e-8 of the diagonal from a corner 1.3e-5 off) */
    const double tau = j->dbl ? CD_HARD_ELEVATION_DOUBLE : CD_HARD_ELEVATION_FLOAT,
                 near_vertex = j->g->near / tau * j->g->kernel_scale;
    j->near_vertex2 = near_vertex * near_vertex;
    j->flags = cd_calloc_array((size_t)j->npad, sizeof *j->flags);
    j->tri_vertices = cd_malloc_array((size_t)nt * 3, sizeof *j->tri_vertices);
    j->near_mark = cd_calloc_array((size_t)j->npad, 1);
    j->chunk = ((int64_t)1 << 25) / ((int64_t)CD_TILE * nt) + 1;
    if (j->chunk < 64) j->chunk = 64;
    if (j->chunk > j->tiles) j->chunk = j->tiles;
    const int64_t cap = j->chunk * CD_TILE * (nt / 8 + 16);
    j->hard_capacity = (int)(cap < (1 << 22) ? cap : (1 << 22));
    j->hard = cd_malloc_array((size_t)j->hard_capacity, sizeof *j->hard);
    if (!j->pts || !j->tris || !j->flags || !j->tri_vertices || !j->near_mark || !j->hard)
        return cd_fail(j->ctx, CD_ERR_MEMORY, "out of memory preparing the bind");
    for (int32_t t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++) j->tri_vertices[3 * t + k] = j->g->tris[t].v[k];
    return CD_OK;
}

/* Kernels, buffers (the weights zero-copy over the binding's), and the bind
 * kernel's fixed arguments. */
static cd_status create_device_objects(bind_job *j, cl_program prog)
{
    cd_context *ctx = j->ctx;
    cl_context context = j->cl->context;
    const int32_t nt = j->g->triangle_count;
    cd_status status = CD_OK;
    cl_int err;
    j->kbind = clCreateKernel(prog, "mvc_bind", &err);
    CD_CL_CHECK(ctx, err, "clCreateKernel(mvc_bind)");
    j->knorm = clCreateKernel(prog, "mvc_normalize", &err);
    CD_CL_CHECK(ctx, err, "clCreateKernel(mvc_normalize)");
    j->mpts = clCreateBuffer(context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (size_t)j->tiles * 3 * CD_TILE * j->rs,
                             j->pts, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(points)");
    j->mtris = clCreateBuffer(context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (size_t)nt * CD_TRI_STRIDE * j->rs,
                              j->tris, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(triangles)");
    j->mverts = clCreateBuffer(context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (size_t)nt * 3 * sizeof(cl_int),
                               j->tri_vertices, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(triangle vertices)");
    j->mw = clCreateBuffer(context, CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR, j->wbytes, j->b->weights, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(weights)");
    cl_int zero = 0;
    j->mcount = clCreateBuffer(context, CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, sizeof(cl_int), &zero, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(hard count)");
    j->mhard = clCreateBuffer(context, CL_MEM_READ_WRITE, (size_t)j->hard_capacity * sizeof(cl_int2), NULL, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(hard pairs)");
    j->mflags = clCreateBuffer(context, CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, (size_t)j->npad * sizeof(cl_int),
                               j->flags, &err);
    CD_CL_CHECK(ctx, err, "clCreateBuffer(flags)");
    cl_int a_nt = nt, a_m = j->g->vertex_count, a_cap = j->hard_capacity;
    CD_CL_SET_ARGS(ctx, j->kbind, "mvc_bind", 0, CD_ARG(j->mpts), CD_ARG(j->mtris), CD_ARG(j->mverts), CD_ARG(a_nt),
                   CD_ARG(a_m), CD_ARG(j->mw));
    CD_CL_SET_ARGS(ctx, j->kbind, "mvc_bind", 7, CD_ARG(j->mcount), CD_ARG(j->mhard), CD_ARG(a_cap), CD_ARG(j->mflags));
    cl_float near_f = (cl_float)j->near_vertex2;
    cl_double near_d = j->near_vertex2;
    if (j->dbl) CD_CL_SET_ARGS(ctx, j->kbind, "mvc_bind", 11, CD_ARG(near_d));
    else CD_CL_SET_ARGS(ctx, j->kbind, "mvc_bind", 11, CD_ARG(near_f));
    CD_CL_SET_ARGS(ctx, j->knorm, "mvc_normalize", 0, CD_ARG(j->mw), CD_ARG(a_m), CD_ARG(j->mflags));
done:
    return status;
}

/* Appends a chunk's hard pairs to the list of all of them. */
static cd_status keep_hard_pairs(bind_job *j, size_t found)
{
    if (j->all_count + found > j->all_cap) {
        size_t cap = (j->all_cap + found) * 2;
        hard_pair *grown = realloc(j->all_hard, cap * sizeof *grown);
        if (!grown) return cd_fail(j->ctx, CD_ERR_MEMORY, "out of memory for the careful pairs");
        j->all_hard = grown;
        j->all_cap = cap;
    }
    memcpy(j->all_hard + j->all_count, j->hard, found * sizeof *j->hard);
    j->all_count += found;
    return CD_OK;
}

/* The bind kernel chunk by chunk, collecting the hard pairs. */
static cd_status run_kernel_chunks(bind_job *j)
{
    cd_context *ctx = j->ctx;
    cl_command_queue q = j->cl->queue;
    cd_status status = CD_OK;
    for (int64_t first = 0; first < j->tiles; first += j->chunk) {
        size_t count = (size_t)(first + j->chunk <= j->tiles ? j->chunk : j->tiles - first);
        cl_int offset = (cl_int)first, zero = 0, found = 0;
        CD_CL_SET_ARGS(ctx, j->kbind, "mvc_bind", 6, CD_ARG(offset));
        CD_CL_CHECK(ctx, clEnqueueWriteBuffer(q, j->mcount, CL_FALSE, 0, sizeof zero, &zero, 0, NULL, NULL),
                    "clEnqueueWriteBuffer(hard count)");
        CD_CL_CHECK(ctx, clEnqueueNDRangeKernel(q, j->kbind, 1, NULL, &count, cd_cl_group_size(j->cl), 0, NULL, NULL),
                    "clEnqueueNDRangeKernel(mvc_bind)");
        CD_CL_CHECK(ctx, clEnqueueReadBuffer(q, j->mcount, CL_TRUE, 0, sizeof found, &found, 0, NULL, NULL),
                    "clEnqueueReadBuffer(hard count)");
        if (found > j->hard_capacity) found = j->hard_capacity;
        if (found > 0) {
            CD_CL_CHECK(
                ctx,
                clEnqueueReadBuffer(q, j->mhard, CL_TRUE, 0, (size_t)found * sizeof(cl_int2), j->hard, 0, NULL, NULL),
                "clEnqueueReadBuffer(hard pairs)");
            if ((status = keep_hard_pairs(j, (size_t)found)) != CD_OK) goto done;
        }
        if (cd_report_progress(ctx, "bind", (double)(first + (int64_t)count) / (double)j->tiles)) {
            status = cd_fail(ctx, CD_ERR_CANCELLED, "bind cancelled");
            goto done;
        }
    }
done:
    return status;
}

/* Marks point p as near the surface, counted once (the point's tile is
 * the calling thread's alone; the count is shared). */
static void mark_near(bind_job *j, int64_t p)
{
    if (j->near_mark[p]) return;
    j->near_mark[p] = 1;
    __atomic_add_fetch(&j->near_count, 1, __ATOMIC_RELAXED);
}

/* The careful path for one hard pair (point, triangle): the near-surface
 * mark, the pair added to the weights (regular_w: cd_mvc_pair_batch's
 * weights of a regular pair, else NULL: cd_mvc_pair in double/quad), or the
 * point flagged for a whole recomputation (on the cage). */
static void careful_pair(bind_job *j, const hard_pair *h, const double *regular_w, int near_plane)
{
    const cd_cage_geometry *g = j->g;
    cd_binding *b = j->b;
    const int32_t p = h->point;
    /* hard pairs include every pair closer than the elevation threshold,
     * so checking them finds every point near the surface (near_plane:
     * the batch's cd_pair_near_plane, which rules most out) */
    if (near_plane && !j->near_mark[p] && cd_pair_near(g, h->tri, b->rest_points + 3 * (size_t)p)) mark_near(j, p);
    if (j->flags[p]) return;
    double w[3];
    const double *x = b->rest_points + 3 * (size_t)p;
    if (regular_w) memcpy(w, regular_w, sizeof w);
    else if (cd_mvc_pair(g, h->tri, x, w) == CD_PAIR_ON_SURFACE) {
        j->flags[p] = 1;
        return;
    }
    /* the kernel's unnormalised weights are in its scaled units (1/length):
     * times 1 / kernel_scale, a power of two (or 0), the same bits as the
     * division */
    for (int k = 0; k < 3; k++) add_weight(b, p, g->tris[h->tri].v[k], w[k] * j->unscale);
}

/* n <= CD_PAIR_BATCH hard pairs: the regular ones' weights at once
 * (cd_mvc_pair_batch, vectorised), then every pair in order as careful_pair
 * takes it (the same sums as one at a time). */
static void careful_pairs(bind_job *j, const hard_pair *pairs, int n)
{
    int32_t tri[CD_PAIR_BATCH];
    int regular[CD_PAIR_BATCH];
    double x[3 * CD_PAIR_BATCH], w[3 * CD_PAIR_BATCH];
    /* every lane set, those past n to pair 0 (the batch leaves them out):
     * the compiler then sees the arrays initialised without zeroing them
     * first, which had been an eighth of this function's time */
    for (int l = 0; l < CD_PAIR_BATCH; l++) {
        const hard_pair *h = &pairs[l < n ? l : 0];
        tri[l] = h->tri;
        memcpy(x + 3 * l, j->b->rest_points + 3 * (size_t)h->point, 3 * sizeof(double));
    }
    cd_mvc_pair_batch(j->g, n, tri, x, j->dbl ? CD_QUAD_ELEVATION : CD_CAREFUL_ELEVATION_SINGLE, w, regular);
    for (int l = 0; l < n; l++)
        careful_pair(j, &pairs[l], regular[l] & CD_PAIR_BATCH_REGULAR ? w + 3 * l : NULL,
                     regular[l] & CD_PAIR_BATCH_NEAR_PLANE);
}

/* A point flagged by the bind (on the cage, or its list overflowed)
 * recomputed whole into its row (row: scratch of the cage's vertex count,
 * NULL if it could not be had: flag 3, reported by the caller). */
static void careful_point(bind_job *j, int64_t p, double *row)
{
    int near = 0;
    if (row) {
        cd_mvc_point(j->g, j->b->rest_points + 3 * p, row, &near);
        set_row(j->b, p, row);
    }
    j->flags[p] = row ? 2 : 3;
    if (!row) __atomic_store_n(&j->careful_out_of_memory, 1, __ATOMIC_RELAXED);
    if (near) mark_near(j, p);
}

/* The careful path for the points of one slice (the tiles t with t %
 * slices == slice: a tile's weights share cache lines, so a slice of points
 * by parity had both threads writing the same lines), after the OpenCL
 * kernel. */
typedef struct {
    bind_job *j;
    int slices;
} careful_arg;

static void careful_slice(void *arg, int slice, int thread)
{
    const careful_arg *a = arg;
    bind_job *j = a->j;
    (void)thread;
    hard_pair batch[CD_PAIR_BATCH];
    int n = 0;
    for (size_t i = 0; i < j->all_count; i++) {
        const int32_t p = j->all_hard[i].point;
        if (p >= j->b->point_count || p / CD_TILE % a->slices != slice) continue;
        batch[n++] = j->all_hard[i];
        if (n == CD_PAIR_BATCH) careful_pairs(j, batch, n), n = 0;
    }
    if (n) careful_pairs(j, batch, n);
    double *row = cd_malloc_array((size_t)j->b->cage_vertex_count, sizeof(double));
    for (int64_t p = 0; p < j->b->point_count; p++)
        if (p / CD_TILE % a->slices == slice && j->flags[p]) careful_point(j, p, row);
    free(row);
}

/* The careful path for a few tiles' hard pairs, called by the host
 * kernel's thread that bound the tiles, while their rows are in cache
 * (before it normalises them): the pairs in full batches across the tiles,
 * then the tiles' flagged points; the tiles' points are this thread's
 * alone. */
static void careful_tiles(void *arg, const int64_t *tiles, int tile_count, const cd_hard_pair *pairs, size_t count)
{
    bind_job *j = arg;
    for (size_t first = 0; first < count; first += CD_PAIR_BATCH)
        careful_pairs(j, pairs + first, count - first < CD_PAIR_BATCH ? (int)(count - first) : CD_PAIR_BATCH);
    double *row = NULL;
    int wanted = 0;
    for (int i = 0; i < tile_count; i++) {
        const int64_t tile = tiles[i];
        const int64_t end = (tile + 1) * CD_TILE < j->b->point_count ? (tile + 1) * CD_TILE : j->b->point_count;
        for (int64_t p = tile * CD_TILE; p < end; p++)
            if (j->flags[p]) {
                if (!wanted) row = cd_malloc_array((size_t)j->b->cage_vertex_count, sizeof(double)), wanted = 1;
                careful_point(j, p, row);
            }
    }
    free(row);
}

/* The careful path on every core over the host's weights and flags (the
 * host kernel ran it tile by tile already: only the counts). */
static cd_status careful_on_host(bind_job *j)
{
    int any = 0;
    if (j->host_isa == CD_HOST_ISA_NONE) {
        any = j->all_count > 0;
        for (int64_t p = 0; p < j->b->point_count && !any; p++) any = j->flags[p] != 0;
    }
    if (any) {
        careful_arg a = {j, cd_host_threads()};
        cd_host_parallel(cd_context_pool(j->ctx), a.slices, careful_slice, &a);
    }
    /* counted as they were marked: a pass over the marks and flags had
     * taken 1 ms of a 40 ms bind (the marks are calloc'd pages never
     * written: each read faults) */
    j->b->near_surface_count += j->near_count;
    return j->careful_out_of_memory ? cd_fail(j->ctx, CD_ERR_MEMORY, "out of memory on the careful path") : CD_OK;
}

/* Reads the flags and maps the weights, runs the careful path on every core,
 * writes them back. */
static cd_status careful_path(bind_job *j)
{
    cd_context *ctx = j->ctx;
    cl_command_queue q = j->cl->queue;
    cd_status status = CD_OK;
    cl_int err;
    CD_CL_CHECK(
        ctx, clEnqueueReadBuffer(q, j->mflags, CL_TRUE, 0, (size_t)j->npad * sizeof(cl_int), j->flags, 0, NULL, NULL),
        "clEnqueueReadBuffer(flags)");
    void *mapped = clEnqueueMapBuffer(q, j->mw, CL_TRUE, CL_MAP_READ | CL_MAP_WRITE, 0, j->wbytes, 0, NULL, NULL, &err);
    CD_CL_CHECK(ctx, err, "clEnqueueMapBuffer(weights)");
    if (mapped != j->b->weights) memcpy(j->b->weights, mapped, j->wbytes);
    status = careful_on_host(j);
    if (mapped != j->b->weights) memcpy(mapped, j->b->weights, j->wbytes);
    CD_CL_CHECK(ctx, clEnqueueUnmapMemObject(q, j->mw, mapped, 0, NULL, NULL), "clEnqueueUnmapMemObject(weights)");
done:
    return status;
}

static void free_host_plan(void *plan) { cd_host_bind_plan_destroy(plan); }

/* The host kernel chunk by chunk (progress and cancellation on the calling
 * thread between chunks), the careful path a few tiles at a time inside it
 * (careful_tiles). */
static cd_status run_host_chunks(bind_job *j)
{
    /* made once for the geometry (a streamed bind's 30-odd tiles of Igea
     * in the 11,264-triangle cage made it 2-4 ms each) */
    cd_geometry_cache *cache = j->g->cache;
    if (!cache->host_plan) {
        cache->host_plan = cd_host_bind_plan_create(j->tris, j->tri_vertices, j->g->triangle_count);
        cache->free_host_plan = free_host_plan;
    }
    cd_host_bind_plan *plan = cache->host_plan;
    if (!plan) return cd_fail_alloc(j->ctx, "the host bind's plan of the cage", (size_t)j->g->triangle_count, 64);
    cd_host_bind_job hj = {
        plan,          j->pts, j->g->vertex_count,      j->b->point_count,     j->b->weights, j->flags, j->final_flags,
        careful_tiles, j,      cd_context_pool(j->ctx), (float)j->near_vertex2};
    cd_host_bind_stats stats = {0, 0};
    cd_status status = CD_OK;
    for (int64_t first = 0; first < j->tiles && status == CD_OK; first += j->chunk) {
        const int64_t count = first + j->chunk <= j->tiles ? j->chunk : j->tiles - first;
        if (cd_host_bind_tiles(&hj, j->host_isa, first, count, &stats))
            status = cd_fail(j->ctx, CD_ERR_MEMORY, "out of memory for the host bind's working rows (96 KB a thread)");
        else if (cd_report_progress(j->ctx, "bind", (double)(first + count) / (double)j->tiles))
            status = cd_fail(j->ctx, CD_ERR_CANCELLED, "bind cancelled");
    }
    j->careful_pairs = stats.careful_pairs;
    j->careful_seconds = stats.careful_seconds;
    return status;
}

/* The host kernel normalised every tile as it bound it: its flags. */
static cd_status normalize_on_host(bind_job *j)
{
    int32_t *careful_flags = j->flags; /* read by careful_on_host: done with */
    j->flags = j->final_flags;
    j->final_flags = careful_flags;
    return CD_OK;
}

/* The host kernels run where the device is this CPU on host memory, the
 * binding is single precision, the CPU has a variant and the coordinates
 * keep the reciprocals in range. */
static cd_host_isa host_kernel_isa(const bind_job *j)
{
    if (j->dbl || !j->cl->host_kernels || j->tiles > INT32_MAX || j->g->vertex_count > INT32_MAX / CD_TILE)
        return CD_HOST_ISA_NONE;
    const cd_host_isa isa = cd_host_bind_isa();
    if (isa == CD_HOST_ISA_NONE) return isa;
    const float *t = j->tris;
    if (!(j->largest_coordinate <= CD_HOST_BIND_MAX_COORDINATE)) return CD_HOST_ISA_NONE; /* found by the packing */
    for (size_t i = 0; isa != CD_HOST_ISA_NONE && i < (size_t)j->g->triangle_count * CD_TRI_STRIDE; i++)
        if (i % CD_TRI_STRIDE < 9 && !(fabsf(t[i]) <= CD_HOST_BIND_MAX_COORDINATE)) return CD_HOST_ISA_NONE;
    return isa;
}

/* The normalisation kernel (points flagged 2 are already normalised); the
 * weights and flags back on the host. */
static cd_status normalize_weights(bind_job *j)
{
    cd_context *ctx = j->ctx;
    cl_command_queue q = j->cl->queue;
    cd_status status = CD_OK;
    cl_int err;
    const size_t flag_bytes = (size_t)j->npad * sizeof(cl_int);
    CD_CL_CHECK(ctx, clEnqueueWriteBuffer(q, j->mflags, CL_TRUE, 0, flag_bytes, j->flags, 0, NULL, NULL),
                "clEnqueueWriteBuffer(flags)");
    size_t gsize = (size_t)j->tiles;
    CD_CL_CHECK(ctx, clEnqueueNDRangeKernel(q, j->knorm, 1, NULL, &gsize, cd_cl_group_size(j->cl), 0, NULL, NULL),
                "clEnqueueNDRangeKernel(mvc_normalize)");
    CD_CL_CHECK(ctx, clEnqueueReadBuffer(q, j->mflags, CL_TRUE, 0, flag_bytes, j->flags, 0, NULL, NULL),
                "clEnqueueReadBuffer(flags)");
    void *mapped = clEnqueueMapBuffer(q, j->mw, CL_TRUE, CL_MAP_READ, 0, j->wbytes, 0, NULL, NULL, &err);
    CD_CL_CHECK(ctx, err, "clEnqueueMapBuffer(weights)");
    if (mapped != j->b->weights) memcpy(j->b->weights, mapped, j->wbytes);
    CD_CL_CHECK(ctx, clEnqueueUnmapMemObject(q, j->mw, mapped, 0, NULL, NULL), "clEnqueueUnmapMemObject(weights)");
    CD_CL_CHECK(ctx, clFinish(q), "clFinish");
done:
    return status;
}

/* The points flagged 4, a slice of them on each thread. */
typedef struct {
    bind_job *j;
    const int64_t *points;
    int64_t count;
    int slices;
    int out_of_memory;
} recompute_job;

static void recompute_slice(void *arg, int index, int thread)
{
    recompute_job *r = arg;
    (void)thread;
    const cd_cage_geometry *g = r->j->g;
    double *row = cd_malloc_array((size_t)g->vertex_count, sizeof *row);
    if (!row) {
        __atomic_store_n(&r->out_of_memory, 1, __ATOMIC_RELAXED);
        return;
    }
    for (int64_t k = r->count * index / r->slices; k < r->count * (index + 1) / r->slices; k++) {
        cd_mvc_point_batched(g, r->j->b->rest_points + 3 * r->points[k], CD_CAREFUL_ELEVATION_SINGLE, row);
        set_row(r->j->b, r->points[k], row);
    }
    free(row);
}

/* Ill-conditioned normalisations (points outside the cage, CD_CANCEL_RATIO)
 * recomputed with the reference on every thread; the padding lanes zeroed so
 * saved files are deterministic. */
static cd_status finish_weights(bind_job *j)
{
    cd_binding *b = j->b;
    const int32_t m = j->g->vertex_count;
    int64_t recomputed = 0;
    if (j->far_outside_count) {
        int64_t *points = cd_malloc_array((size_t)j->far_outside_count, sizeof *points);
        if (!points) return cd_fail_alloc(j->ctx, "the list of points to recompute", (size_t)j->far_outside_count, 8);
        for (int64_t p = 0; p < b->point_count && recomputed < j->far_outside_count; p++)
            if (j->flags[p] & CD_FLAG_RECOMPUTE) points[recomputed++] = p;
        recompute_job r = {j, points, recomputed, (int)(recomputed < 256 ? 1 : 64), 0};
        cd_host_parallel(cd_context_pool(j->ctx), r.slices, recompute_slice, &r);
        free(points);
        if (r.out_of_memory) return cd_fail_alloc(j->ctx, "a row of weights", (size_t)m, sizeof(double));
    }
    if (recomputed)
        cd_log(j->ctx, CD_LOG_INFO, "bind: %lld points outside the cage recomputed in double", (long long)recomputed);
    for (int64_t p = b->point_count; p < j->npad; p++)
        for (int32_t v = 0; v < m; v++) {
            size_t k = cd_weight_index(p, v, m);
            if (j->dbl) ((double *)b->weights)[k] = 0;
            else ((float *)b->weights)[k] = 0;
        }
    cd_log(j->ctx, CD_LOG_INFO, "bind: %lld of %lld pairs took the careful path",
           (long long)j->all_count + (long long)j->careful_pairs, (long long)b->point_count * j->g->triangle_count);
    return CD_OK;
}

/* From the final flags, in slices on the context's threads: each point's
 * side of the cage where the weights' sum tells it (outside.c; where the
 * array could not be had, the winding number decides), the points
 * recomputed whole (2: on the cage, 4: far outside) and those still to be
 * (4, finish_weights).  The side array is fresh memory: its page faults,
 * on one thread with the counts, had taken 0.6-0.8 ms of a 35 ms bind. */
#define SUMMARY_SLICE ((int64_t)1 << 16)

/* One pass, branch-free, in blocks the compiler vectorises at -O3 (at -O2
 * two scalar passes had taken 0.6 ms of dragon-44's 22 ms bind). */
#if defined(__GNUC__) && !defined(__clang__)
#define VECTORISED __attribute__((optimize("O3")))
#else
#define VECTORISED
#endif
VECTORISED static void summarize_slice(void *arg, int slice, int thread)
{
    bind_job *j = arg;
    (void)thread;
    const int64_t first = (int64_t)slice * SUMMARY_SLICE, n = j->b->point_count;
    const int64_t end = first + SUMMARY_SLICE < n ? first + SUMMARY_SLICE : n;
    const int32_t *restrict flags = j->flags;
    unsigned char *restrict side = j->b->side;
    int32_t recomputed = 0, far = 0; /* a slice's counts fit */
    if (side)
        for (int64_t p = first; p < end; p++) {
            const int32_t f = flags[p];
            recomputed += (f == 2) | ((f & CD_FLAG_RECOMPUTE) != 0);
            far += (f & CD_FLAG_RECOMPUTE) != 0;
            side[p] = (unsigned char)(f == 0 || f == CD_FLAG_RECOMPUTE_INSIDE                       ? CD_SIDE_INSIDE
                                      : f == CD_FLAG_SIDE_OUTSIDE || f == CD_FLAG_RECOMPUTE_OUTSIDE ? CD_SIDE_OUTSIDE
                                                                                                    : CD_SIDE_UNKNOWN);
        }
    else
        for (int64_t p = first; p < end; p++) {
            const int32_t f = flags[p];
            recomputed += (f == 2) | ((f & CD_FLAG_RECOMPUTE) != 0);
            far += (f & CD_FLAG_RECOMPUTE) != 0;
        }
    if (recomputed) __atomic_add_fetch(&j->b->timings.recomputed_points, (int64_t)recomputed, __ATOMIC_RELAXED);
    if (far) __atomic_add_fetch(&j->far_outside_count, (int64_t)far, __ATOMIC_RELAXED);
}
#undef VECTORISED

static void summarize_points(bind_job *j)
{
    j->b->side = cd_malloc_array((size_t)j->b->point_count, 1);
    const int64_t slices = (j->b->point_count + SUMMARY_SLICE - 1) / SUMMARY_SLICE; /* n < 2^31: an int */
    cd_host_parallel(cd_context_pool(j->ctx), (int)slices, summarize_slice, j);     /* one slice: no thread */
}

static void release_job(bind_job *j, cd_status status)
{
    if (j->kbind) clReleaseKernel(j->kbind);
    if (j->knorm) clReleaseKernel(j->knorm);
    cl_mem mems[] = {j->mpts, j->mtris, j->mverts, j->mw, j->mcount, j->mhard, j->mflags};
    for (size_t i = 0; i < sizeof mems / sizeof *mems; i++)
        if (mems[i]) clReleaseMemObject(mems[i]);
    if (status != CD_OK && j->cl) clFinish(j->cl->queue);
    free(j->pts);
    free(j->tris);
    free(j->flags);
    free(j->tri_vertices);
    free(j->hard);
    free(j->all_hard);
    free(j->near_mark);
    free(j->final_flags);
}

/* The kernels: on the device, or the host kernels (host_kernel_isa). */
static cd_status run_kernels(bind_job *j, cl_program prog)
{
    cd_status status = prepare_inputs(j);
    if (status != CD_OK) return status;
    j->host_isa = host_kernel_isa(j);
    if (j->host_isa == CD_HOST_ISA_NONE) {
        if ((status = create_device_objects(j, prog)) == CD_OK) status = run_kernel_chunks(j);
        return status;
    }
    cd_log(j->ctx, CD_LOG_INFO, "bind: host kernel (%s) on %d threads", cd_host_isa_name(j->host_isa),
           cd_host_threads());
    j->final_flags = cd_malloc_array((size_t)j->npad, sizeof *j->final_flags);
    if (!j->final_flags) return cd_fail_alloc(j->ctx, "the host bind's flags", (size_t)j->npad, sizeof *j->final_flags);
    return run_host_chunks(j);
}

cd_status cd_bind_opencl(cd_context *ctx, const cd_cage_geometry *g, cd_binding *b)
{
    bind_job j;
    memset(&j, 0, sizeof j);
    j.ctx = ctx;
    j.g = g;
    j.b = b;
    j.unscale = 1.0 / g->kernel_scale;
    j.dbl = b->precision == CD_PRECISION_DOUBLE;
    j.rs = j.dbl ? sizeof(double) : sizeof(float);
    j.wbytes = (size_t)cd_binding_bytes(b->point_count, g->vertex_count, b->precision);
    cl_program prog;
    cd_status status = cd_cl_program(ctx, j.dbl, &prog);
    if (status != CD_OK) return status;
    j.cl = ctx->cl;
    const double started = cd_now(); /* step times for cd_binding_timings (binding.c adds them up) */
    status = run_kernels(&j, prog);
    const int host = j.host_isa != CD_HOST_ISA_NONE;
    const double kernel_done = cd_now();
    if (status == CD_OK) status = host ? careful_on_host(&j) : careful_path(&j);
    const double careful_done = cd_now();
    if (status == CD_OK && (status = host ? normalize_on_host(&j) : normalize_weights(&j)) == CD_OK) {
        summarize_points(&j);
        status = finish_weights(&j);
    }
    b->timings.kernel = kernel_done - started - j.careful_seconds;
    b->timings.careful = careful_done - kernel_done + j.careful_seconds;
    b->timings.careful_pairs = (int64_t)j.all_count + j.careful_pairs;
    release_job(&j, status);
    return status;
}
