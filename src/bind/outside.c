/* Which bound points lie outside the cage, as cd_cage_winding counts them
 * (winding number below 0.5, and not within the near distance of the
 * surface), at a fraction of its cost: the bind already knows the side of
 * most points.
 *
 * Why the weights' sum tells the side.  The unnormalised MVC weights of a
 * triangle's corners are w_k = integral over the triangle of b_k h / r^4
 * (b_k barycentric, h the signed distance of x to the plane, r = |p - x|),
 * so their sum over the whole cage is S = integral over the unit sphere,
 * along every ray from x, of sum_j s_j / r_j, where the ray crosses the
 * surface at distances r_1 < r_2 < ... with signs s_j = +1 leaving, -1
 * entering.  Summing by parts, sum_j s_j / r_j = sum_j W_j (1/r_j -
 * 1/r_(j+1)) with W_j = w(x) - w(after crossing j) (w the winding number,
 * 1/r beyond the last crossing 0).  Where the winding number is 0 or 1
 * everywhere (one connected, outward, embedded surface), W_j >= 0 for x
 * inside and <= 0 outside, and not all 0: S > 0 inside, S < 0 outside (the
 * kernel's weights carry the mean vector's factor -1/2: its sums are
 * negative inside).  The normalising kernel flags the points whose sum has
 * its sign beyond doubt (|S| >= sum |w| / 8; kernels/mvc.cl); only the
 * other points, all points of a cage that is not one embedded surface, and
 * bindings read from files get a winding number.  Points the sum calls
 * outside are checked for the near distance exactly as cd_cage_winding
 * does. */
#include "autocage/autocage.h"
#include "bind/binding.h"
#include <stdlib.h>
#include <string.h>

/* One connected component (vertices linked by triangles). */
static int connected(const cd_binding *b)
{
    int32_t n = b->cage_vertex_count, *parent = cd_malloc_array((size_t)n, sizeof *parent);
    if (!parent) return 0;
    for (int32_t i = 0; i < n; i++) parent[i] = i;
    for (int32_t t = 0; t < b->cage_triangle_count; t++)
        for (int k = 1; k < 3; k++) {
            int32_t a = b->cage_triangles[3 * t], c = b->cage_triangles[3 * t + k];
            while (parent[a] != a) a = parent[a] = parent[parent[a]];
            while (parent[c] != c) c = parent[c] = parent[parent[c]];
            if (a != c) parent[a < c ? c : a] = a < c ? a : c;
        }
    int roots = 0;
    for (int32_t i = 0; i < n; i++) roots += parent[i] == i;
    free(parent);
    return roots == 1;
}

/* Winding number 0 or 1 everywhere: one connected surface (outward: the
 * bound cage is oriented) that does not touch itself.  The self-intersection
 * test is conservative: triangles closer than the near distance count. */
int cd_cage_winding_zero_or_one(const cd_binding *b, const cd_cage_geometry *g)
{
    if (!connected(b)) return 0;
    return ac_self_intersections(b->rest_cage, b->cage_vertex_count, b->cage_triangles, b->cage_triangle_count,
                                 g->near) == 0;
}

static int near_surface(const cd_cage_geometry *g, const double *x)
{
    for (int32_t t = 0; t < g->triangle_count; t++)
        if (cd_pair_near(g, t, x)) return 1;
    return 0;
}

/* Winding numbers of the listed points with the context's backend. */
static cd_status winding_of(cd_context *ctx, const cd_cage_geometry *g, const cd_binding *b, const int64_t *list,
                            int64_t count, double *w)
{
    if (count == 0) return CD_OK;
    double *pts = cd_malloc_array((size_t)count * 3, sizeof *pts);
    if (!pts) return cd_fail(ctx, CD_ERR_MEMORY, "out of memory for the outside test");
    for (int64_t i = 0; i < count; i++) memcpy(pts + 3 * i, b->rest_points + 3 * list[i], 3 * sizeof(double));
    cd_status st = CD_OK;
    if (ctx->options.backend == CD_BACKEND_OPENCL) st = cd_winding_opencl(ctx, g, pts, count, w);
    else
        for (int64_t i = 0; i < count; i++) w[i] = cd_winding_point(g, pts + 3 * i);
    free(pts);
    return st;
}

cd_status cd_outside_of(cd_context *ctx, const cd_binding *b, const cd_cage_geometry *g, int zero_or_one,
                        int64_t *outside_count, int64_t *winding_count, unsigned char *outside)
{
    const int64_t n = b->point_count;
    const int sides_known = b->side && zero_or_one;
    int64_t *list = cd_malloc_array((size_t)n, sizeof *list), count = 0, found = 0;
    double *w = cd_malloc_array((size_t)n, sizeof *w);
    cd_status st = CD_OK;
    if (!list || !w) {
        st = cd_fail(ctx, CD_ERR_MEMORY, "out of memory for the outside test");
        goto done;
    }
    for (int64_t p = 0; p < n; p++)
        if (!sides_known || b->side[p] == CD_SIDE_UNKNOWN) list[count++] = p;
    st = winding_of(ctx, g, b, list, count, w);
    if (st != CD_OK) goto done;
    for (int64_t p = 0, next = 0; p < n; p++) {
        int below_half; /* winding number below 0.5 */
        if (next < count && list[next] == p) below_half = w[next++] < 0.5;
        else below_half = b->side[p] == CD_SIDE_OUTSIDE;
        /* points on the surface (winding 1/2 on a face, less at edges and corners) are not outside */
        int out = below_half && !near_surface(g, b->rest_points + 3 * p);
        found += out;
        if (outside) outside[p] = (unsigned char)out;
    }
    *outside_count = found;
    if (winding_count) *winding_count = count;
done:
    free(list);
    free(w);
    return st;
}

cd_status cd_binding_outside(cd_context *ctx, const cd_binding *b, int64_t *outside_count, int64_t *winding_count,
                             unsigned char *outside, size_t outside_capacity)
{
    if (!ctx || !b || !outside_count)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_outside: NULL context, binding or outside_count");
    if (outside && outside_capacity < (size_t)b->point_count)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_outside: outside holds %zu flags, %lld needed",
                       outside_capacity, (long long)b->point_count);
    cd_cage_geometry g;
    cd_status st = cd_geometry_build(ctx, b->rest_cage, b->cage_vertex_count, b->cage_triangles, b->cage_triangle_count,
                                     &g);
    if (st != CD_OK) return st;
    st = cd_outside_of(ctx, b, &g, b->side && cd_cage_winding_zero_or_one(b, &g), outside_count, winding_count,
                       outside);
    cd_geometry_free(&g);
    return st;
}
