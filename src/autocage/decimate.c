/* Constrained simplification of the voxel cage.
 *
 * Quadric-error edge collapse (Garland & Heckbert; pseudo-inverse placement
 * around the edge midpoint, Lindstrom) driven by a per-vertex priority queue.
 * A collapse is carried out only if it
 *   - keeps a closed 2-manifold: the edge has two faces, its endpoints have
 *     exactly the two opposite vertices as common neighbours, and those keep
 *     at least three neighbours (link condition);
 *   - makes no degenerate, flipped, sliver or folded face;
 *   - makes no face come within eps of a face it does not share a vertex
 *     with, nor overlap a face it shares one vertex with (face grid);
 *   - keeps every model point at least the margin from the new faces and on
 *     the same side (ac_bvh_check_star: exact, no sampling).
 * A collapse refused only for clearance is retried with the vertex pushed
 * outward by the deficit.  After the budget is met, vertices are moved
 * inward along their normals as far as the same checks allow (tightening). */
#include "autocage/autocage.h"
#include <assert.h>
#include <float.h>
#include <stdlib.h>
#include <string.h>

/* Shape limits, normal and relaxed (used once the normal ones stall):
 * slivers below QMIN must not get worse; a face may turn by at most
 * acos(FLIP_COS) in one step; neighbouring faces keep a dihedral angle of
 * at least acos(-FOLD_COS). */
static const double QMIN[2] = {0.08, 0.02}, FLIP_COS[2] = {0.2, 0.0}, FOLD_COS[2] = {-0.8, -0.95};
#define MAX_GRID_CELLS (1 << 21)

typedef struct fgrid {
    double origin[3], cell;
    int n[3];
    ac_ilist *cells;
    size_t ncells;
} fgrid;

typedef struct change {
    int32_t W;       /* the vertex that moves (the kept one of a collapse) */
    int32_t removed; /* the vertex that disappears, -1 for a move */
    double P[3];     /* new position of W */
    int nold, nnew;
    int32_t old[AC_MAX_STAR];
    int32_t nt[AC_MAX_STAR][3];
    int32_t orig[AC_MAX_STAR]; /* old face each new face comes from */
} change;

typedef struct dec {
    cd_context *ctx;
    const ac_bvh *bvh;
    ac_decimate_params prm;
    double eps_far, eps_share;
    int32_t nv, nf, fcap;
    double *pos, *quad;
    int32_t *fv;
    uint8_t *fdead, *vdead;
    ac_ilist *vf;
    ac_ilist *failed;
    int32_t live_f;
    fgrid grid;
    int32_t grid_faces;
    int32_t *fmark, mark;
    int32_t *oldmark, oldstamp;
    int32_t *heap, *hpos, *hpartner, hn;
    double *hcost;
    ac_star star;
    change ch;
    int oom;
    int64_t checks, fails[6], collapses, moves, outward, flips;
    int relax; /* 0 normal shape limits, 1 relaxed */
    double vol_weight;
} dec;

static double signed_vol6(const double *o, const double *a, const double *b, const double *c);

/* ------------------------------------------------------------------ */
/* Quadrics.                                                            */

static double q_eval(const double q[10], const double x[3])
{
    return q[0] * x[0] * x[0] + 2 * q[1] * x[0] * x[1] + 2 * q[2] * x[0] * x[2] + q[4] * x[1] * x[1] +
           2 * q[5] * x[1] * x[2] + q[7] * x[2] * x[2] + 2 * (q[3] * x[0] + q[6] * x[1] + q[8] * x[2]) + q[9];
}

void ac_jacobi3(double A[3][3], double V[3][3], double w[3])
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) V[i][j] = i == j;
    for (int sweep = 0; sweep < 30; sweep++) {
        double off = A[0][1] * A[0][1] + A[0][2] * A[0][2] + A[1][2] * A[1][2];
        double diag = A[0][0] * A[0][0] + A[1][1] * A[1][1] + A[2][2] * A[2][2];
        if (off <= 1e-30 * diag || off == 0) break;
        static const int PAIRS[3][2] = {{0, 1}, {0, 2}, {1, 2}};
        for (int r = 0; r < 3; r++) {
            int p = PAIRS[r][0], q = PAIRS[r][1];
            if (A[p][q] == 0) continue;
            double theta = (A[q][q] - A[p][p]) / (2 * A[p][q]);
            double t = (theta >= 0 ? 1 : -1) / (fabs(theta) + sqrt(theta * theta + 1));
            double c = 1 / sqrt(t * t + 1), s = t * c;
            for (int k = 0; k < 3; k++) {
                double akp = A[k][p], akq = A[k][q];
                A[k][p] = c * akp - s * akq;
                A[k][q] = s * akp + c * akq;
            }
            for (int k = 0; k < 3; k++) {
                double apk = A[p][k], aqk = A[q][k];
                A[p][k] = c * apk - s * aqk;
                A[q][k] = s * apk + c * aqk;
            }
            for (int k = 0; k < 3; k++) {
                double vkp = V[k][p], vkq = V[k][q];
                V[k][p] = c * vkp - s * vkq;
                V[k][q] = s * vkp + c * vkq;
            }
        }
    }
    for (int i = 0; i < 3; i++) w[i] = A[i][i];
}

/* Minimiser of the quadric nearest to ref (pseudo-inverse). */
static void q_optimum(const double q[10], const double ref[3], double out[3])
{
    double A[3][3] = {{q[0], q[1], q[2]}, {q[1], q[4], q[5]}, {q[2], q[5], q[7]}};
    double r[3];
    for (int i = 0; i < 3; i++) r[i] = -(A[i][0] * ref[0] + A[i][1] * ref[1] + A[i][2] * ref[2]);
    r[0] -= q[3];
    r[1] -= q[6];
    r[2] -= q[8];
    /* well-conditioned (lambda_min >= 4 det / trace^2 > 1e-3 trace >=
     * 1e-3 lambda_max): the pseudo-inverse is the inverse */
    double tr = A[0][0] + A[1][1] + A[2][2];
    double c00 = A[1][1] * A[2][2] - A[1][2] * A[2][1], c01 = A[1][2] * A[2][0] - A[1][0] * A[2][2],
           c02 = A[1][0] * A[2][1] - A[1][1] * A[2][0];
    double det = A[0][0] * c00 + A[0][1] * c01 + A[0][2] * c02;
    if (tr > 0 && det > 1e-3 * tr * tr * tr / 4) {
        double c11 = A[0][0] * A[2][2] - A[0][2] * A[2][0], c12 = A[0][1] * A[2][0] - A[0][0] * A[2][1],
               c22 = A[0][0] * A[1][1] - A[0][1] * A[1][0];
        double x0 = (c00 * r[0] + c01 * r[1] + c02 * r[2]) / det;
        double x1 = (c01 * r[0] + c11 * r[1] + c12 * r[2]) / det;
        double x2 = (c02 * r[0] + c12 * r[1] + c22 * r[2]) / det;
        out[0] = ref[0] + x0;
        out[1] = ref[1] + x1;
        out[2] = ref[2] + x2;
        return;
    }
    double V[3][3], w[3], M[3][3];
    memcpy(M, A, sizeof M);
    ac_jacobi3(M, V, w);
    double wmax = ac_max(fabs(w[0]), ac_max(fabs(w[1]), fabs(w[2])));
    memcpy(out, ref, 3 * sizeof(double));
    if (!(wmax > 0)) return;
    for (int i = 0; i < 3; i++) {
        if (w[i] <= 1e-3 * wmax) continue;
        double proj = (V[0][i] * r[0] + V[1][i] * r[1] + V[2][i] * r[2]) / w[i];
        for (int k = 0; k < 3; k++) out[k] += proj * V[k][i];
    }
}

static void face_quadric(const double *a, const double *b, const double *c, double q[10])
{
    double n[3];
    ac_tri_normal(n, a, b, c);
    double len = ac_norm(n);
    memset(q, 0, 10 * sizeof(double));
    if (!(len > 0)) return;
    double area = 0.5 * len;
    for (int k = 0; k < 3; k++) n[k] /= len;
    double d = -ac_dot(n, a);
    q[0] = area * n[0] * n[0];
    q[1] = area * n[0] * n[1];
    q[2] = area * n[0] * n[2];
    q[3] = area * n[0] * d;
    q[4] = area * n[1] * n[1];
    q[5] = area * n[1] * n[2];
    q[6] = area * n[1] * d;
    q[7] = area * n[2] * n[2];
    q[8] = area * n[2] * d;
    q[9] = area * d * d;
}

/* ------------------------------------------------------------------ */
/* Mesh and face grid.                                                  */

static const double *P(const dec *d, int32_t v) { return d->pos + 3 * (size_t)v; }

static void grid_range(const fgrid *g, const double lo[3], const double hi[3], int r0[3], int r1[3])
{
    for (int k = 0; k < 3; k++) {
        double a = floor((lo[k] - g->origin[k]) / g->cell), b = floor((hi[k] - g->origin[k]) / g->cell);
        r0[k] = a < 0 ? 0 : a > g->n[k] - 1 ? g->n[k] - 1 : (int)a;
        r1[k] = b < 0 ? 0 : b > g->n[k] - 1 ? g->n[k] - 1 : (int)b;
    }
}

static void face_box(const dec *d, int32_t f, double lo[3], double hi[3])
{
    const double *a = P(d, d->fv[3 * f]), *b = P(d, d->fv[3 * f + 1]), *c = P(d, d->fv[3 * f + 2]);
    for (int k = 0; k < 3; k++) {
        lo[k] = ac_min(a[k], ac_min(b[k], c[k]));
        hi[k] = ac_max(a[k], ac_max(b[k], c[k]));
    }
}

static void grid_insert(dec *d, int32_t f)
{
    fgrid *g = &d->grid;
    double lo[3], hi[3];
    face_box(d, f, lo, hi);
    int r0[3], r1[3];
    grid_range(g, lo, hi, r0, r1);
    for (int z = r0[2]; z <= r1[2]; z++)
        for (int y = r0[1]; y <= r1[1]; y++)
            for (int x = r0[0]; x <= r1[0]; x++) {
                size_t c = (size_t)x + (size_t)g->n[0] * ((size_t)y + (size_t)g->n[1] * (size_t)z);
                if (!ac_ilist_push(&g->cells[c], f)) d->oom = 1;
            }
}

static void grid_free(fgrid *g)
{
    if (g->cells)
        for (size_t i = 0; i < g->ncells; i++) free(g->cells[i].a);
    free(g->cells);
    memset(g, 0, sizeof *g);
}

static int grid_build(dec *d)
{
    grid_free(&d->grid);
    fgrid *g = &d->grid;
    double lo[3] = {DBL_MAX, DBL_MAX, DBL_MAX}, hi[3] = {-DBL_MAX, -DBL_MAX, -DBL_MAX}, len = 0;
    int64_t edges = 0;
    for (int32_t f = 0; f < d->nf; f++) {
        if (d->fdead[f]) continue;
        for (int k = 0; k < 3; k++) {
            const double *a = P(d, d->fv[3 * f + k]), *b = P(d, d->fv[3 * f + (k + 1) % 3]);
            len += sqrt(ac_dist2(a, b));
            edges++;
            for (int j = 0; j < 3; j++) {
                lo[j] = ac_min(lo[j], a[j]);
                hi[j] = ac_max(hi[j], a[j]);
            }
        }
    }
    double cell = ac_max(1.5 * len / (double)(edges ? edges : 1), d->prm.h);
    for (;;) {
        size_t total = 1;
        for (int k = 0; k < 3; k++) {
            g->n[k] = (int)ceil((hi[k] - lo[k]) / cell) + 3;
            total *= (size_t)g->n[k];
        }
        if (total <= MAX_GRID_CELLS) break;
        cell *= 1.25;
    }
    g->cell = cell;
    g->ncells = (size_t)g->n[0] * (size_t)g->n[1] * (size_t)g->n[2];
    for (int k = 0; k < 3; k++) g->origin[k] = lo[k] - cell;
    g->cells = calloc(g->ncells, sizeof(ac_ilist));
    if (!g->cells) return 0;
    for (int32_t f = 0; f < d->nf; f++)
        if (!d->fdead[f]) grid_insert(d, f);
    d->grid_faces = d->live_f;
    return !d->oom;
}

static int ensure_faces(dec *d, int32_t extra)
{
    if (d->nf + extra <= d->fcap) return 1;
    int32_t cap = d->fcap * 2;
    while (cap < d->nf + extra) cap *= 2;
    int32_t *fv = realloc(d->fv, sizeof(int32_t) * 3 * (size_t)cap);
    if (fv) d->fv = fv;
    uint8_t *fd = realloc(d->fdead, (size_t)cap);
    if (fd) d->fdead = fd;
    int32_t *fm = realloc(d->fmark, sizeof(int32_t) * (size_t)cap);
    if (fm) d->fmark = fm;
    int32_t *om = realloc(d->oldmark, sizeof(int32_t) * (size_t)cap);
    if (om) d->oldmark = om;
    if (!fv || !fd || !fm || !om) return 0;
    for (int32_t f = d->fcap; f < cap; f++) {
        d->fmark[f] = 0;
        d->oldmark[f] = 0;
    }
    d->fcap = cap;
    return 1;
}

static int32_t add_face(dec *d, int32_t a, int32_t b, int32_t c)
{
    int32_t f = d->nf++;
    d->fv[3 * f] = a;
    d->fv[3 * f + 1] = b;
    d->fv[3 * f + 2] = c;
    d->fdead[f] = 0;
    if (!ac_ilist_push(&d->vf[a], f) || !ac_ilist_push(&d->vf[b], f) || !ac_ilist_push(&d->vf[c], f)) d->oom = 1;
    d->live_f++;
    grid_insert(d, f);
    return f;
}

static void kill_face(dec *d, int32_t f)
{
    d->fdead[f] = 1;
    for (int k = 0; k < 3; k++) ac_ilist_remove(&d->vf[d->fv[3 * f + k]], f);
    d->live_f--;
}

/* ------------------------------------------------------------------ */
/* Priority queue of vertices keyed by their cheapest collapse.         */

static int heap_less(const dec *d, int32_t a, int32_t b)
{
    return d->hcost[a] < d->hcost[b] || (d->hcost[a] == d->hcost[b] && a < b);
}

static void heap_swap(dec *d, int32_t i, int32_t j)
{
    int32_t a = d->heap[i], b = d->heap[j];
    d->heap[i] = b;
    d->heap[j] = a;
    d->hpos[b] = i;
    d->hpos[a] = j;
}

static void heap_up(dec *d, int32_t i)
{
    while (i > 0) {
        int32_t p = (i - 1) / 2;
        if (!heap_less(d, d->heap[i], d->heap[p])) break;
        heap_swap(d, i, p);
        i = p;
    }
}

static void heap_down(dec *d, int32_t i)
{
    for (;;) {
        int32_t l = 2 * i + 1, r = l + 1, m = i;
        if (l < d->hn && heap_less(d, d->heap[l], d->heap[m])) m = l;
        if (r < d->hn && heap_less(d, d->heap[r], d->heap[m])) m = r;
        if (m == i) break;
        heap_swap(d, i, m);
        i = m;
    }
}

static void heap_remove(dec *d, int32_t v)
{
    int32_t i = d->hpos[v];
    if (i < 0) return;
    assert(i < d->hn && d->heap[i] == v);
    d->hpos[v] = -1;
    d->hn--;
    if (i == d->hn) return;
    int32_t last = d->heap[d->hn];
    d->heap[i] = last;
    d->hpos[last] = i;
    heap_up(d, i);
    heap_down(d, d->hpos[last]);
}

static void heap_set(dec *d, int32_t v, double cost)
{
    assert(d->hpos[v] < 0 || d->heap[d->hpos[v]] == v);
    d->hcost[v] = cost;
    if (d->hpos[v] < 0) {
        d->heap[d->hn] = v;
        d->hpos[v] = d->hn++;
        heap_up(d, d->hpos[v]);
    } else {
        heap_up(d, d->hpos[v]);
        heap_down(d, d->hpos[v]);
    }
}

/* Quadric error at x, quadrics being relative to the origin. */
static double q_at(const dec *d, const double q[10], const double x[3])
{
    double l[3];
    ac_sub(l, x, d->prm.origin);
    return q_eval(q, l);
}

static double edge_cost(const dec *d, int32_t u, int32_t v, double p[3])
{
    double q[10], mid[3];
    for (int k = 0; k < 10; k++) q[k] = d->quad[10 * (size_t)u + k] + d->quad[10 * (size_t)v + k];
    const double *a = P(d, u), *b = P(d, v);
    for (int k = 0; k < 3; k++) mid[k] = 0.5 * (a[k] + b[k]);
    double lmid[3];
    ac_sub(lmid, mid, d->prm.origin);
    q_optimum(q, lmid, p);
    for (int k = 0; k < 3; k++) p[k] += d->prm.origin[k];
    double l2 = ac_dist2(a, b);
    if (ac_dist2(p, mid) > 4 * l2 + d->prm.h * d->prm.h) memcpy(p, mid, sizeof mid);
    double cost = ac_max(q_at(d, q, p), 0) + 1e-4 * d->prm.h * d->prm.h * l2;
    if (d->vol_weight > 0) {
        /* growth of the cage: the tetrahedra (p, f) over the faces around u and v */
        double dv = 0;
        const int32_t ends[2] = {u, v};
        for (int e = 0; e < 2; e++) {
            const ac_ilist *l = &d->vf[ends[e]];
            for (int32_t i = 0; i < l->n; i++) {
                const int32_t *f = d->fv + 3 * (size_t)l->a[i];
                if (e == 1 && (f[0] == u || f[1] == u || f[2] == u)) continue;
                dv -= signed_vol6(p, P(d, f[0]), P(d, f[1]), P(d, f[2]));
            }
        }
        if (dv > 0) cost += d->vol_weight * d->prm.h * dv / 6;
    }
    return cost;
}

static int is_failed(const dec *d, int32_t a, int32_t b)
{
    const ac_ilist *l = &d->failed[a];
    for (int32_t i = 0; i < l->n; i++)
        if (l->a[i] == b) return 1;
    return 0;
}

static void compute_best(dec *d, int32_t a)
{
    if (d->vdead[a]) {
        heap_remove(d, a);
        return;
    }
    double best = DBL_MAX;
    int32_t partner = -1;
    const ac_ilist *l = &d->vf[a];
    for (int32_t i = 0; i < l->n; i++) {
        const int32_t *f = d->fv + 3 * (size_t)l->a[i];
        int k = f[0] == a ? 0 : f[1] == a ? 1 : 2;
        int32_t b = f[(k + 1) % 3];
        if (is_failed(d, a, b)) continue;
        double p[3], c = edge_cost(d, a, b, p);
        if (c < best || (c == best && b < partner)) {
            best = c;
            partner = b;
        }
    }
    if (partner < 0) {
        heap_remove(d, a);
        return;
    }
    d->hpartner[a] = partner;
    heap_set(d, a, best);
}

/* ------------------------------------------------------------------ */
/* Checking a change.                                                   */

static const double *cpos(const dec *d, const change *c, int32_t v) { return v == c->W ? c->P : P(d, v); }

static int find_directed(const int32_t *f, int32_t a, int32_t b)
{
    for (int k = 0; k < 3; k++)
        if (f[k] == a && f[(k + 1) % 3] == b) return 1;
    return 0;
}

static void unit_normal(const double *a, const double *b, const double *c, double n[3], double *len)
{
    ac_tri_normal(n, a, b, c);
    double l = ac_norm(n);
    *len = l;
    if (l > 0)
        for (int k = 0; k < 3; k++) n[k] /= l;
}

static int shared_vertex_conflict(const double *const t1[3], int s1, const double *const t2[3], int s2, double eps)
{
    const double *a = t1[(s1 + 1) % 3], *b = t1[(s1 + 2) % 3], *c = t2[(s2 + 1) % 3], *e = t2[(s2 + 2) % 3];
    return ac_seg_tri_near(a, b, t2[0], t2[1], t2[2], eps) || ac_seg_tri_near(c, e, t1[0], t1[1], t1[2], eps);
}

/* Shared vertices of two triangles: count, and the index of the first in each. */
static int shared(const int32_t *f, const int32_t *g, int *fi, int *gi)
{
    int n = 0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            if (f[i] == g[j]) {
                if (!n) {
                    *fi = i;
                    *gi = j;
                }
                n++;
            }
    return n;
}

static int check_change_(dec *d, change *c, double *deficit);
static int check_change(dec *d, change *c, double *deficit)
{
    int r = check_change_(d, c, deficit);
    d->checks++;
    d->fails[r]++;
    return r;
}

/* The new faces: not degenerate, not flipped against the face they replace,
 * no sliver worse than before.  Fills their unit normals nn. */
static int check_shapes(dec *d, const change *c, double nn[][3])
{
    const double h = d->prm.h;
    for (int i = 0; i < c->nnew; i++) {
        const int32_t *t = c->nt[i];
        const double *a = cpos(d, c, t[0]), *b = cpos(d, c, t[1]), *e = cpos(d, c, t[2]);
        double len, no[3], lo;
        unit_normal(a, b, e, nn[i], &len);
        if (!(len > 1e-10 * h * h)) return AC_FAIL_GEOM;
        const int32_t *of = d->fv + 3 * (size_t)c->old[c->orig[i]];
        const double *oa = P(d, of[0]), *ob = P(d, of[1]), *oc = P(d, of[2]);
        unit_normal(oa, ob, oc, no, &lo);
        if (ac_dot(nn[i], no) < FLIP_COS[d->relax]) return AC_FAIL_GEOM;
        double q = ac_tri_quality(a, b, e);
        if (q < QMIN[d->relax] && q < ac_tri_quality(oa, ob, oc)) return AC_FAIL_GEOM;
    }
    return AC_OK;
}

/* Folds: every edge of a new face meets its neighbour (new, or a kept face)
 * at a dihedral angle that is not too sharp; an edge without a neighbour is
 * a topology failure. */
static int check_folds(dec *d, const change *c, double nn[][3])
{
    for (int i = 0; i < c->nnew; i++)
        for (int k = 0; k < 3; k++) {
            int32_t a = c->nt[i][k], b = c->nt[i][(k + 1) % 3];
            double nb[3];
            int found = 0;
            for (int j = 0; j < c->nnew && !found; j++)
                if (j != i && find_directed(c->nt[j], b, a)) {
                    memcpy(nb, nn[j], sizeof nb);
                    found = 1;
                }
            if (!found) {
                const ac_ilist *l = &d->vf[a];
                for (int32_t j = 0; j < l->n && !found; j++) {
                    int32_t f = l->a[j];
                    if (d->oldmark[f] == d->oldstamp) continue;
                    const int32_t *fv = d->fv + 3 * (size_t)f;
                    if (find_directed(fv, b, a)) {
                        double len;
                        unit_normal(P(d, fv[0]), P(d, fv[1]), P(d, fv[2]), nb, &len);
                        found = 1;
                    }
                }
            }
            if (!found) return AC_FAIL_TOPO;
            if (ac_dot(nn[i], nb) < FOLD_COS[d->relax]) return AC_FAIL_GEOM;
        }
    return AC_OK;
}

/* New faces that share one vertex must not overlap. */
static int check_new_crossings(const dec *d, const change *c)
{
    for (int i = 0; i < c->nnew; i++)
        for (int j = i + 1; j < c->nnew; j++) {
            int fi = 0, gi = 0;
            int s = shared(c->nt[i], c->nt[j], &fi, &gi);
            if (s != 1) continue;
            const double *t1[3] = {cpos(d, c, c->nt[i][0]), cpos(d, c, c->nt[i][1]), cpos(d, c, c->nt[i][2])};
            const double *t2[3] = {cpos(d, c, c->nt[j][0]), cpos(d, c, c->nt[j][1]), cpos(d, c, c->nt[j][2])};
            if (shared_vertex_conflict(t1, fi, t2, gi, d->eps_share)) return AC_FAIL_CROSS;
        }
    return AC_OK;
}

/* New face t1 (its vertices in new_face) against kept face f: apart if they
 * share no vertex, not overlapping if they share one, never all three. */
static int check_face_pair(const dec *d, const int32_t *new_face, const double *const t1[3], int32_t f,
                           const double lo[3], const double hi[3])
{
    const int32_t *fv = d->fv + 3 * (size_t)f;
    const double *t2[3] = {P(d, fv[0]), P(d, fv[1]), P(d, fv[2])};
    for (int k = 0; k < 3; k++)
        if (ac_min(t2[0][k], ac_min(t2[1][k], t2[2][k])) > hi[k] ||
            ac_max(t2[0][k], ac_max(t2[1][k], t2[2][k])) < lo[k])
            return AC_OK;
    int fi = 0, gi = 0;
    int s = shared(new_face, fv, &fi, &gi);
    if (s == 0) {
        if (ac_tri_tri_near(t1, t2, d->eps_far)) return AC_FAIL_CROSS;
    } else if (s == 1) {
        if (shared_vertex_conflict(t1, fi, t2, gi, d->eps_share)) return AC_FAIL_CROSS;
    } else if (s == 3) return AC_FAIL_TOPO;
    return AC_OK;
}

/* The new faces against the rest of the cage, through the face grid (dead
 * entries are dropped from the cells on the way). */
static int check_cage_crossings(dec *d, const change *c)
{
    for (int i = 0; i < c->nnew; i++) {
        const double *t1[3] = {cpos(d, c, c->nt[i][0]), cpos(d, c, c->nt[i][1]), cpos(d, c, c->nt[i][2])};
        double lo[3], hi[3];
        for (int k = 0; k < 3; k++) {
            lo[k] = ac_min(t1[0][k], ac_min(t1[1][k], t1[2][k])) - d->eps_far;
            hi[k] = ac_max(t1[0][k], ac_max(t1[1][k], t1[2][k])) + d->eps_far;
        }
        int r0[3], r1[3];
        grid_range(&d->grid, lo, hi, r0, r1);
        d->mark++;
        for (int z = r0[2]; z <= r1[2]; z++)
            for (int y = r0[1]; y <= r1[1]; y++)
                for (int x = r0[0]; x <= r1[0]; x++) {
                    size_t cell_index = (size_t)x +
                                        (size_t)d->grid.n[0] * ((size_t)y + (size_t)d->grid.n[1] * (size_t)z);
                    ac_ilist *cell = &d->grid.cells[cell_index];
                    for (int32_t e = 0; e < cell->n; e++) {
                        int32_t f = cell->a[e];
                        if (d->fdead[f]) {
                            cell->a[e--] = cell->a[--cell->n];
                            continue;
                        }
                        if (d->fmark[f] == d->mark || d->oldmark[f] == d->oldstamp) continue;
                        d->fmark[f] = d->mark;
                        int r = check_face_pair(d, c->nt[i], t1, f, lo, hi);
                        if (r != AC_OK) return r;
                    }
                }
    }
    return AC_OK;
}

/* Whether the change only grows the cage.  The swept region is the union of
 * the tetrahedra (P, f) over the old faces f (cone construction).  With P on
 * the outer side of (or on) every old face plane they all have the same
 * orientation: the new cage contains the old one, and, as it does not
 * intersect itself (checked before), every point keeps its side and its
 * clearance.  A flip sweeps one tetrahedron: it is safe when it grows the
 * volume. */
static int grows_outward(const dec *d, const change *c)
{
    if (c->W < 0) {
        const double *o = P(d, d->fv[3 * (size_t)c->old[0]]);
        double dv = 0, scale = 0;
        for (int i = 0; i < c->nnew; i++) {
            double a[3], b[3], e[3], x[3];
            ac_sub(a, P(d, c->nt[i][0]), o);
            ac_sub(b, P(d, c->nt[i][1]), o);
            ac_sub(e, P(d, c->nt[i][2]), o);
            ac_cross(x, b, e);
            dv += ac_dot(a, x);
            scale = ac_max(scale, ac_max(ac_dot(a, a), ac_max(ac_dot(b, b), ac_dot(e, e))));
        }
        for (int i = 0; i < c->nold; i++) {
            const int32_t *f = d->fv + 3 * (size_t)c->old[i];
            double a[3], b[3], e[3], x[3];
            ac_sub(a, P(d, f[0]), o);
            ac_sub(b, P(d, f[1]), o);
            ac_sub(e, P(d, f[2]), o);
            ac_cross(x, b, e);
            dv -= ac_dot(a, x);
        }
        return dv > 1e-9 * scale * sqrt(scale);
    }
    for (int i = 0; i < c->nold; i++) {
        const int32_t *f = d->fv + 3 * (size_t)c->old[i];
        const double *a = P(d, f[0]);
        double n[3], pa[3];
        ac_tri_normal(n, a, P(d, f[1]), P(d, f[2]));
        ac_sub(pa, c->P, a);
        if (ac_dot(n, pa) < 0) return 0;
    }
    return 1;
}

/* The model points: each keeps its side and the margin (the star of old and
 * new faces against the point tree). */
static int check_points(dec *d, const change *c, double *deficit)
{
    ac_star *st = &d->star;
    st->nold = c->nold;
    st->nnew = c->nnew;
    for (int k = 0; k < 3; k++) {
        st->lo[k] = DBL_MAX;
        st->hi[k] = -DBL_MAX;
    }
    for (int i = 0; i < c->nold; i++) {
        const int32_t *f = d->fv + 3 * (size_t)c->old[i];
        ac_tri_set(&st->old[i], P(d, f[0]), P(d, f[1]), P(d, f[2]));
    }
    for (int i = 0; i < c->nnew; i++)
        ac_tri_set(&st->nw[i], cpos(d, c, c->nt[i][0]), cpos(d, c, c->nt[i][1]), cpos(d, c, c->nt[i][2]));
    for (int i = 0; i < c->nold; i++)
        for (int k = 0; k < 3; k++) {
            st->lo[k] = ac_min(st->lo[k], st->old[i].lo[k]);
            st->hi[k] = ac_max(st->hi[k], st->old[i].hi[k]);
        }
    for (int i = 0; i < c->nnew; i++)
        for (int k = 0; k < 3; k++) {
            st->lo[k] = ac_min(st->lo[k], st->nw[i].lo[k]);
            st->hi[k] = ac_max(st->hi[k], st->nw[i].hi[k]);
        }
    return ac_bvh_check_star(d->bvh, st, d->prm.margin, deficit);
}

/* A change, step by step: shapes, folds, crossings among the new faces and
 * with the cage, then the points unless the change only grows the cage. */
static int check_change_(dec *d, change *c, double *deficit)
{
    double nn[AC_MAX_STAR][3];
    d->oldstamp++;
    for (int i = 0; i < c->nold; i++) d->oldmark[c->old[i]] = d->oldstamp;
    int r = check_shapes(d, c, nn);
    if (r == AC_OK) r = check_folds(d, c, nn);
    if (r == AC_OK) r = check_new_crossings(d, c);
    if (r == AC_OK) r = check_cage_crossings(d, c);
    if (r != AC_OK) return r;
    if (grows_outward(d, c)) {
        d->outward++;
        return AC_OK;
    }
    return check_points(d, c, deficit);
}

/* Replaces the old faces of c by its new faces. */
static int apply_change(dec *d, const change *c)
{
    if (!ensure_faces(d, c->nnew)) return 0;
    for (int i = 0; i < c->nold; i++) kill_face(d, c->old[i]);
    if (c->W >= 0) memcpy(d->pos + 3 * (size_t)c->W, c->P, 3 * sizeof(double));
    if (c->removed >= 0) {
        for (int k = 0; k < 10; k++) d->quad[10 * (size_t)c->W + k] += d->quad[10 * (size_t)c->removed + k];
        d->vdead[c->removed] = 1;
        d->vf[c->removed].n = 0;
    }
    for (int i = 0; i < c->nnew; i++) add_face(d, c->nt[i][0], c->nt[i][1], c->nt[i][2]);
    return !d->oom;
}

/* Builds the change of collapsing v into u; 0 if the topology forbids it. */
static int build_collapse(dec *d, int32_t u, int32_t v, change *c)
{
    const ac_ilist *lu = &d->vf[u], *lv = &d->vf[v];
    if (lu->n + lv->n - 2 > AC_MAX_STAR) return 0;
    int32_t opp[2];
    int nshared = 0;
    for (int32_t i = 0; i < lu->n; i++) {
        const int32_t *f = d->fv + 3 * (size_t)lu->a[i];
        if (f[0] == v || f[1] == v || f[2] == v) {
            if (nshared == 2) return 0;
            opp[nshared++] = f[0] != u && f[0] != v ? f[0] : f[1] != u && f[1] != v ? f[1] : f[2];
        }
    }
    if (nshared != 2 || opp[0] == opp[1]) return 0;
    if (d->vf[opp[0]].n < 4 || d->vf[opp[1]].n < 4) return 0;
    /* exactly two common neighbours */
    int common = 0;
    for (int32_t i = 0; i < lu->n; i++) {
        const int32_t *f = d->fv + 3 * (size_t)lu->a[i];
        int k = f[0] == u ? 0 : f[1] == u ? 1 : 2;
        int32_t x = f[(k + 1) % 3];
        if (x == v) continue;
        for (int32_t j = 0; j < lv->n; j++) {
            const int32_t *g = d->fv + 3 * (size_t)lv->a[j];
            int m = g[0] == v ? 0 : g[1] == v ? 1 : 2;
            if (g[(m + 1) % 3] == x) {
                common++;
                break;
            }
        }
    }
    if (common != 2) return 0;
    c->W = u;
    c->removed = v;
    c->nold = c->nnew = 0;
    for (int32_t i = 0; i < lu->n; i++) c->old[c->nold++] = lu->a[i];
    for (int32_t i = 0; i < lv->n; i++) {
        const int32_t *f = d->fv + 3 * (size_t)lv->a[i];
        if (f[0] == u || f[1] == u || f[2] == u) continue;
        c->old[c->nold++] = lv->a[i];
    }
    for (int i = 0; i < c->nold; i++) {
        const int32_t *f = d->fv + 3 * (size_t)c->old[i];
        int hu = f[0] == u || f[1] == u || f[2] == u, hv = f[0] == v || f[1] == v || f[2] == v;
        if (hu && hv) continue;
        for (int k = 0; k < 3; k++) c->nt[c->nnew][k] = f[k] == v ? u : f[k];
        c->orig[c->nnew] = i;
        c->nnew++;
    }
    return 1;
}

static void change_normal(const dec *d, const change *c, double n[3])
{
    n[0] = n[1] = n[2] = 0;
    for (int i = 0; i < c->nnew; i++) {
        double t[3];
        ac_tri_normal(t, cpos(d, c, c->nt[i][0]), cpos(d, c, c->nt[i][1]), cpos(d, c, c->nt[i][2]));
        for (int k = 0; k < 3; k++) n[k] += t[k];
    }
    double l = ac_norm(n);
    if (l > 0)
        for (int k = 0; k < 3; k++) n[k] /= l;
}

static void after_change(dec *d, const change *c)
{
    if (c->removed >= 0) heap_remove(d, c->removed);
    /* the moved vertex and its ring: stars changed, failures forgotten */
    int32_t ring[3 * AC_MAX_STAR + 1];
    int n = 0;
    ring[n++] = c->W;
    for (int i = 0; i < c->nnew; i++)
        for (int k = 0; k < 3; k++) {
            int32_t x = c->nt[i][k];
            int seen = 0;
            for (int j = 0; j < n && !seen; j++) seen = ring[j] == x;
            if (!seen) ring[n++] = x;
        }
    for (int j = 0; j < n; j++) {
        d->failed[ring[j]].n = 0;
        compute_best(d, ring[j]);
    }
}

/* Rounding puts the quadric optimum of a flat voxel region a hair off its
 * plane; put it back exactly onto nearby axis-aligned old face planes so the
 * exact outward test of check_change can recognise it. */
static void snap_to_axis_planes(const dec *d, change *c)
{
    const double tol = 1e-7 * d->prm.h;
    for (int i = 0; i < c->nold; i++) {
        const int32_t *f = d->fv + 3 * (size_t)c->old[i];
        const double *a = P(d, f[0]), *b = P(d, f[1]), *e = P(d, f[2]);
        for (int k = 0; k < 3; k++)
            if (a[k] == b[k] && a[k] == e[k] && fabs(c->P[k] - a[k]) < tol) c->P[k] = a[k];
    }
}

static int try_collapse(dec *d, int32_t u, int32_t v)
{
    change *c = &d->ch;
    if (!build_collapse(d, u, v, c)) return 0;
    double popt[3], cand[5][3];
    edge_cost(d, u, v, popt);
    int nc = 0;
    memcpy(cand[nc++], popt, sizeof popt);
    const double *a = P(d, u), *b = P(d, v);
    double mid[3] = {0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])};
    const double *others[3] = {mid, a, b};
    double q[10];
    for (int k = 0; k < 10; k++) q[k] = d->quad[10 * (size_t)u + k] + d->quad[10 * (size_t)v + k];
    double oc[3];
    int order[3] = {0, 1, 2};
    for (int i = 0; i < 3; i++) oc[i] = q_at(d, q, others[i]);
    for (int i = 0; i < 3; i++)
        for (int j = i + 1; j < 3; j++)
            if (oc[order[j]] < oc[order[i]]) {
                int s = order[i];
                order[i] = order[j];
                order[j] = s;
            }
    for (int i = 0; i < 3; i++) {
        const double *x = others[order[i]];
        if (ac_dist2(x, popt) < 1e-20 * d->prm.h * d->prm.h) continue;
        memcpy(cand[nc++], x, 3 * sizeof(double));
    }
    /* last resort: the optimum pushed outside every old face plane, which no
     * point check can refuse (progressive hull) */
    {
        double n[3] = {0, 0, 0};
        for (int i = 0; i < c->nold; i++) {
            const int32_t *f = d->fv + 3 * (size_t)c->old[i];
            double t[3];
            ac_tri_normal(t, P(d, f[0]), P(d, f[1]), P(d, f[2]));
            for (int k = 0; k < 3; k++) n[k] += t[k];
        }
        double nl = ac_norm(n), push = 0;
        int ok = nl > 0;
        if (ok)
            for (int k = 0; k < 3; k++) n[k] /= nl;
        for (int i = 0; i < c->nold && ok; i++) {
            const int32_t *f = d->fv + 3 * (size_t)c->old[i];
            double t[3], pa[3];
            ac_tri_normal(t, P(d, f[0]), P(d, f[1]), P(d, f[2]));
            double tl = ac_norm(t);
            if (!(tl > 0)) continue;
            ac_sub(pa, popt, P(d, f[0]));
            double below = -ac_dot(t, pa) / tl, along = ac_dot(t, n) / tl;
            if (below <= 0) continue;
            if (along < 0.2) ok = 0;
            else push = ac_max(push, below / along);
        }
        if (ok && push > 0) {
            for (int k = 0; k < 3; k++) cand[nc][k] = popt[k] + push * (1 + 1e-9) * n[k] + 1e-9 * d->prm.h * n[k];
            nc++;
        }
    }
    for (int i = 0; i < nc; i++) {
        memcpy(c->P, cand[i], sizeof c->P);
        snap_to_axis_planes(d, c);
        double deficit = 0;
        int r = check_change(d, c, i == 0 ? &deficit : NULL);
        for (int push = 0; r == AC_FAIL_CLEAR && i == 0 && push < 2; push++) {
            double n[3];
            change_normal(d, c, n);
            double step = 1.5 * deficit + 0.05 * d->prm.h;
            for (int k = 0; k < 3; k++) c->P[k] += step * n[k];
            r = check_change(d, c, &deficit);
        }
        if (r == AC_OK) {
            if (!apply_change(d, c)) return -1;
            after_change(d, c);
            return 1;
        }
        if (r == AC_FAIL_TOPO) break;
    }
    return 0;
}

/* Moves vertex a inward along its normal as far as the checks allow. */
static int tighten_vertex(dec *d, int32_t a)
{
    change *c = &d->ch;
    const ac_ilist *l = &d->vf[a];
    if (l->n > AC_MAX_STAR || l->n < 3) return 0;
    c->W = a;
    c->removed = -1;
    c->nold = c->nnew = 0;
    double n[3] = {0, 0, 0}, len = 0;
    for (int32_t i = 0; i < l->n; i++) {
        const int32_t *f = d->fv + 3 * (size_t)l->a[i];
        c->old[c->nold] = l->a[i];
        memcpy(c->nt[c->nnew], f, 3 * sizeof(int32_t));
        c->orig[c->nnew] = c->nold;
        c->nold++;
        c->nnew++;
        double t[3];
        ac_tri_normal(t, P(d, f[0]), P(d, f[1]), P(d, f[2]));
        for (int k = 0; k < 3; k++) n[k] += t[k];
        int m = f[0] == a ? 0 : f[1] == a ? 1 : 2;
        len += sqrt(ac_dist2(P(d, a), P(d, f[(m + 1) % 3])));
    }
    double nl = ac_norm(n);
    if (!(nl > 0)) return 0;
    len /= l->n;
    const double *p = P(d, a);
    /* as far as the vertex's own slack, then shorter steps */
    double slack = ac_bvh_nearest(d->bvh, p) - d->prm.margin;
    if (slack > 0.5 * len) slack = 0.5 * len;
    if (!(slack > 1e-3 * d->prm.h)) return 0;
    for (double t = slack; t > 0.1 * slack; t *= 0.5) {
        for (int k = 0; k < 3; k++) c->P[k] = p[k] - t * n[k] / nl;
        if (check_change(d, c, NULL) == AC_OK) {
            if (!apply_change(d, c)) return -1;
            return 1;
        }
    }
    return 0;
}

static double signed_vol6(const double *o, const double *a, const double *b, const double *c)
{
    double x[3], y[3], z[3], w[3];
    ac_sub(x, a, o);
    ac_sub(y, b, o);
    ac_sub(z, c, o);
    ac_cross(w, y, z);
    return ac_dot(x, w);
}

/* Flips edge k of face f if that makes the cage smaller (mode 0) or its
 * triangles better without making it larger (mode 1), and every check
 * passes.  Returns 1 if flipped, -1 on allocation failure. */
static int flip_edge(dec *d, int32_t f, int k, int mode, double dv_tol)
{
    const int32_t *t = d->fv + 3 * (size_t)f;
    int32_t a = t[k], b = t[(k + 1) % 3], cc = t[(k + 2) % 3];
    if (a > b) return 0; /* each edge once */
    int32_t g = -1, dd = -1;
    const ac_ilist *la = &d->vf[a];
    for (int32_t i = 0; i < la->n && g < 0; i++) {
        const int32_t *u = d->fv + 3 * (size_t)la->a[i];
        if (find_directed(u, b, a)) {
            g = la->a[i];
            dd = u[0] != a && u[0] != b ? u[0] : u[1] != a && u[1] != b ? u[1] : u[2];
        }
    }
    if (g < 0 || dd == cc || d->vf[a].n < 4 || d->vf[b].n < 4) return 0;
    const ac_ilist *lc = &d->vf[cc];
    for (int32_t i = 0; i < lc->n; i++) {
        const int32_t *u = d->fv + 3 * (size_t)lc->a[i];
        if (u[0] == dd || u[1] == dd || u[2] == dd) return 0; /* c-d is already an edge */
    }
    const double *A = P(d, a), *B = P(d, b), *C = P(d, cc), *D = P(d, dd);
    /* volume change: new faces (c, a, d), (d, b, c) minus old (a, b, c), (b, a, d) */
    double dv = (signed_vol6(A, C, A, D) + signed_vol6(A, D, B, C) - signed_vol6(A, A, B, C) -
                 signed_vol6(A, B, A, D)) /
                6;
    double qold = ac_min(ac_tri_quality(A, B, C), ac_tri_quality(B, A, D));
    double qnew = ac_min(ac_tri_quality(C, A, D), ac_tri_quality(D, B, C));
    if (mode == 0 && !(dv < -dv_tol && qnew >= ac_min(qold, QMIN[0]))) return 0;
    if (mode == 1 && !(qnew > qold + 0.1 && dv <= dv_tol)) return 0;
    change *c = &d->ch;
    c->W = -1;
    c->removed = -1;
    c->nold = 2;
    c->old[0] = f;
    c->old[1] = g;
    c->nnew = 2;
    c->nt[0][0] = cc, c->nt[0][1] = a, c->nt[0][2] = dd;
    c->nt[1][0] = dd, c->nt[1][1] = b, c->nt[1][2] = cc;
    c->orig[0] = 0;
    c->orig[1] = 1;
    if (check_change(d, c, NULL) != AC_OK) return 0;
    return apply_change(d, c) ? 1 : -1;
}

static int flip_sweep(dec *d, int mode)
{
    double vol = 0;
    for (int32_t f = 0; f < d->nf; f++)
        if (!d->fdead[f]) {
            const int32_t *t = d->fv + 3 * (size_t)f;
            vol += signed_vol6(P(d, t[0]), P(d, t[0]), P(d, t[1]), P(d, t[2]));
        }
    /* a flip must change the volume by more than a sliver of the mean face's share */
    double tol = 1e-4 * fabs(vol) / 6 / (d->live_f > 0 ? d->live_f : 1);
    int32_t n = d->nf, flips = 0;
    for (int32_t f = 0; f < n; f++)
        for (int k = 0; k < 3 && !d->fdead[f]; k++) {
            int r = flip_edge(d, f, k, mode, tol);
            if (r < 0) return -1;
            flips += r;
        }
    return flips;
}

/* Taubin lambda/mu smoothing (uniform weights) of the current positions. */
static double *smoothed_copy(const dec *d, int iterations)
{
    double *a = cd_malloc_array((size_t)d->nv, 3 * sizeof(double)),
           *b = cd_malloc_array((size_t)d->nv, 3 * sizeof(double));
    if (!a || !b) {
        free(a);
        free(b);
        return NULL;
    }
    memcpy(a, d->pos, sizeof(double) * 3 * (size_t)d->nv);
    for (int it = 0; it < 2 * iterations; it++) {
        double f = (it & 1) ? -0.53 : 0.5;
        for (int32_t v = 0; v < d->nv; v++) {
            const ac_ilist *l = &d->vf[v];
            double c[3] = {0, 0, 0};
            for (int32_t i = 0; i < l->n; i++) {
                const int32_t *t = d->fv + 3 * (size_t)l->a[i];
                int k = t[0] == v ? 0 : t[1] == v ? 1 : 2;
                const double *q = a + 3 * (size_t)t[(k + 1) % 3];
                for (int j = 0; j < 3; j++) c[j] += q[j];
            }
            for (int j = 0; j < 3; j++)
                b[3 * (size_t)v + j] = l->n ? a[3 * (size_t)v + j] + f * (c[j] / l->n - a[3 * (size_t)v + j])
                                            : a[3 * (size_t)v + j];
        }
        double *s = a;
        a = b;
        b = s;
    }
    free(b);
    return a;
}

static void dec_free(dec *d)
{
    free(d->pos);
    free(d->quad);
    free(d->fv);
    free(d->fdead);
    free(d->vdead);
    if (d->vf)
        for (int32_t i = 0; i < d->nv; i++) free(d->vf[i].a);
    free(d->vf);
    if (d->failed)
        for (int32_t i = 0; i < d->nv; i++) free(d->failed[i].a);
    free(d->failed);
    grid_free(&d->grid);
    free(d->fmark);
    free(d->oldmark);
    free(d->heap);
    free(d->hpos);
    free(d->hpartner);
    free(d->hcost);
    free(d);
}

/* The decimation state for a staircase mesh.  Takes *verts (always; set to
 * NULL) and *quadrics when given; copies and frees *tris once allocated. */
static cd_status dec_create(cd_context *ctx, const ac_bvh *b, const ac_decimate_params *prm, double **verts, int32_t nv,
                            int32_t **tris, int32_t nt, double **quadrics, dec **out)
{
    dec *d = calloc(1, sizeof *d);
    *out = d;
    if (!d) return cd_fail_alloc(ctx, "the autocage decimation state", 1, sizeof *d);
    d->ctx = ctx;
    d->bvh = b;
    d->prm = *prm;
    d->eps_far = 0.02 * prm->h;
    d->eps_share = 1e-4 * prm->h;
    d->vol_weight = prm->vol_weight;
    d->nv = nv;
    d->nf = nt;
    d->fcap = nt > 16 ? nt : 16;
    d->pos = *verts;
    if (quadrics && *quadrics) {
        d->quad = *quadrics;
        *quadrics = NULL;
    } else d->quad = cd_calloc_array((size_t)d->nv, 10 * sizeof(double));
    d->fv = cd_malloc_array((size_t)d->fcap, 3 * sizeof(int32_t));
    d->fdead = cd_calloc_array((size_t)d->fcap, 1);
    d->vdead = cd_calloc_array((size_t)d->nv, 1);
    d->vf = cd_calloc_array((size_t)d->nv, sizeof(ac_ilist));
    d->failed = cd_calloc_array((size_t)d->nv, sizeof(ac_ilist));
    d->fmark = cd_calloc_array((size_t)d->fcap, sizeof(int32_t));
    d->oldmark = cd_calloc_array((size_t)d->fcap, sizeof(int32_t));
    d->heap = cd_malloc_array((size_t)d->nv, sizeof(int32_t));
    d->hpos = cd_malloc_array((size_t)d->nv, sizeof(int32_t));
    d->hpartner = cd_malloc_array((size_t)d->nv, sizeof(int32_t));
    d->hcost = cd_malloc_array((size_t)d->nv, sizeof(double));
    *verts = NULL;
    if (!d->quad || !d->fv || !d->fdead || !d->vdead || !d->vf || !d->failed || !d->fmark || !d->oldmark || !d->heap ||
        !d->hpos || !d->hpartner || !d->hcost)
        return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory allocating the decimation of %d triangles", nt);
    memcpy(d->fv, *tris, sizeof(int32_t) * 3 * (size_t)d->nf);
    free(*tris);
    *tris = NULL;
    for (int32_t f = 0; f < d->nf; f++) {
        const int32_t *t = d->fv + 3 * (size_t)f;
        for (int k = 0; k < 3; k++)
            if (!ac_ilist_push(&d->vf[t[k]], f)) d->oom = 1;
    }
    return CD_OK;
}

/* Quadrics from a Taubin-smoothed copy: the planes of the smooth surface the
 * staircase stands for, not the staircase's three orientations (the geometry
 * itself stays exact). */
static cd_status dec_smooth_quadrics(dec *d)
{
    double *sp = smoothed_copy(d, 10);
    if (!sp) return cd_fail_alloc(d->ctx, "a smoothed copy of the staircase", (size_t)d->nv, 3 * sizeof(double));
    for (int32_t f = 0; f < d->nf; f++) {
        const int32_t *t = d->fv + 3 * (size_t)f;
        double q[10];
        double a[3], b[3], c[3];
        ac_sub(a, sp + 3 * (size_t)t[0], d->prm.origin);
        ac_sub(b, sp + 3 * (size_t)t[1], d->prm.origin);
        ac_sub(c, sp + 3 * (size_t)t[2], d->prm.origin);
        face_quadric(a, b, c, q);
        for (int k = 0; k < 3; k++)
            for (int j = 0; j < 10; j++) d->quad[10 * (size_t)t[k] + j] += q[j];
    }
    free(sp);
    return CD_OK;
}

static cd_status dec_out_of_memory(dec *d, const char *what)
{
    return cd_fail(d->ctx, CD_ERR_MEMORY, "autocage: out of memory allocating %s (%d live triangles)", what, d->live_f);
}

/* Collapses the cheapest edge until the budget is met; when none is left,
 * once more with relaxed shape rules. */
static cd_status dec_collapse_to_budget(dec *d)
{
    const ac_decimate_params *prm = &d->prm;
    const int32_t start = d->live_f, target = prm->target;
    int64_t iter = 0, round_collapses = 0;
    while (d->live_f > target) {
        if ((++iter & 255) == 0 && start > target &&
            cd_report_progress(d->ctx, "autocage",
                               prm->progress_lo + (prm->progress_hi - prm->progress_lo) * 0.8 *
                                                      (double)(start - d->live_f) / (double)(start - target)))
            return cd_fail(d->ctx, CD_ERR_CANCELLED, "autocage: cancelled");
        if (d->hn == 0) {
            if (round_collapses == 0) {
                if (d->relax) break;
                d->relax = 1; /* stalled: accept worse shapes to meet the budget */
            }
            round_collapses = 0;
            for (int32_t v = 0; v < d->nv; v++) {
                d->failed[v].n = 0;
                compute_best(d, v);
            }
            continue;
        }
        /* conservative ball proxies while far from the budget, exact near it */
        int32_t u = d->heap[0], v = d->hpartner[u];
        int r = try_collapse(d, u, v);
        if (r < 0) return dec_out_of_memory(d, "a collapse's face lists");
        if (r) {
            round_collapses++;
            if (d->live_f < d->grid_faces / 2 && d->live_f > 64 && !grid_build(d))
                return dec_out_of_memory(d, "the face grid");
        } else {
            if (!ac_ilist_push(&d->failed[u], v) || !ac_ilist_push(&d->failed[v], u))
                return dec_out_of_memory(d, "the refused-collapse lists");
            compute_best(d, u);
            compute_best(d, v);
        }
    }
    return CD_OK;
}

/* Volume-reducing flips, inward vertex moves and shape-improving flips, in
 * sweeps until nothing moves (fewer sweeps for big cages: each costs a check
 * per vertex and edge). */
static cd_status dec_tighten(dec *d)
{
    const ac_decimate_params *prm = &d->prm;
    int sweeps = d->live_f <= 4000 ? prm->tighten_sweeps : d->live_f <= 20000 ? (prm->tighten_sweeps > 1) : 0;
    if (d->live_f > prm->target) return CD_OK;
    for (int sweep = 0; sweep < sweeps; sweep++) {
        int moved = 0;
        if (cd_report_progress(d->ctx, "autocage",
                               prm->progress_lo + (prm->progress_hi - prm->progress_lo) * (0.8 + 0.2 * sweep / sweeps)))
            return cd_fail(d->ctx, CD_ERR_CANCELLED, "autocage: cancelled");
        for (int mode = 0; mode < 3; mode++) {
            int r = 0;
            if (mode == 1)
                for (int32_t v = 0; v < d->nv && r >= 0; v++) {
                    if (d->vdead[v]) continue;
                    int q = tighten_vertex(d, v);
                    if (q < 0) r = -1;
                    else r += q, d->moves += q;
                }
            else {
                r = flip_sweep(d, mode == 0 ? 0 : 1);
                if (r > 0) d->flips += r;
            }
            if (r < 0) return dec_out_of_memory(d, "the tightening's face lists");
            moved += r;
        }
        if (!moved) break;
    }
    return CD_OK;
}

/* The log lines: refusals of the tightening (counts since the snapshot) and of the whole decimation. */
static void dec_log_stats(const dec *d, int32_t nt_in, int64_t checks_collapse, const int64_t fails_collapse[6])
{
    cd_log(d->ctx, CD_LOG_INFO,
           "autocage: tightening refusals: %lld clearance, %lld winding, %lld shape, %lld topology, %lld crossing",
           (long long)(d->fails[1] - fails_collapse[1]), (long long)(d->fails[2] - fails_collapse[2]),
           (long long)(d->fails[3] - fails_collapse[3]), (long long)(d->fails[4] - fails_collapse[4]),
           (long long)(d->fails[5] - fails_collapse[5]));
    cd_log(d->ctx, CD_LOG_INFO,
           "autocage: decimation %d -> %d triangles: %lld checks (%lld clearance, %lld winding, %lld shape, %lld "
           "topology, "
           "%lld crossing refusals; %lld outward), %lld inward moves and %lld flips in %lld checks",
           nt_in, d->live_f, (long long)d->checks, (long long)d->fails[AC_FAIL_CLEAR],
           (long long)d->fails[AC_FAIL_SWALLOW], (long long)d->fails[AC_FAIL_GEOM], (long long)d->fails[AC_FAIL_TOPO],
           (long long)d->fails[AC_FAIL_CROSS], (long long)d->outward, (long long)d->moves, (long long)d->flips,
           (long long)(d->checks - checks_collapse));
}

/* The live vertices and faces as new arrays (vertex quadrics too when asked for). */
static cd_status dec_compact(dec *d, double **verts, int32_t *nv, int32_t **tris, int32_t *nt, double **quadrics)
{
    int32_t *map = cd_malloc_array((size_t)d->nv, sizeof(int32_t));
    double *ov = cd_malloc_array((size_t)d->nv, 3 * sizeof(double));
    double *oq = quadrics ? cd_malloc_array((size_t)d->nv, 10 * sizeof(double)) : NULL;
    int32_t *ot = cd_malloc_array((size_t)(d->live_f > 0 ? d->live_f : 1), 3 * sizeof(int32_t));
    if (!map || !ov || !ot || (quadrics && !oq)) {
        free(map);
        free(ov);
        free(ot);
        free(oq);
        return dec_out_of_memory(d, "the decimated cage");
    }
    int32_t n = 0, m = 0;
    for (int32_t v = 0; v < d->nv; v++) {
        map[v] = -1;
        if (d->vdead[v] || d->vf[v].n == 0) continue;
        map[v] = n;
        memcpy(ov + 3 * (size_t)n, P(d, v), 3 * sizeof(double));
        if (oq) memcpy(oq + 10 * (size_t)n, d->quad + 10 * (size_t)v, 10 * sizeof(double));
        n++;
    }
    for (int32_t f = 0; f < d->nf; f++) {
        if (d->fdead[f]) continue;
        for (int k = 0; k < 3; k++) ot[3 * (size_t)m + k] = map[d->fv[3 * (size_t)f + k]];
        m++;
    }
    free(map);
    *verts = ov;
    *tris = ot;
    if (quadrics) *quadrics = oq;
    *nv = n;
    *nt = m;
    return CD_OK;
}

cd_status ac_decimate(cd_context *ctx, const ac_bvh *b, const ac_decimate_params *prm, double **verts, int32_t *nv,
                      int32_t **tris, int32_t *nt, double **quadrics)
{
    const int have_quadrics = quadrics && *quadrics;
    const int32_t nt_in = *nt;
    dec *d = NULL;
    cd_status st = dec_create(ctx, b, prm, verts, *nv, tris, *nt, quadrics, &d);
    if (st == CD_OK && !have_quadrics) st = dec_smooth_quadrics(d);
    if (st == CD_OK) {
        d->live_f = d->nf;
        if (d->oom || !grid_build(d)) st = dec_out_of_memory(d, "the vertex face lists and the face grid");
    }
    if (st == CD_OK) {
        for (int32_t v = 0; v < d->nv; v++) d->hpos[v] = -1;
        for (int32_t v = 0; v < d->nv; v++) compute_best(d, v);
        st = dec_collapse_to_budget(d);
    }
    if (st == CD_OK) {
        d->relax = 0;
        int64_t checks_collapse = d->checks, fails_collapse[6];
        memcpy(fails_collapse, d->fails, sizeof fails_collapse);
        st = dec_tighten(d);
        if (st == CD_OK) dec_log_stats(d, nt_in, checks_collapse, fails_collapse);
    }
    if (st == CD_OK) st = dec_compact(d, verts, nv, tris, nt, quadrics);
    if (d) dec_free(d);
    return st;
}

/* ------------------------------------------------------------------ */
/* Independent all-pairs self-intersection count (final validation).    */

typedef struct {
    double x;
    int32_t f;
} sweep_key;
static int cmp_sweep(const void *a, const void *b)
{
    const sweep_key *p = a, *q = b;
    if (p->x != q->x) return p->x < q->x ? -1 : 1;
    return p->f - q->f;
}

int64_t ac_self_intersections(const double *v, int32_t nv, const int32_t *t, int32_t nt, double eps)
{
    (void)nv;
    int64_t bad = 0;
    double *box = malloc(sizeof(double) * 6 * (size_t)(nt > 0 ? nt : 1));
    sweep_key *order = malloc(sizeof *order * (size_t)(nt > 0 ? nt : 1));
    if (!box || !order) {
        free(box);
        free(order);
        return -1;
    }
    for (int32_t f = 0; f < nt; f++) {
        const double *a = v + 3 * (size_t)t[3 * f], *b = v + 3 * (size_t)t[3 * f + 1],
                     *c = v + 3 * (size_t)t[3 * f + 2];
        for (int k = 0; k < 3; k++) {
            box[6 * (size_t)f + k] = ac_min(a[k], ac_min(b[k], c[k])) - eps;
            box[6 * (size_t)f + 3 + k] = ac_max(a[k], ac_max(b[k], c[k])) + eps;
        }
        order[f].x = box[6 * (size_t)f];
        order[f].f = f;
    }
    /* sort and sweep along x: every pair whose boxes overlap is visited once */
    qsort(order, (size_t)nt, sizeof *order, cmp_sweep);
    for (int32_t oi = 0; oi < nt; oi++) {
        int32_t i = order[oi].f;
        const double *bi = box + 6 * (size_t)i;
        for (int32_t oj = oi + 1; oj < nt && order[oj].x <= bi[3]; oj++) {
            int32_t j = order[oj].f;
            const double *bj = box + 6 * (size_t)j;
            if (bi[1] > bj[4] || bj[1] > bi[4] || bi[2] > bj[5] || bj[2] > bi[5]) continue;
            const int32_t *f = t + 3 * (size_t)i, *g = t + 3 * (size_t)j;
            const double *t1[3] = {v + 3 * (size_t)f[0], v + 3 * (size_t)f[1], v + 3 * (size_t)f[2]};
            const double *t2[3] = {v + 3 * (size_t)g[0], v + 3 * (size_t)g[1], v + 3 * (size_t)g[2]};
            int fi = 0, gi = 0, sh = shared(f, g, &fi, &gi);
            if (sh == 0) bad += ac_tri_tri_near(t1, t2, eps);
            else if (sh == 1) bad += shared_vertex_conflict(t1, fi, t2, gi, 1e-9 * eps);
            else if (sh == 2) {
                /* sharing an edge: overlapping only if folded flat */
                double n1[3], n2[3], l1, l2;
                unit_normal(t1[0], t1[1], t1[2], n1, &l1);
                unit_normal(t2[0], t2[1], t2[2], n2, &l2);
                bad += ac_dot(n1, n2) < -0.999999;
            } else bad++;
        }
    }
    free(box);
    free(order);
    return bad;
}
