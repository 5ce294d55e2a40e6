/* Area-weighted vertex normals of polygon meshes, and cd_vertex_normals. */
#include "io/normals.h"
#include "internal.h"
#include <inttypes.h>
#include <math.h>
#include <string.h>

void cd_polygon_normals(const double *P, int64_t vertex_count, int64_t face_count, const int64_t *face_start,
                        const int32_t *corners, double *normals)
{
    memset(normals, 0, sizeof(double) * 3 * (size_t)vertex_count);
    for (int64_t f = 0; f < face_count; f++) {
        int64_t first = face_start ? face_start[f] : 3 * f, n = face_start ? face_start[f + 1] - first : 3;
        const int32_t *c = corners + first;
        const double *p0 = P + 3 * (size_t)c[0];
        double nx = 0, ny = 0, nz = 0;
        for (int64_t j = 1; j + 1 < n; j++) {
            const double *p1 = P + 3 * (size_t)c[j], *p2 = P + 3 * (size_t)c[j + 1];
            double ax = p1[0] - p0[0], ay = p1[1] - p0[1], az = p1[2] - p0[2];
            double bx = p2[0] - p0[0], by = p2[1] - p0[1], bz = p2[2] - p0[2];
            nx += ay * bz - az * by;
            ny += az * bx - ax * bz;
            nz += ax * by - ay * bx;
        }
        for (int64_t j = 0; j < n; j++) {
            double *t = normals + 3 * (size_t)c[j];
            t[0] += nx;
            t[1] += ny;
            t[2] += nz;
        }
    }
    for (int64_t i = 0; i < vertex_count; i++) {
        double *t = normals + 3 * (size_t)i;
        double len = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
        if (!(len > 0) || !isfinite(len)) len = 0; /* unused or degenerate: 0 0 0 */
        for (int c = 0; c < 3; c++) t[c] = len > 0 ? t[c] / len : 0.0;
    }
}

cd_status cd_vertex_normals(cd_context *ctx, const double *vertices, int64_t vertex_count, const int32_t *triangles,
                            int64_t triangle_count, double *normals, size_t normals_capacity)
{
    const char *fn = "cd_vertex_normals";
    if (vertex_count < 0 || triangle_count < 0)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: negative count (%" PRId64 " vertices, %" PRId64 " triangles)", fn,
                       vertex_count, triangle_count);
    if (cd_check_max_count(ctx, fn, "vertex", vertex_count) != CD_OK ||
        cd_check_max_count(ctx, fn, "triangle", triangle_count) != CD_OK)
        return CD_ERR_ARGUMENT;
    if ((vertex_count && (!vertices || !normals)) || (triangle_count && !triangles))
        return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: NULL array with a count", fn);
    if (normals_capacity < 3 * (size_t)vertex_count)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: normals hold %zu values, %" PRId64 " vertices need %zu", fn,
                       normals_capacity, vertex_count, 3 * (size_t)vertex_count);
    for (size_t i = 0; i < 3 * (size_t)vertex_count; i++)
        if (!isfinite(vertices[i]))
            return cd_fail(ctx, CD_ERR_INPUT, "%s: vertex %zu has a non-finite coordinate", fn, i / 3 + 1);
    for (size_t i = 0; i < 3 * (size_t)triangle_count; i++)
        if (triangles[i] < 0 || triangles[i] >= vertex_count)
            return cd_fail(ctx, CD_ERR_INPUT, "%s: triangle %zu refers to vertex %d, but there are %" PRId64, fn,
                           i / 3 + 1, triangles[i] + 1, vertex_count);
    if (vertex_count) cd_polygon_normals(vertices, vertex_count, triangle_count, NULL, triangles, normals);
    return CD_OK;
}
