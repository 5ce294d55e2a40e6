/* Handle-space bindings.  With a linear cage solver (Laplacian least
 * squares, penalty or exact, uniform or cotan) the deformed cage is affine in
 * the handle targets, P*(u) = P0 + R (u - u0), so the model is too:
 * V*(u) = B + W R (u - u0) with B = V + W (P0 - P).  The binding keeps B and
 * W R (points x handle coordinates), computed streamed (tile by tile, never
 * W whole); a pose then costs points x handle coordinates.  When the
 * responses separate per coordinate (the Laplacian's one matrix for x, y and
 * z), one field per handle suffices. */
#include "bind/handle_binding.h"
#include "bind/binding.h"
#include <inttypes.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

cd_status cd_handle_binding_alloc_arrays(cd_context *ctx, cd_handle_binding *hb)
{
    size_t n = (size_t)hb->point_count, m = (size_t)hb->cage_vertex_count, h = (size_t)hb->handle_count;
    hb->handles = cd_malloc_array(h, sizeof(int32_t));
    hb->rest_targets = cd_malloc_array(h * 3, sizeof(double));
    hb->rest_cage = cd_malloc_array(m * 3, sizeof(double));
    hb->cage_triangles = cd_malloc_array((size_t)hb->cage_triangle_count * 3, sizeof(int32_t));
    hb->rest_points = cd_malloc_array(n * 3, sizeof(double));
    hb->base = cd_malloc_array(n * 3, sizeof(double));
    hb->response = cd_malloc_array(n * (size_t)hb->field_count, sizeof(float));
    if (!hb->handles || !hb->rest_targets || !hb->rest_cage || !hb->cage_triangles || !hb->rest_points || !hb->base ||
        !hb->response)
        return cd_fail(ctx, CD_ERR_MEMORY, "out of memory for a handle-space binding (%.1f MiB of responses)",
                       (double)n * (double)hb->field_count * 4 / 1048576.0);
    return CD_OK;
}

void cd_handle_binding_destroy(cd_handle_binding *hb)
{
    if (!hb) return;
    free(hb->handles);
    free(hb->rest_targets);
    free(hb->rest_cage);
    free(hb->cage_triangles);
    free(hb->rest_points);
    free(hb->base);
    free(hb->response);
    free(hb->model_triangles);
    free(hb);
}

/* The cage's response to each handle coordinate: R (3 h x m x 3), p0 and the step. */
static cd_status solve_responses(cd_context *ctx, cd_solver *solver, const cd_handle_binding *hb, double *R, double *p0,
                                 double step)
{
    size_t mv = 3 * (size_t)hb->cage_vertex_count, h3 = 3 * (size_t)hb->handle_count;
    double *u = cd_malloc_array(h3, sizeof(double));
    if (!u) return cd_fail_alloc(ctx, "the handle targets", h3, sizeof(double));
    cd_status st = cd_solver_solve(ctx, solver, hb->rest_targets, h3, p0, mv);
    for (size_t k = 0; k < h3 && st == CD_OK; k++) {
        memcpy(u, hb->rest_targets, sizeof(double) * h3);
        u[k] += step;
        double *r = R + k * mv;
        st = cd_solver_solve(ctx, solver, u, h3, r, mv);
        for (size_t i = 0; i < mv && st == CD_OK; i++) r[i] = (r[i] - p0[i]) / step;
    }
    free(u);
    return st;
}

/* Separable: handle h's x response moves x only, and its y and z responses are the same field. */
static int responses_separable(const double *R, int32_t nh, int32_t m)
{
    size_t mv = 3 * (size_t)m;
    for (int32_t h = 0; h < nh; h++) {
        const double *rx = R + (size_t)(3 * h) * mv, *ry = rx + mv, *rz = ry + mv;
        double scale = 0;
        for (int32_t i = 0; i < m; i++) scale = fmax(scale, fabs(rx[3 * i]));
        double tol = 1e-9 * (scale + 1e-300);
        for (int32_t i = 0; i < m; i++)
            if (fabs(rx[3 * i + 1]) > tol || fabs(rx[3 * i + 2]) > tol || fabs(ry[3 * i]) > tol ||
                fabs(ry[3 * i + 2]) > tol || fabs(rz[3 * i]) > tol || fabs(rz[3 * i + 1]) > tol ||
                fabs(ry[3 * i + 1] - rx[3 * i]) > tol || fabs(rz[3 * i + 2] - rx[3 * i]) > tol)
                return 0;
    }
    return 1;
}

typedef struct response_sink {
    cd_handle_binding *hb;
    const int32_t *coordinate; /* per response cage after the first: the handle coordinate */
    double step;
} response_sink;

/* Streamed positions for the response cages: frame 0 is the base, frame j the cage moved along coordinate
 * j's response. */
static int store_block(void *user, const cd_stream_block *b)
{
    response_sink *s = user;
    cd_handle_binding *hb = s->hb;
    const size_t fc = (size_t)hb->field_count;
    for (int32_t f = 0; f < b->frame_count; f++) {
        int32_t j = b->first_frame + f;
        const double *pos = b->positions_d + (size_t)f * 3 * (size_t)b->point_count;
        for (int64_t q = 0; q < b->point_count; q++) {
            size_t p = (size_t)(b->first_point + q);
            const double *x = pos + 3 * q, *v = hb->rest_points + 3 * p;
            if (j == 0) {
                memcpy(hb->base + 3 * p, x, sizeof(double) * 3);
                continue;
            }
            int32_t k = s->coordinate[j];
            if (hb->layout == CD_HANDLE_LAYOUT_SEPARABLE)
                hb->response[p * fc + (size_t)(k / 3)] = (float)((x[0] - v[0]) / s->step);
            else
                for (int c = 0; c < 3; c++)
                    hb->response[p * fc + (size_t)k * 3 + (size_t)c] = (float)((x[c] - v[c]) / s->step);
        }
    }
    return 0;
}

/* The response cages, then the model's positions for them, streamed. */
static cd_status model_responses(cd_context *ctx, const cd_cage *cage, cd_handle_binding *hb, const double *R,
                                 const double *p0, double step)
{
    const size_t mv = 3 * (size_t)hb->cage_vertex_count;
    int32_t frames = 1 + (hb->layout == CD_HANDLE_LAYOUT_SEPARABLE ? hb->handle_count : 3 * hb->handle_count);
    double *cages = cd_malloc_array(mv * (size_t)frames, sizeof(double));
    int32_t *coordinate = cd_malloc_array((size_t)frames, sizeof(int32_t));
    if (!cages || !coordinate) {
        free(cages);
        free(coordinate);
        return cd_fail(ctx, CD_ERR_MEMORY, "out of memory for %d response cages", frames);
    }
    memcpy(cages, p0, sizeof(double) * mv);
    int32_t j = 1;
    for (int32_t k = 0; k < 3 * hb->handle_count; k++) {
        if (hb->layout == CD_HANDLE_LAYOUT_SEPARABLE && k % 3) continue;
        coordinate[j] = k;
        for (size_t i = 0; i < mv; i++) cages[(size_t)j * mv + i] = hb->rest_cage[i] + step * R[(size_t)k * mv + i];
        j++;
    }
    response_sink sink = {hb, coordinate, step};
    cd_status st = cd_evaluate_streamed(ctx, cage, hb->rest_points, hb->point_count, frames, cages, mv * (size_t)frames,
                                        1, store_block, &sink);
    free(cages);
    free(coordinate);
    return st;
}

static cd_status check_bind_arguments(cd_context *ctx, const cd_cage *cage, const double *points, int64_t n,
                                      const int32_t *handles, int64_t h, const cd_solver_options *options)
{
    if (!ctx || !cage || !points || !handles)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_bind_handles: NULL context, cage, points or handles");
    if (n < 1) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_bind_handles: point count %" PRId64 " < 1", n);
    if (h < 1 || h > cage->vertex_count)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_bind_handles: %" PRId64 " handles for a cage of %lld vertices", h,
                       (long long)cage->vertex_count);
    if (options && options->method != CD_METHOD_LAPLACIAN)
        return cd_fail(ctx, CD_ERR_ARGUMENT,
                       "handle-space bindings need the linear (Laplacian) cage solver: ARAP is not affine in the "
                       "handle targets, so no fixed response exists (bind the weights instead and deform per pose)");
    return CD_OK;
}

static cd_status fill_header(cd_context *ctx, const cd_cage *cage, const double *points, int64_t n,
                             const int32_t *handles, int32_t h, const cd_solver_options *o, cd_handle_binding *hb)
{
    hb->point_count = n;
    hb->cage_vertex_count = cage->vertex_count;
    hb->cage_triangle_count = cage->triangle_count;
    hb->handle_count = h;
    hb->laplacian = o->laplacian;
    hb->exact = o->exact != 0;
    hb->weight = o->weight;
    hb->layout = CD_HANDLE_LAYOUT_GENERAL;
    hb->field_count = 9 * h; /* the most; shrunk below when separable */
    cd_status st = cd_handle_binding_alloc_arrays(ctx, hb);
    if (st != CD_OK) return st;
    memcpy(hb->handles, handles, sizeof(int32_t) * (size_t)h);
    memcpy(hb->rest_cage, cage->vertices, sizeof(double) * 3 * (size_t)cage->vertex_count);
    memcpy(hb->cage_triangles, cage->triangles, sizeof(int32_t) * 3 * (size_t)cage->triangle_count);
    memcpy(hb->rest_points, points, sizeof(double) * 3 * (size_t)n);
    for (int32_t i = 0; i < h; i++)
        memcpy(hb->rest_targets + 3 * i, cage->vertices + 3 * (size_t)handles[i], sizeof(double) * 3);
    return CD_OK;
}

cd_status cd_bind_handles(cd_context *ctx, const cd_cage *cage, const double *points, int64_t point_count,
                          const int32_t *handles, int64_t handle_count, const cd_solver_options *options,
                          cd_handle_binding **out)
{
    if (!out) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_bind_handles: out is NULL");
    *out = NULL;
    cd_status st = check_bind_arguments(ctx, cage, points, point_count, handles, handle_count, options);
    if (st != CD_OK) return st;
    cd_solver_options o;
    cd_solver_options_init(&o);
    if (options) o = *options;
    cd_solver *solver = NULL;
    st = cd_solver_create(ctx, cage, handles, handle_count, &o, &solver); /* checks the handle set */
    if (st != CD_OK) return st;
    cd_handle_binding *hb = calloc(1, sizeof *hb);
    size_t mv = 3 * (size_t)cage->vertex_count;
    double *R = cd_malloc_array(mv * 3 * (size_t)handle_count, sizeof(double));
    double *p0 = cd_malloc_array(mv, sizeof(double));
    if (!hb || !R || !p0)
        st = cd_fail_alloc(ctx, "the cage responses to the handles", mv * 3 * (size_t)handle_count, sizeof(double));
    if (st == CD_OK) st = fill_header(ctx, cage, points, point_count, handles, (int32_t)handle_count, &o, hb);
    if (st == CD_OK) st = solve_responses(ctx, solver, hb, R, p0, cage->diagonal);
    if (st == CD_OK && responses_separable(R, (int32_t)handle_count, (int32_t)cage->vertex_count)) {
        hb->layout = CD_HANDLE_LAYOUT_SEPARABLE;
        hb->field_count = (int32_t)handle_count;
    }
    if (st == CD_OK) st = model_responses(ctx, cage, hb, R, p0, cage->diagonal);
    free(R);
    free(p0);
    cd_solver_destroy(solver);
    if (st != CD_OK) {
        cd_handle_binding_destroy(hb);
        return st;
    }
    *out = hb;
    return CD_OK;
}

int64_t cd_handle_binding_point_count(const cd_handle_binding *hb) { return hb ? hb->point_count : 0; }
int64_t cd_handle_binding_handle_count(const cd_handle_binding *hb) { return hb ? hb->handle_count : 0; }
const int32_t *cd_handle_binding_handles(const cd_handle_binding *hb) { return hb ? hb->handles : NULL; }
int64_t cd_handle_binding_cage_vertex_count(const cd_handle_binding *hb) { return hb ? hb->cage_vertex_count : 0; }
int64_t cd_handle_binding_cage_triangle_count(const cd_handle_binding *hb) { return hb ? hb->cage_triangle_count : 0; }
const double *cd_handle_binding_rest_cage(const cd_handle_binding *hb) { return hb ? hb->rest_cage : NULL; }
const int32_t *cd_handle_binding_cage_triangles(const cd_handle_binding *hb) { return hb ? hb->cage_triangles : NULL; }
const double *cd_handle_binding_rest_points(const cd_handle_binding *hb) { return hb ? hb->rest_points : NULL; }

void cd_handle_binding_solver(const cd_handle_binding *hb, cd_solver_options *options)
{
    if (!options) return;
    cd_solver_options_init(options);
    if (!hb) return;
    options->laplacian = hb->laplacian;
    options->exact = hb->exact;
    options->weight = hb->weight;
}

int cd_handle_binding_separable(const cd_handle_binding *hb) { return hb && hb->layout == CD_HANDLE_LAYOUT_SEPARABLE; }

const float *cd_handle_binding_responses(const cd_handle_binding *hb, const double **base)
{
    if (base) *base = hb ? hb->base : NULL;
    return hb ? hb->response : NULL;
}

cd_status cd_handle_binding_set_triangles(cd_context *ctx, cd_handle_binding *hb, const int32_t *tris, int64_t count)
{
    if (!hb) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_handle_binding_set_triangles: bad argument");
    return cd_model_triangles_replace(ctx, "cd_handle_binding_set_triangles", tris, count, hb->point_count,
                                      &hb->model_triangles, &hb->model_triangle_count);
}

const int32_t *cd_handle_binding_triangles(const cd_handle_binding *hb, int64_t *count)
{
    if (count) *count = hb ? hb->model_triangle_count : 0;
    return hb ? hb->model_triangles : NULL;
}
