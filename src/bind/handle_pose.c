/* Posing a handle-space binding from handle targets: V = B + (W R) d, where
 * d is the targets' offset from the rest targets, in the binding's handle
 * order (the caller may give the handles in any order). */
#include "bind/handle_binding.h"
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Writes the binding's handle list ("0 1 2 ... (12 handles)", 1-based) into buf. */
static void handle_list(const cd_handle_binding *hb, char *buf, size_t n)
{
    size_t at = 0;
    buf[0] = 0;
    for (int32_t i = 0; i < hb->handle_count && at + 16 < n; i++) {
        if (i == 12 && hb->handle_count > 14) {
            snprintf(buf + at, n - at, "... ");
            at += 4;
            i = hb->handle_count - 2;
        }
        int w = snprintf(buf + at, n - at, "%d ", hb->handles[i]);
        if (w < 0) break;
        at += (size_t)w;
    }
    if (at > 0) buf[at - 1] = 0;
}

/* d (handle_count x 3, binding order) from the caller's handles and targets;
 * refuses another handle set, naming what differs. */
static cd_status target_offsets(cd_context *ctx, const cd_handle_binding *hb, const int32_t *handles,
                                const double *targets, int64_t count, double *d)
{
    char list[256];
    handle_list(hb, list, sizeof list);
    int32_t *slot = cd_malloc_array((size_t)hb->cage_vertex_count, sizeof(int32_t));
    unsigned char *seen = cd_calloc_array((size_t)(hb->handle_count ? hb->handle_count : 1), 1);
    cd_status st =
        slot && seen ? CD_OK : cd_fail_alloc(ctx, "the handle slots", (size_t)hb->cage_vertex_count, sizeof(int32_t));
    for (int32_t v = 0; st == CD_OK && v < hb->cage_vertex_count; v++) slot[v] = -1;
    for (int32_t i = 0; st == CD_OK && i < hb->handle_count; i++) slot[hb->handles[i]] = i;
    for (int64_t i = 0; st == CD_OK && i < count; i++) {
        int32_t v = handles[i];
        int32_t s = v >= 0 && v < hb->cage_vertex_count ? slot[v] : -1;
        if (s < 0)
            st = cd_fail(ctx, CD_ERR_INPUT,
                         "target %d is for cage vertex %d, which is not a handle of this binding (it was bound with "
                         "the %d handles %s, 0-based): bind again with this handle set", (int)i, v,
                         hb->handle_count,
                         list);
        else if (seen[s])
            st = cd_fail(ctx, CD_ERR_INPUT, "target %d: cage vertex %d has a target already", (int)i, v);
        else {
            seen[s] = 1;
            for (int c = 0; c < 3; c++) {
                double t = targets[3 * (size_t)i + (size_t)c];
                if (!isfinite(t))
                    st = cd_fail(ctx, CD_ERR_INPUT, "target %d (cage vertex %d) is not finite", (int)i, v);
                d[3 * (size_t)s + (size_t)c] = t - hb->rest_targets[3 * (size_t)s + (size_t)c];
            }
        }
    }
    for (int32_t i = 0; st == CD_OK && i < hb->handle_count; i++)
        if (!seen[i])
            st = cd_fail(ctx, CD_ERR_INPUT,
                         "handle %d (cage vertex %d) of the binding has no target: a pose needs targets for exactly "
                         "the %d bound handles (%s, 0-based), in any order", i, hb->handles[i],
                         hb->handle_count, list);
    free(slot);
    free(seen);
    return st;
}

static void pose_points(const cd_handle_binding *hb, const double *d, double *od, float *of)
{
    const size_t fc = (size_t)hb->field_count, h = (size_t)hb->handle_count;
    for (int64_t p = 0; p < hb->point_count; p++) {
        const float *r = hb->response + (size_t)p * fc;
        double x[3] = {hb->base[3 * p], hb->base[3 * p + 1], hb->base[3 * p + 2]};
        if (hb->layout == CD_HANDLE_LAYOUT_SEPARABLE) {
            for (size_t k = 0; k < h; k++)
                for (int c = 0; c < 3; c++) x[c] += (double)r[k] * d[3 * k + (size_t)c];
        } else {
            for (size_t k = 0; k < 3 * h; k++)
                for (int c = 0; c < 3; c++) x[c] += (double)r[3 * k + (size_t)c] * d[k];
        }
        for (int c = 0; c < 3; c++) {
            if (od) od[3 * p + c] = x[c];
            else of[3 * p + c] = (float)x[c];
        }
    }
}

static cd_status pose_common(cd_context *ctx, const cd_handle_binding *hb, const int32_t *handles,
                             const double *targets, int64_t count, double *od, float *of, size_t cap)
{
    if (!hb || !handles || !targets || (!od && !of))
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_handle_binding_pose: NULL argument");
    if (cap / 3 < (size_t)hb->point_count)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_handle_binding_pose: output holds %zu values, %" PRId64 " needed",
                       cap, 3 * hb->point_count);
    if (count != hb->handle_count) {
        char list[256];
        handle_list(hb, list, sizeof list);
        return cd_fail(ctx, CD_ERR_INPUT, "%lld targets for a binding of %d handles (%s, 0-based): a pose needs "
                       "targets for exactly the bound handles", (long long)count, hb->handle_count, list);
    }
    double *d = cd_malloc_array(3 * (size_t)hb->handle_count, sizeof(double));
    if (!d) return cd_fail_alloc(ctx, "the target offsets", 3 * (size_t)hb->handle_count, sizeof(double));
    cd_status st = target_offsets(ctx, hb, handles, targets, count, d);
    if (st == CD_OK) pose_points(hb, d, od, of);
    free(d);
    return st;
}

cd_status cd_handle_binding_pose(cd_context *ctx, const cd_handle_binding *hb, const int32_t *handles,
                                 const double *targets, int64_t count, double *out, size_t out_capacity)
{
    return pose_common(ctx, hb, handles, targets, count, out, NULL, out_capacity);
}

cd_status cd_handle_binding_pose_f(cd_context *ctx, const cd_handle_binding *hb, const int32_t *handles,
                                   const double *targets, int64_t count, float *out, size_t out_capacity)
{
    return pose_common(ctx, hb, handles, targets, count, NULL, out, out_capacity);
}
