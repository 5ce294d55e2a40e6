/* Cage validation (closed, edge-manifold, consistently oriented, no
 * degenerate or duplicate triangles), orientation fix, winding numbers. */
#include "bind/binding.h"
#include <assert.h>
#include <inttypes.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    int32_t lo, hi, tri, forward;
} half_edge;

static int cmp_edge(const void *a, const void *b)
{
    const half_edge *x = a, *y = b;
    if (x->lo != y->lo) return x->lo < y->lo ? -1 : 1;
    if (x->hi != y->hi) return x->hi < y->hi ? -1 : 1;
    return x->tri < y->tri ? -1 : x->tri > y->tri;
}

typedef struct {
    int32_t v[3], tri;
} sorted_tri;

static int cmp_tri(const void *a, const void *b)
{
    const sorted_tri *x = a, *y = b;
    for (int k = 0; k < 3; k++)
        if (x->v[k] != y->v[k]) return x->v[k] < y->v[k] ? -1 : 1;
    return x->tri < y->tri ? -1 : x->tri > y->tri;
}

/* Checks topology; the message names the first offending edge, triangle or
 * vertex (0-based, as every library message). */
static cd_status check_topology(cd_context *ctx, const int32_t *tris, int32_t nt, int32_t nv)
{
    cd_status st = CD_OK;
    half_edge *edges = cd_malloc_array((size_t)nt * 3, sizeof *edges);
    sorted_tri *st3 = cd_malloc_array((size_t)nt, sizeof *st3);
    char *used = cd_calloc_array((size_t)nv, 1);
    if (!edges || !st3 || !used) {
        st = cd_fail_alloc(ctx, "the cage check's edge list", (size_t)nt * 3, sizeof *edges);
        goto done;
    }
    for (int32_t t = 0; t < nt; t++) {
        for (int k = 0; k < 3; k++) {
            int32_t a = tris[3 * t + k], b = tris[3 * t + (k + 1) % 3];
            edges[3 * t + k] = (half_edge){a < b ? a : b, a < b ? b : a, t, a < b};
            used[a] = 1;
        }
        int32_t v[3] = {tris[3 * t], tris[3 * t + 1], tris[3 * t + 2]};
        for (int i = 0; i < 2; i++)
            for (int j = 0; j < 2 - i; j++)
                if (v[j] > v[j + 1]) {
                    int32_t s = v[j];
                    v[j] = v[j + 1];
                    v[j + 1] = s;
                }
        st3[t] = (sorted_tri){{v[0], v[1], v[2]}, t};
    }
    qsort(st3, (size_t)nt, sizeof *st3, cmp_tri);
    for (int32_t i = 1; i < nt; i++)
        if (!memcmp(st3[i].v, st3[i - 1].v, sizeof st3[i].v)) {
            int32_t a = st3[i - 1].tri < st3[i].tri ? st3[i - 1].tri : st3[i].tri;
            int32_t b = st3[i - 1].tri < st3[i].tri ? st3[i].tri : st3[i - 1].tri;
            st = cd_fail(ctx, CD_ERR_INPUT, "cage triangles %d and %d are duplicates (vertices %d %d %d)", a, b,
                         st3[i].v[0], st3[i].v[1], st3[i].v[2]);
            goto done;
        }
    qsort(edges, (size_t)nt * 3, sizeof *edges, cmp_edge);
    for (size_t i = 0; i < (size_t)nt * 3;) {
        size_t j = i;
        while (j < (size_t)nt * 3 && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) j++;
        size_t count = j - i;
        assert(count >= 1);
        if (count == 1) {
            st = cd_fail(ctx, CD_ERR_INPUT, "the cage is not closed: edge %d-%d belongs only to triangle %d",
                         edges[i].lo, edges[i].hi, edges[i].tri);
            goto done;
        }
        if (count > 2) {
            st = cd_fail(ctx, CD_ERR_INPUT,
                         "the cage is not edge-manifold: edge %d-%d is shared by %zu triangles (%d, %d, %d%s)",
                         edges[i].lo, edges[i].hi, count, edges[i].tri, edges[i + 1].tri, edges[i + 2].tri,
                         count > 3 ? ", ..." : "");
            goto done;
        }
        if (edges[i].forward == edges[i + 1].forward) {
            st = cd_fail(ctx, CD_ERR_INPUT,
                         "the cage is not consistently oriented: triangles %d and %d traverse edge %d-%d "
                         "in the same direction",
                         edges[i].tri, edges[i + 1].tri, edges[i].lo, edges[i].hi);
            goto done;
        }
        i = j;
    }
    for (int32_t v = 0; v < nv; v++)
        if (!used[v]) {
            st = cd_fail(ctx, CD_ERR_INPUT, "cage vertex %d is not used by any triangle", v);
            goto done;
        }
done:
    free(edges);
    free(st3);
    free(used);
    return st;
}

cd_status cd_cage_create(cd_context *ctx, const double *verts, int64_t vertex_count, const int32_t *tris,
                         int64_t triangle_count, cd_cage **out, cd_cage_report *report)
{
    if (!out) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_cage_create: out is NULL");
    *out = NULL;
    if (cd_check_max_count(ctx, "cd_cage_create", "vertex", vertex_count) != CD_OK ||
        cd_check_max_count(ctx, "cd_cage_create", "triangle", triangle_count) != CD_OK)
        return CD_ERR_ARGUMENT;
    const int32_t nv = vertex_count < 0 ? -1 : (int32_t)vertex_count;
    const int32_t nt = triangle_count < 0 ? -1 : (int32_t)triangle_count;
    if (!verts || !tris) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_cage_create: NULL vertices or triangles");
    if (report && cd_struct_size_check(ctx, NULL, 0, "cd_cage_create: report", report,
                                       CD_STRUCT_MIN(cd_cage_report, volume), sizeof *report) != CD_OK)
        return CD_ERR_ARGUMENT;
    if (nv < 4) return cd_fail(ctx, CD_ERR_INPUT, "a cage needs at least 4 vertices, this one has %d", nv < 0 ? 0 : nv);
    if (nt < 4)
        return cd_fail(ctx, CD_ERR_INPUT, "a closed cage needs at least 4 triangles, this one has %d", nt < 0 ? 0 : nt);
    for (int32_t i = 0; i < 3 * nv; i++)
        if (!isfinite(verts[i])) return cd_fail(ctx, CD_ERR_INPUT, "cage vertex %d has a non-finite coordinate", i / 3);
    double lo[3], hi[3];
    double diag = cd_bbox(verts, nv, lo, hi);
    if (!(diag > 0) || !isfinite(diag))
        return cd_fail(ctx, CD_ERR_INPUT, "the cage has no extent (all vertices coincide or are huge)");
    const double centre[3] = {0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])};
    double volume6 = 0, min_edge = INFINITY;
    for (int32_t t = 0; t < nt; t++) {
        const int32_t *f = tris + 3 * t;
        for (int k = 0; k < 3; k++)
            if (f[k] < 0 || f[k] >= nv)
                return cd_fail(ctx, CD_ERR_INPUT, "cage triangle %d refers to vertex %" PRId32 ", but there are %d", t,
                               f[k], nv);
        if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2])
            return cd_fail(ctx, CD_ERR_INPUT, "cage triangle %d is degenerate: it repeats a vertex (%d %d %d)", t, f[0],
                           f[1], f[2]);
        const double *a = verts + 3 * f[0], *b = verts + 3 * f[1], *c = verts + 3 * f[2];
        double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
        double area2 = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (area2 <= 1e-12 * diag * diag)
            return cd_fail(ctx, CD_ERR_INPUT, "cage triangle %d (vertices %d %d %d) has zero area", t, f[0], f[1],
                           f[2]);
        /* about the box's centre: det(a, b, c) in place coordinates cancels catastrophically for a cage far from
         * the origin (a unit sphere at 1e6 came out inward and was flipped) */
        volume6 += (a[0] - centre[0]) * n[0] + (a[1] - centre[1]) * n[1] + (a[2] - centre[2]) * n[2];
        for (int k = 0; k < 3; k++) {
            const double *p = verts + 3 * f[k], *q = verts + 3 * f[(k + 1) % 3];
            double l = sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                            (p[2] - q[2]) * (p[2] - q[2]));
            min_edge = fmin(min_edge, l);
        }
    }
    cd_status st = check_topology(ctx, tris, nt, nv);
    if (st != CD_OK) return st;
    if (fabs(volume6) / 6 <= 1e-12 * diag * diag * diag)
        return cd_fail(ctx, CD_ERR_INPUT, "the cage encloses no volume");
    cd_cage *cage = calloc(1, sizeof *cage);
    if (!cage) return cd_fail_alloc(ctx, "a cage", 1, sizeof *cage);
    cage->vertices = cd_malloc_array((size_t)nv * 3, sizeof(double));
    cage->triangles = cd_malloc_array((size_t)nt * 3, sizeof(int32_t));
    if (!cage->vertices || !cage->triangles) {
        cd_cage_destroy(cage);
        return cd_fail_alloc(ctx, "the cage's vertices", (size_t)nv * 3, sizeof(double));
    }
    memcpy(cage->vertices, verts, sizeof(double) * 3 * (size_t)nv);
    memcpy(cage->triangles, tris, sizeof(int32_t) * 3 * (size_t)nt);
    int flipped = volume6 < 0;
    if (flipped)
        for (int32_t t = 0; t < nt; t++) {
            int32_t s = cage->triangles[3 * t + 1];
            cage->triangles[3 * t + 1] = cage->triangles[3 * t + 2];
            cage->triangles[3 * t + 2] = s;
        }
    cage->vertex_count = nv;
    cage->triangle_count = nt;
    cage->diagonal = diag;
    cage->volume = fabs(volume6) / 6;
    if (flipped) cd_log(ctx, CD_LOG_WARNING, "the cage was oriented inward; its triangles were flipped");
    if (report) {
        cd_cage_report full = {.struct_size = sizeof full,
                               .flipped = flipped,
                               .diagonal = diag,
                               .min_edge = min_edge,
                               .volume = cage->volume};
        cd_struct_write(report, &full, sizeof full);
    }
    *out = cage;
    return CD_OK;
}

void cd_cage_destroy(cd_cage *cage)
{
    if (!cage) return;
    free(cage->vertices);
    free(cage->triangles);
    free(cage);
}

int64_t cd_cage_vertex_count(const cd_cage *c) { return c ? c->vertex_count : 0; }
int64_t cd_cage_triangle_count(const cd_cage *c) { return c ? c->triangle_count : 0; }
const double *cd_cage_vertices(const cd_cage *c) { return c ? c->vertices : NULL; }
const int32_t *cd_cage_triangles(const cd_cage *c) { return c ? c->triangles : NULL; }

cd_status cd_cage_winding(cd_context *ctx, const cd_cage *cage, const double *points, int64_t n, double *winding,
                          int64_t *outside_count)
{
    if (!ctx || !cage || (!points && n > 0) || n < 0)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_cage_winding: bad argument");
    double *w = winding ? winding : cd_malloc_array((size_t)n, sizeof(double));
    if (!w) return cd_fail_alloc(ctx, "winding numbers", (size_t)n, sizeof(double));
    cd_cage_geometry g;
    cd_status st = cd_geometry_build(ctx, cage->vertices, cage->vertex_count, cage->triangles, cage->triangle_count,
                                     &g);
    if (st == CD_OK && n > 0) {
        if (ctx->options.backend == CD_BACKEND_OPENCL) st = cd_winding_opencl(ctx, &g, points, n, w);
        else
            for (int64_t i = 0; i < n; i++) w[i] = cd_winding_point(&g, points + 3 * i);
    }
    if (st == CD_OK && outside_count) {
        /* points on the surface (winding 1/2 on a face, less at edges and
         * corners) are not outside */
        int64_t c = 0;
        for (int64_t i = 0; i < n; i++) {
            if (!(w[i] < 0.5)) continue;
            int near = 0;
            for (int32_t t = 0; t < g.triangle_count && !near; t++) near = cd_pair_near(&g, t, points + 3 * i);
            c += !near;
        }
        *outside_count = c;
    }
    cd_geometry_free(&g);
    if (w != winding) free(w);
    return st;
}
