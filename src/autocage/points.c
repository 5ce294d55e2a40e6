/* Bounding-sphere tree over the model points (vertices and samples) and the
 * exact checks the cage generator relies on:
 *
 *  - ac_bvh_check_star: a local change of a cage that already encloses every
 *    point with clearance >= margin keeps that property iff every point is
 *    >= margin from the new faces and no point lies in the region swept
 *    between the old and new faces (winding number of old minus new is 0).
 *    Nodes whose sphere is clear of both face sets have one winding number:
 *    one solid-angle sum decides the whole node.
 *  - ac_bvh_validate: the same for a whole cage.
 *  - ac_bvh_nearest: nearest point distance (cage-to-model distances). */
#include "autocage/autocage.h"
#include <float.h>
#include <stdlib.h>
#include <string.h>

#define LEAF 8
#define STACK 512

static void quickselect(int32_t *idx, int32_t n, int32_t k, const double *p, int axis)
{
    int32_t lo = 0, hi = n - 1;
    while (hi > lo) {
        double pivot = p[3 * (size_t)idx[(lo + hi) / 2] + axis];
        int32_t i = lo, j = hi;
        while (i <= j) {
            while (p[3 * (size_t)idx[i] + axis] < pivot) i++;
            while (p[3 * (size_t)idx[j] + axis] > pivot) j--;
            if (i <= j) {
                int32_t s = idx[i];
                idx[i] = idx[j];
                idx[j] = s;
                i++;
                j--;
            }
        }
        if (k <= j) hi = j;
        else if (k >= i) lo = i;
        else return;
    }
}

cd_status ac_bvh_build(cd_context *ctx, ac_bvh *b, const double *pts, int32_t n)
{
    memset(b, 0, sizeof *b);
    if (n < 1) return cd_fail(ctx, CD_ERR_ARGUMENT, "autocage: no points");
    int32_t cap = 2 * (n / (LEAF / 2) + 1) + 1;
    int32_t *idx = cd_malloc_array((size_t)n, sizeof(int32_t));
    b->node = cd_malloc_array((size_t)cap, sizeof(ac_node));
    b->p = cd_malloc_array((size_t)n * 3, sizeof(double));
    if (!idx || !b->node || !b->p) {
        free(idx);
        ac_bvh_free(b);
        return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (point tree for %d points)", n);
    }
    for (int32_t i = 0; i < n; i++) idx[i] = i;
    int32_t stack[STACK], sp = 0;
    b->nodes = 1;
    b->node[0].first = 0;
    b->node[0].count = n;
    stack[sp++] = 0;
    while (sp) {
        ac_node *nd = &b->node[stack[--sp]];
        double lo[3] = {DBL_MAX, DBL_MAX, DBL_MAX}, hi[3] = {-DBL_MAX, -DBL_MAX, -DBL_MAX};
        for (int32_t i = nd->first; i < nd->first + nd->count; i++)
            for (int k = 0; k < 3; k++) {
                double x = pts[3 * (size_t)idx[i] + k];
                lo[k] = ac_min(lo[k], x);
                hi[k] = ac_max(hi[k], x);
            }
        memcpy(nd->lo, lo, sizeof lo);
        memcpy(nd->hi, hi, sizeof hi);
        if (nd->count <= LEAF || b->nodes + 2 > cap || sp + 2 > STACK) {
            nd->child = -1;
            continue;
        }
        int axis = 0;
        for (int k = 1; k < 3; k++)
            if (hi[k] - lo[k] > hi[axis] - lo[axis]) axis = k;
        int32_t half = nd->count / 2;
        quickselect(idx + nd->first, nd->count, half, pts, axis);
        int32_t c = b->nodes;
        b->nodes += 2;
        nd->child = c;
        b->node[c].first = nd->first;
        b->node[c].count = half;
        b->node[c + 1].first = nd->first + half;
        b->node[c + 1].count = nd->count - half;
        stack[sp++] = c + 1;
        stack[sp++] = c;
    }
    for (int32_t i = 0; i < n; i++) memcpy(b->p + 3 * (size_t)i, pts + 3 * (size_t)idx[i], 3 * sizeof(double));
    free(idx);
    b->n = n;
    for (int32_t i = 0; i < b->nodes; i++) {
        ac_node *nd = &b->node[i];
        double r2 = 0;
        for (int k = 0; k < 3; k++) nd->c[k] = 0.5 * (nd->lo[k] + nd->hi[k]);
        for (int32_t j = nd->first; j < nd->first + nd->count; j++)
            r2 = ac_max(r2, ac_dist2(nd->c, b->p + 3 * (size_t)j));
        nd->r = sqrt(r2) * (1 + 1e-12);
        nd->n[0] = nd->n[1] = nd->n[2] = 0;
        nd->s0 = -DBL_MAX;
        nd->s1 = DBL_MAX;
        if (nd->child >= 0 || nd->count < 3) continue;
        /* slab of the leaf: normal = least principal axis of its points */
        double mean[3] = {0, 0, 0}, C[3][3] = {{0}}, V[3][3], w[3];
        for (int32_t j = nd->first; j < nd->first + nd->count; j++)
            for (int k = 0; k < 3; k++) mean[k] += b->p[3 * (size_t)j + k] / nd->count;
        for (int32_t j = nd->first; j < nd->first + nd->count; j++) {
            double q[3];
            ac_sub(q, b->p + 3 * (size_t)j, mean);
            for (int r = 0; r < 3; r++)
                for (int c = 0; c < 3; c++) C[r][c] += q[r] * q[c];
        }
        ac_jacobi3(C, V, w);
        int kmin = w[0] <= w[1] && w[0] <= w[2] ? 0 : w[1] <= w[2] ? 1 : 2;
        double len = sqrt(V[0][kmin] * V[0][kmin] + V[1][kmin] * V[1][kmin] + V[2][kmin] * V[2][kmin]);
        if (!(len > 0)) continue;
        for (int k = 0; k < 3; k++) nd->n[k] = V[k][kmin] / len;
        double s0 = DBL_MAX, s1 = -DBL_MAX;
        for (int32_t j = nd->first; j < nd->first + nd->count; j++) {
            double s = ac_dot(nd->n, b->p + 3 * (size_t)j);
            s0 = ac_min(s0, s);
            s1 = ac_max(s1, s);
        }
        double pad = 1e-12 * (fabs(s0) + fabs(s1) + nd->r);
        nd->s0 = s0 - pad;
        nd->s1 = s1 + pad;
    }
    return CD_OK;
}

void ac_bvh_free(ac_bvh *b)
{
    if (!b) return;
    free(b->node);
    free(b->p);
    memset(b, 0, sizeof *b);
}

void ac_tri_set(ac_tri *t, const double a[3], const double b[3], const double c[3])
{
    memcpy(t->a, a, sizeof t->a);
    memcpy(t->b, b, sizeof t->b);
    memcpy(t->c, c, sizeof t->c);
    for (int k = 0; k < 3; k++) {
        t->lo[k] = ac_min(a[k], ac_min(b[k], c[k]));
        t->hi[k] = ac_max(a[k], ac_max(b[k], c[k]));
    }
    ac_tri_normal(t->n, a, b, c);
    double l = ac_norm(t->n);
    if (l > 0)
        for (int k = 0; k < 3; k++) t->n[k] /= l;
    else t->n[0] = t->n[1] = t->n[2] = 0;
    t->d = -ac_dot(t->n, a);
}

static inline double box_dist2(const double x[3], const double lo[3], const double hi[3])
{
    double d = 0;
    for (int k = 0; k < 3; k++) {
        double g = x[k] < lo[k] ? lo[k] - x[k] : x[k] > hi[k] ? x[k] - hi[k] : 0;
        d += g * g;
    }
    return d;
}

static inline int boxes_overlap(const double alo[3], const double ahi[3], const double blo[3], const double bhi[3])
{
    return alo[0] <= bhi[0] && blo[0] <= ahi[0] && alo[1] <= bhi[1] && blo[1] <= ahi[1] && alo[2] <= bhi[2] &&
           blo[2] <= ahi[2];
}

static inline int in_box(const double x[3], const double lo[3], const double hi[3])
{
    return x[0] >= lo[0] && x[0] <= hi[0] && x[1] >= lo[1] && x[1] <= hi[1] && x[2] >= lo[2] && x[2] <= hi[2];
}

static double min_d2(const ac_tri *t, int n, const double x[3])
{
    double best = DBL_MAX;
    for (int i = 0; i < n; i++) {
        if (box_dist2(x, t[i].lo, t[i].hi) >= best) continue;
        double d = ac_point_tri_dist2(x, t[i].a, t[i].b, t[i].c);
        if (d < best) best = d;
    }
    return best;
}

/* 1 if some triangle is closer to x than sqrt(thr2). */
static int any_within(const ac_tri *t, int n, const double x[3], double thr2)
{
    for (int i = 0; i < n; i++) {
        double pd = ac_dot(t[i].n, x) + t[i].d;
        if (pd * pd >= thr2 || box_dist2(x, t[i].lo, t[i].hi) >= thr2) continue;
        if (ac_point_tri_dist2(x, t[i].a, t[i].b, t[i].c) < thr2) return 1;
    }
    return 0;
}

static double solid_sum(const ac_tri *t, int n, const double x[3])
{
    double s = 0;
    for (int i = 0; i < n; i++) s += ac_solid_angle(x, t[i].a, t[i].b, t[i].c);
    return s;
}

static double winding_delta(const ac_star *s, const double x[3])
{
    return (solid_sum(s->nw, s->nnew, x) - solid_sum(s->old, s->nold, x)) / (4 * CD_PI);
}

int ac_bvh_check_star(const ac_bvh *b, const ac_star *s, double m, double *deficit)
{
    double qlo[3], qhi[3];
    for (int k = 0; k < 3; k++) {
        qlo[k] = s->lo[k] - m;
        qhi[k] = s->hi[k] + m;
    }
    /* stack entries: node * 2 + 1 if the node's winding is already known */
    int32_t stack[STACK];
    int sp = 0;
    stack[sp++] = 0;
    double worst = 0, m2 = m * m;
    int clear_fail = 0;
    double last_p[3] = {0, 0, 0}, last_r = -1, last_delta = 0;
    while (sp) {
        int32_t e = stack[--sp];
        const ac_node *nd = &b->node[e >> 1];
        int known = e & 1;
        if (!boxes_overlap(nd->lo, nd->hi, qlo, qhi)) continue;
        double thr = m + nd->r;
        int clear = !any_within(s->nw, s->nnew, nd->c, thr * thr);
        if (!known && !clear_fail) {
            if (!boxes_overlap(nd->lo, nd->hi, s->lo, s->hi)) known = 1; /* outside the swept hull */
            else {
                double r2 = nd->r * nd->r * (1 + 1e-12);
                if (!any_within(s->nw, s->nnew, nd->c, r2) && !any_within(s->old, s->nold, nd->c, r2)) {
                    /* the ball meets neither face set: one winding number */
                    if (fabs(winding_delta(s, nd->c)) > 0.5) return AC_FAIL_SWALLOW;
                    known = 1;
                }
            }
        }
        if (clear && (known || clear_fail)) continue;
        if (nd->child >= 0) {
            stack[sp++] = nd->child * 2 + known;
            stack[sp++] = (nd->child + 1) * 2 + known;
            continue;
        }
        /* a leaf: the faces its sphere and its slab cannot clear */
        ac_tri active[AC_MAX_STAR];
        int nact = 0;
        if (!clear)
            for (int f = 0; f < s->nnew; f++) {
                const ac_tri *t = &s->nw[f];
                double ta = ac_dot(nd->n, t->a), tb = ac_dot(nd->n, t->b), tc = ac_dot(nd->n, t->c);
                double t0 = ac_min(ta, ac_min(tb, tc)), t1 = ac_max(ta, ac_max(tb, tc));
                if (t0 - nd->s1 >= m || nd->s0 - t1 >= m) continue;
                if (!any_within(t, 1, nd->c, thr * thr)) continue;
                active[nact++] = *t;
            }
        for (int32_t i = nd->first; i < nd->first + nd->count; i++) {
            const double *p = b->p + 3 * (size_t)i;
            if (nact && in_box(p, qlo, qhi) && any_within(active, nact, p, m2)) {
                if (!deficit) return AC_FAIL_CLEAR;
                clear_fail = 1;
                worst = ac_max(worst, m - sqrt(min_d2(active, nact, p)));
                continue;
            }
            if (known || clear_fail || !in_box(p, s->lo, s->hi)) continue;
            if (last_r > 0 && ac_dist2(p, last_p) < last_r * last_r) {
                if (fabs(last_delta) > 0.5) return AC_FAIL_SWALLOW;
                continue;
            }
            double delta = winding_delta(s, p);
            if (fabs(delta) > 0.5) return AC_FAIL_SWALLOW;
            last_r = sqrt(ac_min(min_d2(s->nw, s->nnew, p), min_d2(s->old, s->nold, p)));
            memcpy(last_p, p, sizeof last_p);
            last_delta = delta;
        }
    }
    if (clear_fail) {
        if (deficit) *deficit = worst;
        return AC_FAIL_CLEAR;
    }
    return AC_OK;
}

/* A small bounding-box tree over cage triangles for nearest-face queries. */
typedef struct ftree_node {
    double lo[3], hi[3];
    int32_t child, first, count; /* child, child + 1; or faces first.. of the order */
} ftree_node;
typedef struct ftree {
    ftree_node *node;
    int32_t nodes;
    ac_tri *t; /* faces in tree order */
} ftree;

static int ftree_build(ftree *ft, const ac_tri *t, int32_t n)
{
    memset(ft, 0, sizeof *ft);
    int32_t *idx = malloc(sizeof(int32_t) * (size_t)n);
    double *cen = malloc(sizeof(double) * 3 * (size_t)n);
    ft->node = malloc(sizeof(ftree_node) * (size_t)(2 * n + 1));
    ft->t = malloc(sizeof(ac_tri) * (size_t)n);
    if (!idx || !cen || !ft->node || !ft->t) {
        free(idx);
        free(cen);
        free(ft->node);
        free(ft->t);
        return 0;
    }
    for (int32_t i = 0; i < n; i++) {
        idx[i] = i;
        for (int k = 0; k < 3; k++) cen[3 * (size_t)i + k] = (t[i].a[k] + t[i].b[k] + t[i].c[k]) / 3;
    }
    int32_t stack[STACK];
    int sp = 0;
    ft->nodes = 1;
    ft->node[0].first = 0;
    ft->node[0].count = n;
    stack[sp++] = 0;
    while (sp) {
        ftree_node *nd = &ft->node[stack[--sp]];
        for (int k = 0; k < 3; k++) {
            nd->lo[k] = DBL_MAX;
            nd->hi[k] = -DBL_MAX;
        }
        for (int32_t i = nd->first; i < nd->first + nd->count; i++)
            for (int k = 0; k < 3; k++) {
                nd->lo[k] = ac_min(nd->lo[k], t[idx[i]].lo[k]);
                nd->hi[k] = ac_max(nd->hi[k], t[idx[i]].hi[k]);
            }
        if (nd->count <= 4 || sp + 2 > STACK) {
            nd->child = -1;
            continue;
        }
        int axis = 0;
        for (int k = 1; k < 3; k++)
            if (nd->hi[k] - nd->lo[k] > nd->hi[axis] - nd->lo[axis]) axis = k;
        int32_t half = nd->count / 2;
        quickselect(idx + nd->first, nd->count, half, cen, axis);
        int32_t c = ft->nodes;
        ft->nodes += 2;
        nd->child = c;
        ft->node[c].first = nd->first;
        ft->node[c].count = half;
        ft->node[c + 1].first = nd->first + half;
        ft->node[c + 1].count = nd->count - half;
        stack[sp++] = c;
        stack[sp++] = c + 1;
    }
    for (int32_t i = 0; i < n; i++) ft->t[i] = t[idx[i]];
    free(idx);
    free(cen);
    return 1;
}

static void ftree_free(ftree *ft)
{
    free(ft->node);
    free(ft->t);
}

/* Squared distance from x to the nearest face. */
static double ftree_d2(const ftree *ft, const double x[3])
{
    double best = DBL_MAX;
    int32_t stack[STACK];
    int sp = 0;
    stack[sp++] = 0;
    while (sp) {
        const ftree_node *nd = &ft->node[stack[--sp]];
        if (box_dist2(x, nd->lo, nd->hi) >= best) continue;
        if (nd->child >= 0) {
            const ftree_node *a = &ft->node[nd->child], *b2 = &ft->node[nd->child + 1];
            int near_first = box_dist2(x, a->lo, a->hi) <= box_dist2(x, b2->lo, b2->hi);
            stack[sp++] = near_first ? nd->child + 1 : nd->child;
            stack[sp++] = near_first ? nd->child : nd->child + 1;
            continue;
        }
        double d = min_d2(ft->t + nd->first, nd->count, x);
        if (d < best) best = d;
    }
    return best;
}

cd_status ac_bvh_validate(cd_context *ctx, const ac_bvh *b, const double *cv, const int32_t *ct, int32_t nt,
                          double margin, ac_validation *out)
{
    memset(out, 0, sizeof *out);
    out->min_clearance = DBL_MAX;
    ac_tri *t = cd_malloc_array((size_t)nt, sizeof(ac_tri));
    if (!t) return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (validation)");
    for (int32_t f = 0; f < nt; f++)
        ac_tri_set(&t[f], cv + 3 * (size_t)ct[3 * f], cv + 3 * (size_t)ct[3 * f + 1], cv + 3 * (size_t)ct[3 * f + 2]);
    ftree ft;
    if (!ftree_build(&ft, t, nt)) {
        free(t);
        return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (validation)");
    }
    /* stack of (node, known winding: 0 unknown, 1 inside once, 2 outside, 3 more than once) */
    int32_t stack[STACK], kstack[STACK];
    int sp = 0;
    stack[sp] = 0;
    kstack[sp++] = 0;
    double last_p[3] = {0, 0, 0}, last_r = -1, last_w = 0;
    while (sp) {
        sp--;
        const ac_node *nd = &b->node[stack[sp]];
        int known = kstack[sp];
        double d = sqrt(ftree_d2(&ft, nd->c));
        if (!known && d > nd->r) {
            /* the ball misses the cage: one winding number for the subtree */
            double w = solid_sum(t, nt, nd->c) / (4 * CD_PI);
            known = w < 0.5 ? 2 : w > 1.5 ? 3 : 1;
        }
        if (known && d - nd->r >= margin) {
            if (known == 2) out->outside += nd->count;
            if (known == 3) out->multiple += nd->count;
            out->min_clearance = ac_min(out->min_clearance, d - nd->r);
            continue;
        }
        if (nd->child >= 0 && sp + 2 <= STACK) {
            stack[sp] = nd->child;
            kstack[sp++] = known;
            stack[sp] = nd->child + 1;
            kstack[sp++] = known;
            continue;
        }
        for (int32_t i = nd->first; i < nd->first + nd->count; i++) {
            const double *p = b->p + 3 * (size_t)i;
            double dp = sqrt(ftree_d2(&ft, p));
            out->min_clearance = ac_min(out->min_clearance, dp);
            if (dp < margin) out->too_close++;
            int k = known;
            if (!k) {
                double w;
                if (last_r > 0 && ac_dist2(p, last_p) < last_r * last_r) w = last_w;
                else {
                    w = solid_sum(t, nt, p) / (4 * CD_PI);
                    last_r = dp;
                    last_w = w;
                    memcpy(last_p, p, sizeof last_p);
                }
                k = w < 0.5 ? 2 : w > 1.5 ? 3 : 1;
            }
            if (k == 2) out->outside++;
            if (k == 3) out->multiple++;
        }
    }
    ftree_free(&ft);
    free(t);
    return CD_OK;
}

double ac_bvh_nearest(const ac_bvh *b, const double q[3])
{
    double best = DBL_MAX;
    int32_t stack[STACK];
    int sp = 0;
    stack[sp++] = 0;
    while (sp) {
        const ac_node *nd = &b->node[stack[--sp]];
        double lb = box_dist2(q, nd->lo, nd->hi);
        if (lb >= best) continue;
        if (nd->child >= 0) {
            const ac_node *c0 = &b->node[nd->child], *c1 = &b->node[nd->child + 1];
            double d0 = ac_dist2(q, c0->c), d1 = ac_dist2(q, c1->c);
            /* nearer child last, so it is visited first */
            if (d0 < d1) {
                stack[sp++] = nd->child + 1;
                stack[sp++] = nd->child;
            } else {
                stack[sp++] = nd->child;
                stack[sp++] = nd->child + 1;
            }
            continue;
        }
        for (int32_t i = nd->first; i < nd->first + nd->count; i++) {
            double d = ac_dist2(q, b->p + 3 * (size_t)i);
            if (d < best) best = d;
        }
    }
    return sqrt(best);
}
