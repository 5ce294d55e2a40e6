/* Posing a handle-space binding from handle targets: V = B + (W R) d, where
 * d is the targets' offset from the rest targets, in the binding's handle
 * order (the caller may give the handles in any order). */
#include "bind/handle_binding.h"
#include "host/host.h"
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Writes the binding's handle list ("0 1 2 ...", 0-based cage vertices) into buf. */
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
    cd_status st = slot && seen
                       ? CD_OK
                       : cd_fail_alloc(ctx, "the handle slots", (size_t)hb->cage_vertex_count, sizeof(int32_t));
    for (int32_t v = 0; st == CD_OK && v < hb->cage_vertex_count; v++) slot[v] = -1;
    for (int32_t i = 0; st == CD_OK && i < hb->handle_count; i++) slot[hb->handles[i]] = i;
    for (int64_t i = 0; st == CD_OK && i < count; i++) {
        int32_t v = handles[i];
        int32_t s = v >= 0 && v < hb->cage_vertex_count ? slot[v] : -1;
        if (s < 0)
            st = cd_fail(ctx, CD_ERR_INPUT,
                         "target %d is for cage vertex %d, which is not a handle of this binding (it was bound with "
                         "the %d handles %s, 0-based): bind again with this handle set",
                         (int)i, v, hb->handle_count, list);
        else if (seen[s]) st = cd_fail(ctx, CD_ERR_INPUT, "target %d: cage vertex %d has a target already", (int)i, v);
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
                         "the %d bound handles (%s, 0-based), in any order",
                         i, hb->handles[i], hb->handle_count, list);
    free(slot);
    free(seen);
    return st;
}

/* One pose over points [first, last): x = base + sum_k r[k] d[k] (separable:
 * one response per handle, the same for x, y, z) or x[c] = base[c] + sum_j
 * r[3 j + c] d[j] over the 3 h handle coordinates (general).  The products
 * are summed in double in the order of the fields, so any split of the
 * points gives the same bits. */
static void pose_range(const cd_handle_binding *hb, const double *d, double *od, float *of, int64_t first, int64_t last)
{
    const size_t fc = (size_t)hb->field_count, h = (size_t)hb->handle_count;
    const int separable = hb->layout == CD_HANDLE_LAYOUT_SEPARABLE;
    for (int64_t p = first; p < last; p++) {
        const float *r = hb->response + (size_t)p * fc;
        const double *b = hb->base + 3 * (size_t)p;
        double x = b[0], y = b[1], z = b[2];
        if (separable) {
            for (size_t k = 0; k < h; k++) {
                const double w = r[k];
                x += w * d[3 * k];
                y += w * d[3 * k + 1];
                z += w * d[3 * k + 2];
            }
        } else {
            for (size_t k = 0; k < 3 * h; k++) {
                const double dk = d[k];
                x += (double)r[3 * k] * dk;
                y += (double)r[3 * k + 1] * dk;
                z += (double)r[3 * k + 2] * dk;
            }
        }
        if (od) {
            od[3 * p] = x;
            od[3 * p + 1] = y;
            od[3 * p + 2] = z;
        } else {
            of[3 * p] = (float)x;
            of[3 * p + 1] = (float)y;
            of[3 * p + 2] = (float)z;
        }
    }
}

/* Points per slice of a threaded pose: enough work to pay for a thread. */
#define POSE_SLICE 16384

typedef struct {
    const cd_handle_binding *hb;
    const double *d;
    double *od;
    float *of;
} pose_job;

static void pose_slice(void *arg, int index, int thread)
{
    (void)thread;
    const pose_job *j = arg;
    int64_t first = (int64_t)index * POSE_SLICE, last = first + POSE_SLICE;
    if (last > j->hb->point_count) last = j->hb->point_count;
    pose_range(j->hb, j->d, j->od, j->of, first, last);
}

/* A pose reads field_count floats and writes 3 values a point: memory bound,
 * so every core helps (the slices are disjoint; each point's sum is the same
 * whichever thread computes it). */
static void pose_points(cd_host_pool *pool, const cd_handle_binding *hb, const double *d, double *od, float *of)
{
    pose_job job = {hb, d, od, of};
    int64_t slices = (hb->point_count + POSE_SLICE - 1) / POSE_SLICE;
    if (slices < 2 || slices > INT32_MAX) pose_range(hb, d, od, of, 0, hb->point_count);
    else cd_host_parallel(pool, (int)slices, pose_slice, &job);
}

static cd_status pose_common(cd_context *ctx, const cd_handle_binding *hb, const int32_t *handles,
                             const double *targets, int64_t count, double *od, float *of, size_t cap)
{
    if (!hb || !handles || !targets || (!od && !of))
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_handle_binding_pose: NULL argument");
    if (cap / 3 < (size_t)hb->point_count)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_handle_binding_pose: output holds %zu values, %" PRId64 " needed", cap,
                       3 * hb->point_count);
    if (count != hb->handle_count) {
        char list[256];
        handle_list(hb, list, sizeof list);
        return cd_fail(ctx, CD_ERR_INPUT,
                       "%lld targets for a binding of %d handles (%s, 0-based): a pose needs "
                       "targets for exactly the bound handles",
                       (long long)count, hb->handle_count, list);
    }
    double *d = cd_malloc_array(3 * (size_t)hb->handle_count, sizeof(double));
    if (!d) return cd_fail_alloc(ctx, "the target offsets", 3 * (size_t)hb->handle_count, sizeof(double));
    cd_status st = target_offsets(ctx, hb, handles, targets, count, d);
    if (st == CD_OK) pose_points(cd_context_pool(ctx), hb, d, od, of);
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
