/* Automatic cage generation: the public entry point.
 *
 *  1. Points to enclose: every model vertex, plus samples on model triangles
 *     longer than the margin (so the cage does not cut through big faces).
 *  2. Voxels (cell size from the budget): cells within the margin of a point,
 *     cells touched by a triangle, cells inside by a ray-parity vote (closes
 *     holes); the solid is what an outside flood fill cannot reach, closed by
 *     a ball where the budget needs it, made well-composed.
 *  3. Its boundary (voxel faces: closed, manifold, outward, at least the
 *     margin from every point) is simplified by constrained quadric edge
 *     collapse and tightened (autocage_decimate.c).
 *  4. If the budget is not met (too many pieces or handles), holes and gaps
 *     are closed with a bigger ball and it starts again; the last resort is
 *     the bounding box grown by the margin.
 *  5. Final validation, independent of the construction: cd_cage_create,
 *     all-pairs self-intersection test, winding number and clearance of every
 *     point. */
#include "autocage/autocage.h"
#include <float.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#define MAX_SAMPLES 2000000
#define MAX_ATTEMPTS 6
#define STAGE 6 /* the last stage of the simplification starts at STAGE x the budget */

void cd_autocage_options_init(cd_autocage_options *o)
{
    if (!o) return;
    memset(o, 0, sizeof *o);
    o->struct_size = sizeof *o;
    o->max_triangles = 300;
    o->margin = 0.01;
    o->resolution = 0;
    o->closing = -1;
}

void cd_free(void *p) { free(p); }

/* Vertices followed by samples on triangles longer than spacing. */
static cd_status make_points(cd_context *ctx, const double *v, int32_t nv, const int32_t *t, int32_t nt, double spacing,
                             double **out, int32_t *nout)
{
    int64_t extra = 0;
    for (int pass = 0; pass < 8; pass++) {
        extra = 0;
        for (int32_t f = 0; f < nt; f++) {
            const double *a = v + 3 * (size_t)t[3 * f], *b = v + 3 * (size_t)t[3 * f + 1],
                         *c = v + 3 * (size_t)t[3 * f + 2];
            double l = sqrt(fmax(ac_dist2(a, b), fmax(ac_dist2(b, c), ac_dist2(c, a))));
            if (l <= spacing) continue;
            int64_t k = (int64_t)ceil(l / spacing);
            extra += (k + 1) * (k + 2) / 2 - 3;
            if (extra > MAX_SAMPLES) break;
        }
        if (extra <= MAX_SAMPLES) break;
        spacing *= 2;
    }
    if (extra > MAX_SAMPLES) extra = 0, spacing = DBL_MAX;
    if ((int64_t)nv + extra > INT32_MAX / 4) return cd_fail(ctx, CD_ERR_ARGUMENT, "autocage: too many points");
    double *p = cd_malloc_array((size_t)(nv + extra), 3 * sizeof(double));
    if (!p) return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (points)");
    memcpy(p, v, sizeof(double) * 3 * (size_t)nv);
    int64_t n = nv;
    for (int32_t f = 0; f < nt && extra > 0; f++) {
        const double *a = v + 3 * (size_t)t[3 * f], *b = v + 3 * (size_t)t[3 * f + 1],
                     *c = v + 3 * (size_t)t[3 * f + 2];
        double l = sqrt(fmax(ac_dist2(a, b), fmax(ac_dist2(b, c), ac_dist2(c, a))));
        if (l <= spacing) continue;
        int64_t k = (int64_t)ceil(l / spacing);
        for (int64_t i = 0; i <= k; i++)
            for (int64_t j = 0; i + j <= k; j++) {
                if ((i == 0 && j == 0) || (i == k && j == 0) || (i == 0 && j == k)) continue;
                double s = (double)i / (double)k, r = (double)j / (double)k;
                for (int q = 0; q < 3; q++) p[3 * n + q] = a[q] + s * (b[q] - a[q]) + r * (c[q] - a[q]);
                n++;
            }
    }
    *out = p;
    *nout = (int32_t)n;
    return CD_OK;
}

/* Signed enclosed volume, relative to a vertex of the mesh (no cancellation
 * far from the origin). */
static double mesh_volume(const double *v, const int32_t *t, int32_t nt)
{
    if (nt < 1) return 0;
    const double *o = v + 3 * (size_t)t[0];
    double vol = 0;
    for (int32_t f = 0; f < nt; f++) {
        double a[3], b[3], c[3], bc[3];
        ac_sub(a, v + 3 * (size_t)t[3 * f], o);
        ac_sub(b, v + 3 * (size_t)t[3 * f + 1], o);
        ac_sub(c, v + 3 * (size_t)t[3 * f + 2], o);
        ac_cross(bc, b, c);
        vol += ac_dot(a, bc);
    }
    return vol / 6;
}

typedef struct {
    int32_t lo, hi;
    int forward;
} uedge;
static int cmp_uedge(const void *x, const void *y)
{
    const uedge *a = x, *b = y;
    if (a->lo != b->lo) return a->lo < b->lo ? -1 : 1;
    return a->hi < b->hi ? -1 : a->hi > b->hi;
}

/* 1 if every edge has exactly two faces traversing it in opposite directions. */
static int closed_and_oriented(const int32_t *t, int32_t nt)
{
    if (nt < 4) return 0;
    uedge *e = malloc(sizeof *e * 3 * (size_t)nt);
    if (!e) return 0;
    for (int32_t f = 0; f < nt; f++)
        for (int k = 0; k < 3; k++) {
            int32_t a = t[3 * f + k], b = t[3 * f + (k + 1) % 3];
            e[3 * f + k] = (uedge){a < b ? a : b, a < b ? b : a, a < b};
        }
    qsort(e, 3 * (size_t)nt, sizeof *e, cmp_uedge);
    int ok = 1;
    for (size_t i = 0; i < 3 * (size_t)nt && ok; i += 2) {
        if (i + 1 >= 3 * (size_t)nt || e[i].lo != e[i + 1].lo || e[i].hi != e[i + 1].hi ||
            e[i].forward == e[i + 1].forward || e[i].lo == e[i].hi)
            ok = 0;
        else if (i + 2 < 3 * (size_t)nt && e[i + 2].lo == e[i].lo && e[i + 2].hi == e[i].hi) ok = 0;
    }
    free(e);
    return ok;
}

static int32_t uf_find(int32_t *p, int32_t x)
{
    while (p[x] != x) {
        p[x] = p[p[x]];
        x = p[x];
    }
    return x;
}

/* Components and total genus of a closed manifold mesh. */
static void topology(const int32_t *t, int32_t nv, int32_t nt, int32_t *components, int32_t *genus, int64_t *need)
{
    *components = *genus = 0;
    *need = 0;
    int32_t *par = malloc(sizeof(int32_t) * (size_t)nv);
    int64_t *cnt = calloc((size_t)nv, 2 * sizeof(int64_t));
    if (!par || !cnt) {
        free(par);
        free(cnt);
        return;
    }
    for (int32_t i = 0; i < nv; i++) par[i] = i;
    for (int32_t f = 0; f < nt; f++) {
        int32_t a = uf_find(par, t[3 * f]), b = uf_find(par, t[3 * f + 1]), c = uf_find(par, t[3 * f + 2]);
        if (a != b) par[a] = b;
        b = uf_find(par, b);
        if (c != b) par[c] = b;
    }
    for (int32_t i = 0; i < nv; i++) cnt[2 * (size_t)uf_find(par, i)]++;
    for (int32_t f = 0; f < nt; f++) cnt[2 * (size_t)uf_find(par, t[3 * f]) + 1]++;
    for (int32_t i = 0; i < nv; i++) {
        if (cnt[2 * (size_t)i] == 0) continue;
        int64_t V = cnt[2 * (size_t)i], F = cnt[2 * (size_t)i + 1], chi = V - F / 2; /* V - 3F/2 + F */
        int64_t g = (2 - chi) / 2;
        if (g < 0) g = 0;
        (*components)++;
        *genus += (int32_t)g;
        *need += 20 + 32 * g;
    }
    free(par);
    free(cnt);
}

/* Box around the points: axis-aligned, or along their principal axes. */
static int make_box(const ac_bvh *b, int oriented, double grow, double **v, int32_t **t)
{
    static const int32_t tris[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
    double ax[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    if (oriented) {
        double mean[3] = {0, 0, 0}, C[3][3] = {{0}}, V[3][3], w[3];
        for (int32_t i = 0; i < b->n; i++)
            for (int k = 0; k < 3; k++) mean[k] += b->p[3 * (size_t)i + k] / b->n;
        for (int32_t i = 0; i < b->n; i++) {
            double q[3];
            ac_sub(q, b->p + 3 * (size_t)i, mean);
            for (int r = 0; r < 3; r++)
                for (int c = 0; c < 3; c++) C[r][c] += q[r] * q[c];
        }
        ac_jacobi3(C, V, w);
        for (int r = 0; r < 3; r++) {
            double l = sqrt(V[0][r] * V[0][r] + V[1][r] * V[1][r] + V[2][r] * V[2][r]);
            if (!(l > 0)) return make_box(b, 0, grow, v, t);
            for (int k = 0; k < 3; k++) ax[r][k] = V[k][r] / l;
        }
        double c[3];
        ac_cross(c, ax[0], ax[1]);
        if (ac_dot(c, ax[2]) < 0)
            for (int k = 0; k < 3; k++) ax[2][k] = -ax[2][k];
    }
    double lo[3] = {DBL_MAX, DBL_MAX, DBL_MAX}, hi[3] = {-DBL_MAX, -DBL_MAX, -DBL_MAX};
    for (int32_t i = 0; i < b->n; i++)
        for (int r = 0; r < 3; r++) {
            double s = ac_dot(ax[r], b->p + 3 * (size_t)i);
            lo[r] = fmin(lo[r], s);
            hi[r] = fmax(hi[r], s);
        }
    *v = malloc(sizeof(double) * 24);
    *t = malloc(sizeof tris);
    if (!*v || !*t) {
        free(*v);
        free(*t);
        *v = NULL;
        *t = NULL;
        return 0;
    }
    /* grown a little more than the margin: rounding of the rotation */
    double g = grow * (1 + 1e-9) +
               1e-12 * (fabs(lo[0]) + fabs(hi[0]) + fabs(lo[1]) + fabs(hi[1]) + fabs(lo[2]) + fabs(hi[2]));
    for (int i = 0; i < 8; i++)
        for (int k = 0; k < 3; k++) {
            double x = 0;
            for (int r = 0; r < 3; r++) x += ax[r][k] * (((i >> r) & 1) ? hi[r] + g : lo[r] - g);
            (*v)[3 * i + k] = x;
        }
    memcpy(*t, tris, sizeof tris);
    return 1;
}

/* Cage-to-model distances: cage vertices and a barycentric grid of samples
 * on every cage triangle (about 20k in all). */
static void cage_distances(const ac_bvh *b, const double *v, int32_t nv, const int32_t *t, int32_t nt, double *maxd,
                           double *meand)
{
    double area = 0, sum = 0, mx = 0;
    for (int32_t i = 0; i < nv; i++) mx = fmax(mx, ac_bvh_nearest(b, v + 3 * (size_t)i));
    for (int32_t f = 0; f < nt; f++) {
        double n[3];
        ac_tri_normal(n, v + 3 * (size_t)t[3 * f], v + 3 * (size_t)t[3 * f + 1], v + 3 * (size_t)t[3 * f + 2]);
        area += 0.5 * ac_norm(n);
    }
    const double want = 20000;
    for (int32_t f = 0; f < nt; f++) {
        const double *a = v + 3 * (size_t)t[3 * f], *bb = v + 3 * (size_t)t[3 * f + 1],
                     *c = v + 3 * (size_t)t[3 * f + 2];
        double n[3];
        ac_tri_normal(n, a, bb, c);
        double fa = 0.5 * ac_norm(n);
        int k = (int)ceil(sqrt(2 * want * fa / (area > 0 ? area : 1)));
        if (k < 1) k = 1;
        if (k > 200) k = 200;
        double fsum = 0;
        int cnt = 0;
        /* centroids of the k x k sub-triangles */
        for (int i = 0; i < k; i++)
            for (int j = 0; i + j < k; j++)
                for (int up = 0; up < 2; up++) {
                    if (up && i + j + 2 > k) continue;
                    double s, r;
                    if (!up) {
                        s = (i + 1.0 / 3) / k;
                        r = (j + 1.0 / 3) / k;
                    } else {
                        s = (i + 2.0 / 3) / k;
                        r = (j + 2.0 / 3) / k;
                    }
                    double x[3];
                    for (int q = 0; q < 3; q++) x[q] = a[q] + s * (bb[q] - a[q]) + r * (c[q] - a[q]);
                    double d = ac_bvh_nearest(b, x);
                    mx = fmax(mx, d);
                    fsum += d;
                    cnt++;
                }
        if (cnt) sum += fa * fsum / cnt;
    }
    *maxd = mx;
    *meand = area > 0 ? sum / area : 0;
}

/* Exact smallest distance from the first n points of the model (vertices
 * and samples are all in the tree: this uses every point). */
static double min_clearance(const ac_bvh *b, const double *v, const int32_t *t, int32_t nt)
{
    double best = DBL_MAX;
    for (int32_t f = 0; f < nt; f++) {
        const double *A = v + 3 * (size_t)t[3 * f], *B = v + 3 * (size_t)t[3 * f + 1],
                     *C = v + 3 * (size_t)t[3 * f + 2];
        int32_t stack[256];
        int sp = 0;
        stack[sp++] = 0;
        while (sp) {
            const ac_node *nd = &b->node[stack[--sp]];
            double dc = sqrt(ac_point_tri_dist2(nd->c, A, B, C)) - nd->r;
            if (dc >= best) continue;
            if (nd->child >= 0) {
                stack[sp++] = nd->child;
                stack[sp++] = nd->child + 1;
                continue;
            }
            for (int32_t i = nd->first; i < nd->first + nd->count; i++)
                best = fmin(best, sqrt(ac_point_tri_dist2(b->p + 3 * (size_t)i, A, B, C)));
        }
    }
    return best;
}

/* Counts, topology, clearance, distances and volume of a cage against the
 * points of the tree (the rest of the report is the caller's). */
static void fill_measures(const ac_bvh *bvh, const double *v, int32_t nv, const int32_t *t, int32_t nt,
                          cd_autocage_report *r)
{
    memset(r, 0, sizeof *r);
    r->triangle_count = nt;
    r->vertex_count = nv;
    int64_t need;
    int32_t components, genus;
    topology(t, nv, nt, &components, &genus, &need);
    r->components = components;
    r->genus = genus;
    r->min_clearance = min_clearance(bvh, v, t, nt);
    cage_distances(bvh, v, nv, t, nt, &r->max_distance, &r->mean_distance);
    r->cage_volume = fabs(mesh_volume(v, t, nt));
}

typedef struct attempt_result {
    double *v;
    int32_t *t;
    int32_t nv, nt;
} attempt_result;

/* Voxels, extraction and decimation with one closing radius. */
static cd_status attempt(cd_context *ctx, const double *mv, const int32_t *mt, int32_t mnt, const double *pts,
                         int32_t npts, const ac_bvh *bvh, const double lo[3], const double hi[3], double h,
                         double margin, double closing_cells, int32_t target, int escalating, double *model_volume,
                         int *need_more, attempt_result *res, double *t_vox, double *t_dec)
{
    memset(res, 0, sizeof *res);
    *need_more = 0;
    double t0 = cd_now(), res_volume = 0;
    ac_vox g;
    int pad = (int)ceil(margin / h) + 3 + (int)ceil(closing_cells);
    cd_status st = ac_vox_init(ctx, &g, lo, hi, h, pad);
    if (st != CD_OK) return st;
    st = ac_vox_mark_points(ctx, &g, pts, npts, margin);
    if (st == CD_OK) {
        ac_vox_mark_triangles(&g, mv, mt, mnt);
        st = ac_vox_vote(ctx, &g, mv, mt, mnt);
    }
    if (st == CD_OK && model_volume && *model_volume < 0) *model_volume = ac_vox_model_volume(ctx, &g);
    size_t solid = 0;
    if (st == CD_OK) st = ac_vox_solidify(ctx, &g, closing_cells, 1, &solid);
    double *v = NULL;
    int32_t *t = NULL, nv = 0, nt = 0;
    if (st == CD_OK) st = ac_vox_extract(ctx, &g, &v, &nv, &t, &nt);
    ac_vox_free(&g);
    *t_vox += cd_now() - t0;
    if (st != CD_OK) {
        free(v);
        free(t);
        return st;
    }
    int32_t comps, genus;
    int64_t need;
    topology(t, nv, nt, &comps, &genus, &need);
    cd_log(ctx, CD_LOG_INFO,
           "autocage: voxel cage with closing %.1f cells: %d triangles, %d pieces, genus %d, %zu solid cells",
           closing_cells, nt, comps, genus, solid);
    /* Handles and pieces cost triangles and make the constrained collapse
     * stall: close them (next attempt) unless the budget clearly affords them. */
    if (genus > 0 || comps > 1) need *= 2;
    if ((escalating && need > target) || cd_report_progress(ctx, "autocage", 0.1)) {
        free(v);
        free(t);
        *need_more = 1;
        return escalating && need > target ? CD_OK : cd_fail(ctx, CD_ERR_CANCELLED, "autocage: cancelled");
    }
    t0 = cd_now();
    ac_decimate_params prm;
    memset(&prm, 0, sizeof prm);
    prm.margin = margin;
    prm.h = h;
    for (int k = 0; k < 3; k++) prm.origin[k] = 0.5 * (lo[k] + hi[k]);
    /* the bulk of the simplification once, ... */
    int variants = target <= 500 ? 3 : 1;
    prm.target = variants > 1 ? STAGE * target : target;
    prm.progress_lo = 0.1;
    prm.progress_hi = variants > 1 ? 0.6 : 0.9;
    double *quad = NULL;
    st = ac_decimate(ctx, bvh, &prm, &v, &nv, &t, &nt, &quad);
    /* ... then the last stage several ways (growth weights), tightened; the
     * smallest valid cage wins */
    static const double weights[] = {0, 1, 4};
    for (int w = 0; w < variants && st == CD_OK; w++) {
        double *cv = cd_malloc_array((size_t)nv, 3 * sizeof(double));
        int32_t *ct = cd_malloc_array((size_t)nt, 3 * sizeof(int32_t)), cnv = nv, cnt = nt;
        if (!cv || !ct) {
            free(cv);
            free(ct);
            st = cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory allocating a candidate cage (%d vertices)", nv);
            break;
        }
        double *cq = cd_malloc_array((size_t)nv, 10 * sizeof(double));
        if (!cq) {
            free(cv);
            free(ct);
            st = cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory allocating the quadrics of %d vertices", nv);
            break;
        }
        memcpy(cv, v, sizeof(double) * 3 * (size_t)nv);
        memcpy(ct, t, sizeof(int32_t) * 3 * (size_t)nt);
        memcpy(cq, quad, sizeof(double) * 10 * (size_t)nv);
        prm.target = target;
        prm.tighten_sweeps = 6;
        prm.vol_weight = weights[w];
        if (variants > 1) {
            prm.progress_lo = 0.6 + 0.3 * w / variants;
            prm.progress_hi = 0.6 + 0.3 * (w + 1) / variants;
        }
        st = ac_decimate(ctx, bvh, &prm, &cv, &cnv, &ct, &cnt, &cq);
        free(cq);
        if (st == CD_OK && cnt <= target) {
            double vol = fabs(mesh_volume(cv, ct, cnt));
            cd_log(ctx, CD_LOG_INFO, "autocage: growth weight %g: %d triangles, volume %g", weights[w], cnt, vol);
            if (!res->v || vol < res_volume) {
                free(res->v);
                free(res->t);
                res->v = cv;
                res->t = ct;
                res->nv = cnv;
                res->nt = cnt;
                res_volume = vol;
                cv = NULL;
                ct = NULL;
            }
        }
        free(cv);
        free(ct);
    }
    free(v);
    free(t);
    free(quad);
    *t_dec += cd_now() - t0;
    if (st != CD_OK) {
        free(res->v);
        free(res->t);
        memset(res, 0, sizeof *res);
        return st;
    }
    if (!res->v) *need_more = 1;
    return CD_OK;
}

/* Independent final checks.  Returns 1 if the cage passes. */
static int validate(cd_context *ctx, const ac_bvh *bvh, const double *v, int32_t nv, const int32_t *t, int32_t nt,
                    double margin, double h, cd_status *err)
{
    *err = CD_OK;
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = CD_BACKEND_REFERENCE;
    cd_context *check = NULL;
    if (cd_context_create(&o, &check, NULL, 0) != CD_OK) {
        *err = cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (validation)");
        return 0;
    }
    cd_cage *cage = NULL;
    cd_cage_report rep = {.struct_size = sizeof rep};
    int ok = cd_cage_create(check, v, nv, t, nt, &cage, &rep) == CD_OK && !rep.flipped;
    if (!ok) cd_log(ctx, CD_LOG_INFO, "autocage: candidate refused as a cage: %s", cd_last_error(check));
    cd_cage_destroy(cage);
    cd_context_destroy(check);
    if (ok && ac_self_intersections(v, nv, t, nt, 1e-3 * h) != 0) {
        cd_log(ctx, CD_LOG_INFO, "autocage: candidate intersects itself");
        ok = 0;
    }
    if (ok) {
        ac_validation val;
        *err = ac_bvh_validate(ctx, bvh, v, t, nt, margin * (1 - 1e-9), &val);
        if (*err != CD_OK) return 0;
        if (val.outside || val.multiple || val.too_close) {
            cd_log(ctx, CD_LOG_INFO,
                   "autocage: candidate leaves %lld points outside, %lld doubly inside, %lld too close",
                   (long long)val.outside, (long long)val.multiple, (long long)val.too_close);
            ok = 0;
        }
    }
    return ok;
}

/* The options, checked (CD_ERR_ARGUMENT names the one at fault). */
static cd_status autocage_options(cd_context *ctx, const cd_autocage_options *options, cd_autocage_options *opt)
{
    cd_autocage_options_init(opt);
    if (options) cd_struct_read(opt, sizeof *opt, options);
    if (opt->max_triangles < 12)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_autocage: the budget must allow at least 12 triangles, not %lld",
                       (long long)opt->max_triangles);
    if (!(opt->margin >= 0) || !isfinite(opt->margin) || opt->margin > 1)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_autocage: margin must be in [0, 1] (relative to the diagonal), not %g",
                       opt->margin);
    if (opt->resolution < 0 || opt->resolution > 1024)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_autocage: resolution must be 0 (automatic) or up to 1024, not %d",
                       opt->resolution);
    if (!isfinite(opt->closing) || opt->closing > 1)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_autocage: closing must be < 0 (automatic) or in [0, 1], not %g",
                       opt->closing);
    return CD_OK;
}

/* What the construction works with: the model's box, the margin and the voxel size. */
typedef struct {
    double lo[3], hi[3], diag, longest, margin, h;
    int res;
    int32_t target;
} autocage_plan;

/* Checks the model (finite coordinates, indices in range, some extent) and plans the grid. */
static cd_status autocage_plan_for(cd_context *ctx, const double *vertices, int32_t vertex_count,
                                   const int32_t *triangles, int32_t triangle_count, const cd_autocage_options *opt,
                                   autocage_plan *pl)
{
    for (int k = 0; k < 3; k++) {
        pl->lo[k] = DBL_MAX;
        pl->hi[k] = -DBL_MAX;
    }
    for (int32_t i = 0; i < vertex_count; i++)
        for (int k = 0; k < 3; k++) {
            double x = vertices[3 * (size_t)i + k];
            if (!isfinite(x)) return cd_fail(ctx, CD_ERR_INPUT, "model vertex %d has a non-finite coordinate", i);
            pl->lo[k] = fmin(pl->lo[k], x);
            pl->hi[k] = fmax(pl->hi[k], x);
        }
    for (int32_t f = 0; f < triangle_count; f++)
        for (int k = 0; k < 3; k++)
            if (triangles[3 * (size_t)f + k] < 0 || triangles[3 * (size_t)f + k] >= vertex_count)
                return cd_fail(ctx, CD_ERR_INPUT, "model triangle %d refers to vertex %d, but there are %d", f,
                               triangles[3 * (size_t)f + k], vertex_count);
    double ext[3] = {pl->hi[0] - pl->lo[0], pl->hi[1] - pl->lo[1], pl->hi[2] - pl->lo[2]};
    pl->diag = ac_norm(ext);
    pl->longest = fmax(ext[0], fmax(ext[1], ext[2]));
    if (!(pl->diag > 0) || !isfinite(pl->diag))
        return cd_fail(ctx, CD_ERR_INPUT, "the model has no extent (all vertices coincide)");
    pl->margin = fmax(opt->margin * pl->diag, 1e-6 * pl->diag);
    pl->target = (int32_t)opt->max_triangles; /* at most CD_MAX_COUNT (cd_autocage) */
    pl->res = opt->resolution;
    if (pl->res == 0) {
        pl->res = (int)(5 * sqrt((double)pl->target));
        if (pl->res < 48) pl->res = 48;
        if (pl->res > 128) pl->res = 128;
    }
    pl->h = pl->longest / pl->res;
    if (pl->margin > 6 * pl->h) pl->h = pl->margin / 6; /* a coarser grid suffices and keeps the dilation cheap */
    return CD_OK;
}

typedef struct {
    double vox, dec, val;
} autocage_times;

/* Attempts with a growing closing radius (automatic closing) until a
 * candidate passes the validation; best stays empty if none does. */
static cd_status search_cage(cd_context *ctx, const double *vertices, const int32_t *triangles, int32_t triangle_count,
                             const ac_bvh *bvh, const autocage_plan *pl, double closing_cells, int automatic,
                             int model_closed, double *model_volume, attempt_result *best, int *attempts,
                             double *used_closing, autocage_times *t)
{
    cd_status st = CD_OK;
    *used_closing = closing_cells;
    for (int a = 0; a < MAX_ATTEMPTS && st == CD_OK; a++) {
        attempt_result r;
        int need_more = 0;
        (*attempts)++;
        double next = closing_cells > 0 ? 2 * closing_cells : 2;
        int last = !automatic || a == MAX_ATTEMPTS - 1 || next > 0.5 * pl->res;
        st = attempt(ctx, vertices, triangles, triangle_count, bvh->p, bvh->n, bvh, pl->lo, pl->hi, pl->h, pl->margin,
                     closing_cells, pl->target, !last, model_closed ? NULL : model_volume, &need_more, &r, &t->vox,
                     &t->dec);
        if (st != CD_OK) break;
        if (r.v && !need_more) {
            double tv = cd_now();
            cd_status vst;
            int ok = validate(ctx, bvh, r.v, r.nv, r.t, r.nt, pl->margin, pl->h, &vst);
            t->val += cd_now() - tv;
            if (vst != CD_OK) {
                st = vst;
                free(r.v);
                free(r.t);
                break;
            }
            if (ok) {
                *best = r;
                *used_closing = closing_cells;
                break;
            }
            cd_log(ctx, CD_LOG_WARNING, "autocage: a candidate failed the final validation; trying again");
        }
        free(r.v);
        free(r.t);
        if (last) break;
        closing_cells = next;
    }
    return st;
}

/* Boxes around the points (axis-aligned and principal axes), grown by the
 * margin, are always valid: keeps one instead of best if it is smaller (or
 * if there is no best). */
static cd_status keep_smaller_box(cd_context *ctx, const ac_bvh *bvh, const autocage_plan *pl, attempt_result *best,
                                  int *fallback)
{
    for (int oriented = 0; oriented < 2; oriented++) {
        double *bv = NULL;
        int32_t *bt = NULL;
        if (!make_box(bvh, oriented, pl->margin * (1 + 1e-9) + 1e-12 * pl->diag, &bv, &bt))
            return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory allocating a bounding box cage");
        double bvol = fabs(mesh_volume(bv, bt, 12));
        if (!best->v || bvol < fabs(mesh_volume(best->v, best->t, best->nt))) {
            if (!best->v)
                cd_log(ctx, CD_LOG_WARNING,
                       "autocage: the budget of %d triangles could not be met by a tight cage; "
                       "using a bounding box",
                       pl->target);
            free(best->v);
            free(best->t);
            best->v = bv;
            best->t = bt;
            best->nv = 8;
            best->nt = 12;
            *fallback = 1;
        } else {
            free(bv);
            free(bt);
        }
    }
    return CD_OK;
}

/* cd_autocage with the options checked for their size and a full-size report */
static cd_status autocage_run(cd_context *ctx, const double *vertices, int32_t vertex_count, const int32_t *triangles,
                              int32_t triangle_count, const cd_autocage_options *options, double **cage_vertices,
                              int32_t *cage_vertex_count, int32_t **cage_triangles, int32_t *cage_triangle_count,
                              cd_autocage_report *report)
{
    double t_start = cd_now();
    if (cage_vertices) *cage_vertices = NULL;
    if (cage_triangles) *cage_triangles = NULL;
    if (cage_vertex_count) *cage_vertex_count = 0;
    if (cage_triangle_count) *cage_triangle_count = 0;
    if (!ctx || !cage_vertices || !cage_triangles || !cage_vertex_count || !cage_triangle_count)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_autocage: NULL context or output");
    if (!vertices || vertex_count < 1) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_autocage: no model vertices");
    if (triangle_count < 0 || (triangle_count > 0 && !triangles))
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_autocage: bad triangle array");
    cd_autocage_options opt;
    cd_status st = autocage_options(ctx, options, &opt);
    if (st != CD_OK) return st;
    autocage_plan pl;
    st = autocage_plan_for(ctx, vertices, vertex_count, triangles, triangle_count, &opt, &pl);
    if (st != CD_OK) return st;
    if (cd_report_progress(ctx, "autocage", 0)) return cd_fail(ctx, CD_ERR_CANCELLED, "autocage: cancelled");

    /* the points the cage must enclose: the vertices and samples of long triangles */
    autocage_times t = {0, 0, 0};
    double t0 = cd_now();
    double *pts = NULL;
    int32_t npts = 0;
    st = make_points(ctx, vertices, vertex_count, triangles, triangle_count, fmax(pl.margin, 0.5 * pl.h), &pts, &npts);
    if (st != CD_OK) return st;
    ac_bvh bvh;
    st = ac_bvh_build(ctx, &bvh, pts, npts);
    free(pts);
    if (st != CD_OK) return st;
    t.vox += cd_now() - t0;

    double model_volume = -1;
    int model_closed = closed_and_oriented(triangles, triangle_count);
    if (model_closed) model_volume = fabs(mesh_volume(vertices, triangles, triangle_count));
    int automatic = opt.closing < 0;
    attempt_result best = {0};
    int attempts = 0, fallback = 0;
    double used_closing = 0;
    st = search_cage(ctx, vertices, triangles, triangle_count, &bvh, &pl, automatic ? 0 : opt.closing * pl.diag / pl.h,
                     automatic, model_closed, &model_volume, &best, &attempts, &used_closing, &t);
    if (st == CD_OK) st = keep_smaller_box(ctx, &bvh, &pl, &best, &fallback);
    if (st != CD_OK) {
        ac_bvh_free(&bvh);
        free(best.v);
        free(best.t);
        return st;
    }
    if (report) {
        double tv = cd_now();
        fill_measures(&bvh, best.v, best.nv, best.t, best.nt, report);
        t.val += cd_now() - tv;
        report->resolution = (int)ceil(pl.longest / pl.h);
        report->attempts = attempts;
        report->fallback_box = fallback;
        report->diagonal = pl.diag;
        report->margin = pl.margin;
        report->closing = used_closing * pl.h;
        report->model_volume = model_volume > 0 ? model_volume : 0;
        report->model_volume_voxel = !model_closed;
        report->volume_ratio = report->model_volume > 0 ? report->cage_volume / report->model_volume : 0;
        report->seconds_voxels = t.vox;
        report->seconds_decimation = t.dec;
        report->seconds_validation = t.val;
        report->seconds = cd_now() - t_start;
    }
    ac_bvh_free(&bvh);
    cd_report_progress(ctx, "autocage", 1);
    *cage_vertices = best.v;
    *cage_triangles = best.t;
    *cage_vertex_count = best.nv;
    *cage_triangle_count = best.nt;
    return CD_OK;
}

static cd_status measure_run(cd_context *ctx, const double *vertices, int32_t vertex_count, const int32_t *triangles,
                             int32_t triangle_count, const double *cage_vertices, int32_t cage_vertex_count,
                             const int32_t *cage_triangles, int32_t cage_triangle_count, cd_autocage_report *report)
{
    double t_start = cd_now();
    if (!ctx || !report || !vertices || vertex_count < 1 || (triangle_count > 0 && !triangles) || triangle_count < 0 ||
        !cage_vertices || !cage_triangles || cage_vertex_count < 4 || cage_triangle_count < 4)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_autocage_measure: bad argument");
    for (int32_t f = 0; f < triangle_count; f++)
        for (int k = 0; k < 3; k++)
            if (triangles[3 * (size_t)f + k] < 0 || triangles[3 * (size_t)f + k] >= vertex_count)
                return cd_fail(ctx, CD_ERR_INPUT, "model triangle %d refers to vertex %d, but there are %d", f + 1,
                               triangles[3 * (size_t)f + k] + 1, vertex_count);
    for (int32_t f = 0; f < cage_triangle_count; f++)
        for (int k = 0; k < 3; k++)
            if (cage_triangles[3 * (size_t)f + k] < 0 || cage_triangles[3 * (size_t)f + k] >= cage_vertex_count)
                return cd_fail(ctx, CD_ERR_INPUT, "cage triangle %d refers to vertex %d, but there are %d", f + 1,
                               cage_triangles[3 * (size_t)f + k] + 1, cage_vertex_count);
    double lo[3] = {DBL_MAX, DBL_MAX, DBL_MAX}, hi[3] = {-DBL_MAX, -DBL_MAX, -DBL_MAX};
    for (int32_t i = 0; i < vertex_count; i++)
        for (int k = 0; k < 3; k++) {
            double x = vertices[3 * (size_t)i + k];
            if (!isfinite(x)) return cd_fail(ctx, CD_ERR_INPUT, "model vertex %d has a non-finite coordinate", i + 1);
            lo[k] = fmin(lo[k], x);
            hi[k] = fmax(hi[k], x);
        }
    double ext[3] = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
    double diag = ac_norm(ext), longest = fmax(ext[0], fmax(ext[1], ext[2]));
    if (!(diag > 0)) return cd_fail(ctx, CD_ERR_INPUT, "the model has no extent (all vertices coincide)");
    ac_bvh bvh;
    cd_status st = ac_bvh_build(ctx, &bvh, vertices, vertex_count);
    if (st != CD_OK) return st;
    ac_validation val;
    st = ac_bvh_validate(ctx, &bvh, cage_vertices, cage_triangles, cage_triangle_count, 0, &val);
    if (st != CD_OK) {
        ac_bvh_free(&bvh);
        return st;
    }
    fill_measures(&bvh, cage_vertices, cage_vertex_count, cage_triangles, cage_triangle_count, report);
    ac_bvh_free(&bvh);
    report->outside_count = val.outside;
    report->diagonal = diag;
    int closed = closed_and_oriented(triangles, triangle_count);
    double model_volume = 0;
    if (closed) model_volume = fabs(mesh_volume(vertices, triangles, triangle_count));
    else {
        /* voxel estimate: 128 cells on the longest axis */
        ac_vox g;
        st = ac_vox_init(ctx, &g, lo, hi, longest / 128, 2);
        if (st != CD_OK) return st;
        ac_vox_mark_triangles(&g, vertices, triangles, triangle_count);
        st = ac_vox_vote(ctx, &g, vertices, triangles, triangle_count);
        if (st == CD_OK) model_volume = ac_vox_model_volume(ctx, &g);
        ac_vox_free(&g);
        if (st != CD_OK) return st;
    }
    report->model_volume = model_volume;
    report->model_volume_voxel = !closed;
    report->volume_ratio = model_volume > 0 ? report->cage_volume / model_volume : 0;
    report->seconds = report->seconds_validation = cd_now() - t_start;
    return CD_OK;
}

#define REPORT_MIN CD_STRUCT_MIN(cd_autocage_report, seconds_validation)

/* The public counts are int64_t; the construction works in int32_t. */
static cd_status counts_in_range(cd_context *ctx, const char *fn, int64_t vertex_count, int64_t triangle_count)
{
    if (cd_check_max_count(ctx, fn, "vertex", vertex_count) != CD_OK ||
        cd_check_max_count(ctx, fn, "triangle", triangle_count) != CD_OK)
        return CD_ERR_ARGUMENT;
    return CD_OK;
}

static int32_t narrow(int64_t count) { return count < 0 ? -1 : (int32_t)count; }

cd_status cd_autocage(cd_context *ctx, const double *vertices, int64_t vertex_count, const int32_t *triangles,
                      int64_t triangle_count, const cd_autocage_options *options, double **cage_vertices,
                      int64_t *cage_vertex_count, int32_t **cage_triangles, int64_t *cage_triangle_count,
                      cd_autocage_report *report)
{
    if (cage_vertices) *cage_vertices = NULL;
    if (cage_triangles) *cage_triangles = NULL;
    if (cage_vertex_count) *cage_vertex_count = 0;
    if (cage_triangle_count) *cage_triangle_count = 0;
    if (counts_in_range(ctx, "cd_autocage", vertex_count, triangle_count) != CD_OK) return CD_ERR_ARGUMENT;
    if (options && cd_struct_size_check(ctx, NULL, 0, "cd_autocage: options", options,
                                        CD_STRUCT_MIN(cd_autocage_options, closing), sizeof *options) != CD_OK)
        return CD_ERR_ARGUMENT;
    if (report &&
        cd_struct_size_check(ctx, NULL, 0, "cd_autocage: report", report, REPORT_MIN, sizeof *report) != CD_OK)
        return CD_ERR_ARGUMENT;
    cd_autocage_options opt;
    cd_autocage_options_init(&opt);
    if (options) cd_struct_read(&opt, sizeof opt, options);
    if (opt.max_triangles > CD_MAX_COUNT) opt.max_triangles = CD_MAX_COUNT; /* no budget is that large */
    cd_autocage_report full;
    int32_t nv = 0, nt = 0;
    cd_status st = autocage_run(ctx, vertices, narrow(vertex_count), triangles, narrow(triangle_count), &opt,
                                cage_vertices, cage_vertex_count ? &nv : NULL, cage_triangles,
                                cage_triangle_count ? &nt : NULL, report ? &full : NULL);
    if (st != CD_OK) return st;
    *cage_vertex_count = nv;
    *cage_triangle_count = nt;
    if (report) {
        full.struct_size = sizeof full;
        cd_struct_write(report, &full, sizeof full);
    }
    return CD_OK;
}

cd_status cd_autocage_measure(cd_context *ctx, const double *vertices, int64_t vertex_count, const int32_t *triangles,
                              int64_t triangle_count, const double *cage_vertices, int64_t cage_vertex_count,
                              const int32_t *cage_triangles, int64_t cage_triangle_count, cd_autocage_report *report)
{
    if (counts_in_range(ctx, "cd_autocage_measure", vertex_count, triangle_count) != CD_OK ||
        counts_in_range(ctx, "cd_autocage_measure", cage_vertex_count, cage_triangle_count) != CD_OK)
        return CD_ERR_ARGUMENT;
    if (report &&
        cd_struct_size_check(ctx, NULL, 0, "cd_autocage_measure: report", report, REPORT_MIN, sizeof *report) != CD_OK)
        return CD_ERR_ARGUMENT;
    cd_autocage_report full;
    cd_status st = measure_run(ctx, vertices, narrow(vertex_count), triangles, narrow(triangle_count), cage_vertices,
                               narrow(cage_vertex_count), cage_triangles, narrow(cage_triangle_count),
                               report ? &full : NULL);
    if (st == CD_OK && report) {
        full.struct_size = sizeof full;
        cd_struct_write(report, &full, sizeof full);
    }
    return st;
}
