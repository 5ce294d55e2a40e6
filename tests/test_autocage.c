/* Automatic cages: every property is verified with code independent of the
 * generator's own checks:
 *   - at most the triangle budget;
 *   - closed, edge- and vertex-manifold, consistently oriented, outward
 *     (own half-edge count and fan walk; cd_cage_create accepts it unflipped);
 *   - no self-intersections (all pairs, Moller's interval test, with the
 *     shared-vertex and shared-edge cases handled explicitly);
 *   - every model vertex inside (cd_cage_winding > 0.5, and exactly ~1:
 *     not doubly covered) and at least the margin from the cage (brute-force
 *     point-triangle distances);
 *   - tightness where the shape asks for it (concavities followed).
 * Real models from ../shared/data when present. */
#include "cagedeform.h"
#include "geometry.h"
#include "test.h"
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ------------------------------------------------------------------ */
/* Small vector helpers (independent of src/).                          */

static void vsub(double *r, const double *a, const double *b)
{
    for (int k = 0; k < 3; k++) r[k] = a[k] - b[k];
}
static double vdot(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static void vcross(double *r, const double *a, const double *b)
{
    r[0] = a[1] * b[2] - a[2] * b[1];
    r[1] = a[2] * b[0] - a[0] * b[2];
    r[2] = a[0] * b[1] - a[1] * b[0];
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* ------------------------------------------------------------------ */
/* Manifoldness: every directed edge once, its reverse once; the faces   */
/* around every vertex form a single fan.                                */

typedef struct {
    int32_t a, b, face;
} dedge;
static int cmp_dedge(const void *x, const void *y)
{
    const dedge *p = x, *q = y;
    if (p->a != q->a) return p->a < q->a ? -1 : 1;
    if (p->b != q->b) return p->b < q->b ? -1 : 1;
    return p->face < q->face ? -1 : p->face > q->face;
}

static const dedge *find_dedge(const dedge *e, size_t n, int32_t a, int32_t b)
{
    size_t lo = 0, hi = n;
    while (lo < hi) {
        size_t mid = (lo + hi) / 2;
        if (e[mid].a < a || (e[mid].a == a && e[mid].b < b)) lo = mid + 1;
        else hi = mid;
    }
    return lo < n && e[lo].a == a && e[lo].b == b ? &e[lo] : NULL;
}

static int is_closed_manifold(const double *v, int32_t nv, const int32_t *t, int32_t nt)
{
    (void)v;
    size_t ne = 3 * (size_t)nt;
    dedge *e = malloc(sizeof *e * ne);
    int32_t *deg = calloc((size_t)nv, sizeof(int32_t));
    int ok = e && deg && nt >= 4;
    for (int32_t f = 0; ok && f < nt; f++)
        for (int k = 0; k < 3; k++) {
            int32_t a = t[3 * f + k], b = t[3 * f + (k + 1) % 3];
            if (a < 0 || a >= nv || a == b) ok = 0;
            else {
                e[3 * (size_t)f + k] = (dedge){a, b, f};
                deg[a]++;
            }
        }
    if (ok) qsort(e, ne, sizeof *e, cmp_dedge);
    for (size_t i = 0; ok && i < ne; i++) {
        if (i + 1 < ne && e[i].a == e[i + 1].a && e[i].b == e[i + 1].b) ok = 0; /* edge used twice one way */
        if (!find_dedge(e, ne, e[i].b, e[i].a)) ok = 0;                         /* open or inconsistent */
    }
    for (int32_t x = 0; ok && x < nv; x++) {
        if (deg[x] < 3) {
            ok = 0;
            break;
        } /* unused or degenerate vertex */
        /* walk the fan: from face f with edge (x, y), the next face has edge (x, z) where f = (x, y, z) */
        size_t lo = 0, hi = ne;
        while (lo < hi) {
            size_t mid = (lo + hi) / 2;
            if (e[mid].a < x) lo = mid + 1;
            else hi = mid;
        }
        const dedge *start = &e[lo]; /* the first edge leaving x (deg[x] >= 3: it exists) */
        int32_t steps = 0, y = start->b;
        do {
            const dedge *d = find_dedge(e, ne, x, y);
            if (!d) {
                ok = 0;
                break;
            }
            const int32_t *f = t + 3 * (size_t)d->face;
            int k = f[0] == x ? 0 : f[1] == x ? 1 : 2;
            y = f[(k + 2) % 3];
            steps++;
        } while (y != start->b && steps <= deg[x]);
        if (steps != deg[x]) ok = 0; /* more than one fan: not vertex-manifold */
    }
    free(e);
    free(deg);
    return ok;
}

/* ------------------------------------------------------------------ */
/* Triangle-triangle intersection (Moller 1997, interval overlap).      */

static int seg_hits_tri(const double *p, const double *q, const double *a, const double *b, const double *c)
{
    /* Moller-Trumbore on the segment, boundary counts as a hit */
    double e1[3], e2[3], d[3], h[3], s[3], qv[3];
    vsub(e1, b, a);
    vsub(e2, c, a);
    vsub(d, q, p);
    vcross(h, d, e2);
    double det = vdot(e1, h);
    double scale = sqrt(vdot(e1, e1) * vdot(e2, e2) * vdot(d, d));
    if (fabs(det) <= 1e-14 * scale) return 0; /* parallel: coplanar cases handled separately */
    double inv = 1 / det;
    vsub(s, p, a);
    double u = inv * vdot(s, h);
    if (u < -1e-12 || u > 1 + 1e-12) return 0;
    vcross(qv, s, e1);
    double w = inv * vdot(d, qv);
    if (w < -1e-12 || u + w > 1 + 1e-12) return 0;
    double tt = inv * vdot(e2, qv);
    return tt >= -1e-12 && tt <= 1 + 1e-12;
}

/* 2D triangle overlap for coplanar triangles (strict interiors). */
static int coplanar_overlap(const double *n, const double *const A[3], const double *const B[3])
{
    int ax = fabs(n[0]) > fabs(n[1]) ? (fabs(n[0]) > fabs(n[2]) ? 0 : 2) : (fabs(n[1]) > fabs(n[2]) ? 1 : 2);
    int i0 = (ax + 1) % 3, i1 = (ax + 2) % 3;
    const double *const *T[2] = {A, B};
    for (int s = 0; s < 2; s++)
        for (int k = 0; k < 3; k++) {
            const double *p = T[s][k], *q = T[s][(k + 1) % 3];
            double nx = -(q[i1] - p[i1]), ny = q[i0] - p[i0];
            double amin = DBL_MAX, amax = -DBL_MAX, bmin = DBL_MAX, bmax = -DBL_MAX;
            for (int j = 0; j < 3; j++) {
                double pa = nx * A[j][i0] + ny * A[j][i1], pb = nx * B[j][i0] + ny * B[j][i1];
                amin = fmin(amin, pa);
                amax = fmax(amax, pa);
                bmin = fmin(bmin, pb);
                bmax = fmax(bmax, pb);
            }
            double tol = 1e-12 * (fabs(amax) + fabs(amin) + fabs(bmax) + fabs(bmin) + 1e-300);
            if (amax <= bmin + tol || bmax <= amin + tol) return 0;
        }
    return 1;
}

/* Moller's test for triangles sharing no vertex. */
static int tri_tri_disjoint_intersect(const double *const A[3], const double *const B[3])
{
    double n1[3], n2[3], e1[3], e2[3];
    vsub(e1, A[1], A[0]);
    vsub(e2, A[2], A[0]);
    vcross(n1, e1, e2);
    double d1 = -vdot(n1, A[0]);
    double db[3];
    for (int k = 0; k < 3; k++) db[k] = vdot(n1, B[k]) + d1;
    double sc1 = sqrt(vdot(n1, n1));
    if ((db[0] > 0 && db[1] > 0 && db[2] > 0) || (db[0] < 0 && db[1] < 0 && db[2] < 0)) return 0;
    vsub(e1, B[1], B[0]);
    vsub(e2, B[2], B[0]);
    vcross(n2, e1, e2);
    double d2 = -vdot(n2, B[0]);
    double da[3];
    for (int k = 0; k < 3; k++) da[k] = vdot(n2, A[k]) + d2;
    if ((da[0] > 0 && da[1] > 0 && da[2] > 0) || (da[0] < 0 && da[1] < 0 && da[2] < 0)) return 0;
    double L = 0;
    for (int k = 0; k < 3; k++)
        L = fmax(L, fmax(fabs(A[k][0] - B[k][0]), fmax(fabs(A[k][1] - B[k][1]), fabs(A[k][2] - B[k][2]))));
    if (fabs(db[0]) < 1e-12 * sc1 * L && fabs(db[1]) < 1e-12 * sc1 * L && fabs(db[2]) < 1e-12 * sc1 * L)
        return coplanar_overlap(n1, A, B);
    /* general position: some edge of one crosses the other */
    for (int k = 0; k < 3; k++) {
        if (seg_hits_tri(A[k], A[(k + 1) % 3], B[0], B[1], B[2])) return 1;
        if (seg_hits_tri(B[k], B[(k + 1) % 3], A[0], A[1], A[2])) return 1;
    }
    return 0;
}

/* Number of intersecting pairs of a cage (O(n^2) with box rejection). */
static int64_t count_self_intersections(const double *v, const int32_t *t, int32_t nt)
{
    int64_t bad = 0;
    for (int32_t i = 0; i < nt; i++)
        for (int32_t j = i + 1; j < nt; j++) {
            const int32_t *f = t + 3 * (size_t)i, *g = t + 3 * (size_t)j;
            const double *A[3] = {v + 3 * (size_t)f[0], v + 3 * (size_t)f[1], v + 3 * (size_t)f[2]};
            const double *B[3] = {v + 3 * (size_t)g[0], v + 3 * (size_t)g[1], v + 3 * (size_t)g[2]};
            int sep = 0;
            for (int k = 0; k < 3 && !sep; k++) {
                double alo = fmin(A[0][k], fmin(A[1][k], A[2][k])), ahi = fmax(A[0][k], fmax(A[1][k], A[2][k]));
                double blo = fmin(B[0][k], fmin(B[1][k], B[2][k])), bhi = fmax(B[0][k], fmax(B[1][k], B[2][k]));
                sep = alo > bhi || blo > ahi;
            }
            if (sep) continue;
            int shared = 0, si = -1, sj = -1;
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++)
                    if (f[a] == g[b]) {
                        shared++;
                        si = a;
                        sj = b;
                    }
            if (shared == 0) bad += tri_tri_disjoint_intersect(A, B);
            else if (shared == 1) {
                /* beyond the shared vertex: the opposite edge of one crosses the other */
                int hit = seg_hits_tri(A[(si + 1) % 3], A[(si + 2) % 3], B[0], B[1], B[2]) ||
                          seg_hits_tri(B[(sj + 1) % 3], B[(sj + 2) % 3], A[0], A[1], A[2]);
                if (!hit) {
                    double n[3], e1[3], e2[3];
                    vsub(e1, A[1], A[0]);
                    vsub(e2, A[2], A[0]);
                    vcross(n, e1, e2);
                    double len = sqrt(vdot(n, n)), off = 0;
                    for (int k = 0; k < 3; k++) {
                        double d[3];
                        vsub(d, B[k], A[0]);
                        off = fmax(off, fabs(vdot(n, d)) / len);
                    }
                    double size = sqrt(vdot(e1, e1));
                    if (off < 1e-12 * size) hit = coplanar_overlap(n, A, B);
                }
                bad += hit;
            } else if (shared == 2) {
                /* adjacent: overlapping only if folded flat onto each other */
                double n1[3], n2[3], e1[3], e2[3];
                vsub(e1, A[1], A[0]);
                vsub(e2, A[2], A[0]);
                vcross(n1, e1, e2);
                vsub(e1, B[1], B[0]);
                vsub(e2, B[2], B[0]);
                vcross(n2, e1, e2);
                bad += vdot(n1, n2) < -(1 - 1e-12) * sqrt(vdot(n1, n1) * vdot(n2, n2));
            } else bad++;
        }
    return bad;
}

/* ------------------------------------------------------------------ */
/* Point-triangle distance (projection onto the plane or the edges).     */

static double seg_dist2(const double *p, const double *a, const double *b)
{
    double ab[3], ap[3];
    vsub(ab, b, a);
    vsub(ap, p, a);
    double l = vdot(ab, ab), u = l > 0 ? vdot(ap, ab) / l : 0;
    u = u < 0 ? 0 : u > 1 ? 1 : u;
    double d[3] = {ap[0] - u * ab[0], ap[1] - u * ab[1], ap[2] - u * ab[2]};
    return vdot(d, d);
}

static double tri_dist2(const double *p, const double *a, const double *b, const double *c)
{
    double e1[3], e2[3], n[3], ap[3];
    vsub(e1, b, a);
    vsub(e2, c, a);
    vcross(n, e1, e2);
    double nn = vdot(n, n);
    vsub(ap, p, a);
    if (nn > 0) {
        double s = vdot(ap, n) / nn, q[3];
        for (int k = 0; k < 3; k++) q[k] = p[k] - s * n[k];
        /* inside test by sub-triangle orientations */
        const double *V[3] = {a, b, c};
        int inside = 1;
        for (int k = 0; k < 3 && inside; k++) {
            double x[3], y[3], cr[3];
            vsub(x, V[(k + 1) % 3], V[k]);
            vsub(y, q, V[k]);
            vcross(cr, x, y);
            inside = vdot(cr, n) >= 0;
        }
        if (inside) return s * s * nn;
    }
    return fmin(seg_dist2(p, a, b), fmin(seg_dist2(p, b, c), seg_dist2(p, c, a)));
}

/* Smallest distance of the model vertices to the cage (brute force over a
 * uniform grid of cage triangles' boxes would be faster; cages are small). */
static double min_vertex_distance(const double *mv, int32_t n, const double *cv, const int32_t *ct, int32_t nt)
{
    double best = DBL_MAX;
    for (int32_t i = 0; i < n; i++) {
        const double *p = mv + 3 * (size_t)i;
        for (int32_t f = 0; f < nt; f++) {
            const int32_t *t = ct + 3 * (size_t)f;
            double d = tri_dist2(p, cv + 3 * (size_t)t[0], cv + 3 * (size_t)t[1], cv + 3 * (size_t)t[2]);
            if (d < best) best = d;
        }
    }
    return sqrt(best);
}

static double signed_volume(const double *v, const int32_t *t, int32_t nt)
{
    double s = 0;
    const double *o = v + 3 * (size_t)t[0];
    for (int32_t f = 0; f < nt; f++) {
        double a[3], b[3], c[3], x[3];
        vsub(a, v + 3 * (size_t)t[3 * f], o);
        vsub(b, v + 3 * (size_t)t[3 * f + 1], o);
        vsub(c, v + 3 * (size_t)t[3 * f + 2], o);
        vcross(x, b, c);
        s += vdot(a, x);
    }
    return s / 6;
}

static double diagonal(const double *v, int32_t n)
{
    double lo[3] = {DBL_MAX, DBL_MAX, DBL_MAX}, hi[3] = {-DBL_MAX, -DBL_MAX, -DBL_MAX};
    for (int32_t i = 0; i < n; i++)
        for (int k = 0; k < 3; k++) {
            lo[k] = fmin(lo[k], v[3 * (size_t)i + k]);
            hi[k] = fmax(hi[k], v[3 * (size_t)i + k]);
        }
    return sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                (hi[2] - lo[2]) * (hi[2] - lo[2]));
}

/* ------------------------------------------------------------------ */
/* Running the generator and checking a result.                          */

typedef struct cage_result {
    double *v;
    int32_t *t;
    int64_t nv, nt;
    cd_autocage_report rep;
    double seconds;
} cage_result;

static cd_context *make_context(int opencl)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = opencl ? CD_BACKEND_OPENCL : CD_BACKEND_REFERENCE;
    o.precision = CD_PRECISION_DOUBLE;
    cd_context *ctx = NULL;
    cd_context_create(&o, &ctx, NULL, 0);
    return ctx;
}

/* Winding numbers at all points; OpenCL for big inputs, falling back to the
 * double reference if no device works. */
static int64_t winding_out_of_range(const cd_cage *cage, const double *p, int32_t n)
{
    double *w = malloc(sizeof(double) * (size_t)n);
    if (!w) return -1;
    cd_status st = CD_ERR_DEVICE;
    if (n > 20000) {
        cd_context *cl = make_context(1);
        if (cl) st = cd_cage_winding(cl, cage, p, n, w, NULL);
        cd_context_destroy(cl);
    }
    if (st != CD_OK) {
        cd_context *ref = make_context(0);
        st = cd_cage_winding(ref, cage, p, n, w, NULL);
        cd_context_destroy(ref);
    }
    int64_t bad = 0;
    /* float OpenCL windings are accurate to ~1e-5; inside means 1 */
    for (int32_t i = 0; i < n; i++) bad += !(w[i] > 0.5 && w[i] < 1.5);
    free(w);
    return st == CD_OK ? bad : -1;
}

/* Verifies every promised property of r for the model (mv, mn, mt, mnt). */
static void check_cage(const char *name, const double *mv, int32_t mn, const int32_t *mt, int32_t mnt, double margin,
                       int32_t budget, const cage_result *r)
{
    (void)mt;
    (void)mnt;
    CHECK(r->nt <= budget);
    CHECK(r->nt == r->rep.triangle_count && r->nv == r->rep.vertex_count);
    int manifold = is_closed_manifold(r->v, r->nv, r->t, r->nt);
    if (!manifold) fprintf(stderr, "    %s: cage is not a closed manifold\n", name);
    CHECK(manifold);
    CHECK(signed_volume(r->v, r->t, r->nt) > 0); /* outward */
    cd_context *ctx = make_context(0);
    cd_cage *cage = NULL;
    cd_cage_report cr = {.struct_size = sizeof cr};
    cd_status st = cd_cage_create(ctx, r->v, r->nv, r->t, r->nt, &cage, &cr);
    if (st != CD_OK) fprintf(stderr, "    %s: cd_cage_create: %s\n", name, cd_last_error(ctx));
    CHECK(st == CD_OK);
    CHECK(st != CD_OK || !cr.flipped);
    cd_context_destroy(ctx);
    int64_t crossings = count_self_intersections(r->v, r->t, r->nt);
    if (crossings) fprintf(stderr, "    %s: %lld intersecting triangle pairs\n", name, (long long)crossings);
    CHECK(crossings == 0);
    if (cage) {
        int64_t out = winding_out_of_range(cage, mv, mn);
        if (out) fprintf(stderr, "    %s: %lld model vertices not inside (winding)\n", name, (long long)out);
        CHECK(out == 0);
    }
    cd_cage_destroy(cage);
    double diag = diagonal(mv, mn), clearance = min_vertex_distance(mv, mn, r->v, r->t, r->nt);
    if (!(clearance >= margin * diag * (1 - 1e-9)))
        fprintf(stderr, "    %s: clearance %.9g < margin %.9g\n", name, clearance, margin * diag);
    CHECK(clearance >= margin * diag * (1 - 1e-9));
    CHECK(fabs(clearance - r->rep.min_clearance) <= 1e-9 * diag + 1e-3 * clearance ||
          r->rep.min_clearance <= clearance);
    CHECK_NEAR(r->rep.cage_volume, signed_volume(r->v, r->t, r->nt), 1e-9 * r->rep.cage_volume);
    fprintf(
        stderr,
        "    %-28s %5d tris %4d verts  %d piece(s) genus %d  max %.4f mean %.4f of diag  vol/model %.3f%s  %.2f s\n",
        name, (int)r->nt, (int)r->nv, (int)r->rep.components, (int)r->rep.genus, r->rep.max_distance / diag,
        r->rep.mean_distance / diag, r->rep.volume_ratio, r->rep.model_volume_voxel ? " (voxel)" : "", r->seconds);
}

static int make_cage(const double *mv, int32_t mn, const int32_t *mt, int32_t mnt, int32_t budget, double margin,
                     cage_result *r)
{
    memset(r, 0, sizeof *r);
    r->rep.struct_size = sizeof r->rep;
    cd_context *ctx = make_context(0);
    cd_autocage_options o;
    cd_autocage_options_init(&o);
    o.max_triangles = budget;
    o.margin = margin;
    double t0 = now_s();
    cd_status st = cd_autocage(ctx, mv, mn, mt, mnt, &o, &r->v, &r->nv, &r->t, &r->nt, &r->rep);
    r->seconds = now_s() - t0;
    if (st != CD_OK) fprintf(stderr, "    cd_autocage: %s\n", cd_last_error(ctx));
    cd_context_destroy(ctx);
    CHECK(st == CD_OK);
    return st == CD_OK;
}

static void free_result(cage_result *r)
{
    cd_free(r->v);
    cd_free(r->t);
    memset(r, 0, sizeof *r);
}

static void run_and_check(const char *name, const test_mesh *m, int32_t budget, double margin, cage_result *keep)
{
    cage_result r;
    if (make_cage(m->v, m->nv, m->t, m->nt, budget, margin, &r))
        check_cage(name, m->v, m->nv, m->t, m->nt, margin, budget, &r);
    if (keep) *keep = r;
    else free_result(&r);
}

/* Winding number of the cage at one point (double reference). */
static double winding_at(const cage_result *r, double x, double y, double z)
{
    cd_context *ctx = make_context(0);
    cd_cage *cage = NULL;
    double w = -1, p[3] = {x, y, z};
    if (cd_cage_create(ctx, r->v, r->nv, r->t, r->nt, &cage, NULL) == CD_OK) cd_cage_winding(ctx, cage, p, 1, &w, NULL);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    return w;
}

/* ------------------------------------------------------------------ */
/* Generated shapes.                                                    */

typedef struct builder {
    test_mesh m;
    int32_t vcap, tcap;
} builder;

static int32_t add_v(builder *b, double x, double y, double z)
{
    if (b->m.nv == b->vcap) {
        b->vcap = b->vcap ? 2 * b->vcap : 256;
        b->m.v = realloc(b->m.v, sizeof(double) * 3 * (size_t)b->vcap);
    }
    double *p = b->m.v + 3 * (size_t)b->m.nv;
    p[0] = x;
    p[1] = y;
    p[2] = z;
    return b->m.nv++;
}

static void add_t(builder *b, int32_t x, int32_t y, int32_t z)
{
    if (b->m.nt == b->tcap) {
        b->tcap = b->tcap ? 2 * b->tcap : 256;
        b->m.t = realloc(b->m.t, sizeof(int32_t) * 3 * (size_t)b->tcap);
    }
    int32_t *t = b->m.t + 3 * (size_t)b->m.nt++;
    t[0] = x;
    t[1] = y;
    t[2] = z;
}

/* Axis-aligned box, each face split into n x n quads (outward). */
static void add_box(builder *b, const double lo[3], const double hi[3], int n)
{
    for (int axis = 0; axis < 3; axis++)
        for (int side = 0; side < 2; side++) {
            int u = (axis + 1) % 3, w = (axis + 2) % 3;
            int32_t base = b->m.nv;
            for (int j = 0; j <= n; j++)
                for (int i = 0; i <= n; i++) {
                    double p[3];
                    p[axis] = side ? hi[axis] : lo[axis];
                    p[u] = lo[u] + (hi[u] - lo[u]) * i / n;
                    p[w] = lo[w] + (hi[w] - lo[w]) * j / n;
                    add_v(b, p[0], p[1], p[2]);
                }
            for (int j = 0; j < n; j++)
                for (int i = 0; i < n; i++) {
                    int32_t a = base + j * (n + 1) + i, bb = a + 1, c = a + n + 2, d = a + n + 1;
                    /* (u, w) counter-clockwise has normal +axis */
                    if (side) {
                        add_t(b, a, bb, c);
                        add_t(b, a, c, d);
                    } else {
                        add_t(b, a, c, bb);
                        add_t(b, a, d, c);
                    }
                }
        }
}

static test_mesh torus(double R, double r, int nu, int nv)
{
    builder b = {{0}, 0, 0};
    for (int j = 0; j < nv; j++)
        for (int i = 0; i < nu; i++) {
            double u = 2 * M_PI * i / nu, w = 2 * M_PI * j / nv;
            add_v(&b, (R + r * cos(w)) * cos(u), (R + r * cos(w)) * sin(u), r * sin(w));
        }
    for (int j = 0; j < nv; j++)
        for (int i = 0; i < nu; i++) {
            int32_t a = j * nu + i, bb = j * nu + (i + 1) % nu, c = ((j + 1) % nv) * nu + (i + 1) % nu,
                    d = ((j + 1) % nv) * nu + i;
            add_t(&b, a, bb, c);
            add_t(&b, a, c, d);
        }
    return b.m;
}

static void test_sphere(void)
{
    test_mesh m = geom_icosphere(4);
    cage_result r;
    run_and_check("sphere, 100", &m, 100, 0.01, &r);
    /* a convex shape: the cage hugs it: volume within the margin shell */
    double grow = 1 + 0.01 * 2 * sqrt(3.0);
    CHECK(r.rep.volume_ratio < 1.35 * grow * grow * grow);
    CHECK(r.rep.components == 1 && r.rep.genus == 0);
    free_result(&r);
    run_and_check("sphere, 20 (small budget)", &m, 20, 0.01, NULL);
    run_and_check("sphere, margin 0.05", &m, 60, 0.05, NULL);
    geom_free(&m);
}

static void test_torus(void)
{
    test_mesh m = torus(1.0, 0.35, 64, 32);
    cage_result r;
    run_and_check("torus, 300", &m, 300, 0.01, &r);
    /* with this budget the hole is kept */
    CHECK(r.rep.genus == 1);
    free_result(&r);
    run_and_check("torus, 24 (hole may close)", &m, 24, 0.01, NULL);
    geom_free(&m);
}

static void test_two_boxes(void)
{
    builder b = {{0}, 0, 0};
    add_box(&b, (double[3]){0, 0, 0}, (double[3]){1, 1, 1}, 4);
    add_box(&b, (double[3]){2, 0.2, 0.1}, (double[3]){3, 1.1, 0.9}, 4);
    cage_result r;
    run_and_check("two boxes, 300", &b.m, 300, 0.01, &r);
    CHECK(r.rep.components == 2);
    CHECK(winding_at(&r, 1.5, 0.5, 0.5) < 0.5); /* between the boxes */
    /* two pieces, not one hull: well below the box hull (1 + 1 + gap) */
    CHECK(r.rep.cage_volume < 2.6);
    free_result(&r);
    run_and_check("two boxes, 20", &b.m, 20, 0.01, NULL);
    geom_free(&b.m);
}

/* A "U": two thin prongs on a base with a wide gap between them; its convex
 * hull is its bounding box (5 x 4 x 1 = 20), the U itself 11 of it. */
static void test_u_shape(void)
{
    builder b = {{0}, 0, 0};
    add_box(&b, (double[3]){0, 0, 0}, (double[3]){5, 1, 1}, 6);
    add_box(&b, (double[3]){0, 1, 0}, (double[3]){1, 4, 1}, 6);
    add_box(&b, (double[3]){4, 1, 0}, (double[3]){5, 4, 1}, 6);
    cage_result r;
    run_and_check("U shape, 300", &b.m, 300, 0.01, &r);
    double hull = 20.0;
    fprintf(stderr, "    U: cage volume %.3f / hull %.1f = %.3f\n", r.rep.cage_volume, hull, r.rep.cage_volume / hull);
    CHECK(r.rep.cage_volume / hull < 0.85);     /* spanning the gap would give about 1 */
    CHECK(winding_at(&r, 2.5, 2.5, 0.5) < 0.5); /* the middle of the gap is outside */
    free_result(&r);
    run_and_check("U shape, 40", &b.m, 40, 0.01, &r);
    CHECK(winding_at(&r, 2.5, 3.0, 0.5) < 0.5); /* even with 40 triangles */
    free_result(&r);
    geom_free(&b.m);
}

static void test_l_shape(void)
{
    builder b = {{0}, 0, 0};
    add_box(&b, (double[3]){0, 0, 0}, (double[3]){3, 1, 1}, 5);
    add_box(&b, (double[3]){0, 1, 0}, (double[3]){1, 3, 1}, 5);
    cage_result r;
    run_and_check("L shape, 100", &b.m, 100, 0.01, &r);
    /* the L fills 5 of its hull's 7: the inner corner is followed */
    CHECK(r.rep.cage_volume / 7.0 < 0.95);
    CHECK(winding_at(&r, 2.0, 2.0, 0.5) < 0.5);
    free_result(&r);
    geom_free(&b.m);
}

/* A sphere with a hole, duplicated faces (one flipped), a non-manifold fin
 * and an unreferenced vertex away from the surface. */
static void test_broken_mesh(void)
{
    test_mesh s = geom_icosphere(3);
    builder b = {{0}, 0, 0};
    for (int32_t i = 0; i < s.nv; i++) add_v(&b, s.v[3 * i], s.v[3 * i + 1], s.v[3 * i + 2]);
    for (int32_t f = 0; f < s.nt; f++) {
        const double *c = s.v + 3 * s.t[3 * f];
        if (c[2] > 0.93) continue; /* the hole */
        add_t(&b, s.t[3 * f], s.t[3 * f + 1], s.t[3 * f + 2]);
        if (f % 7 == 0) add_t(&b, s.t[3 * f], s.t[3 * f + 1], s.t[3 * f + 2]);  /* duplicate */
        if (f % 11 == 0) add_t(&b, s.t[3 * f], s.t[3 * f + 2], s.t[3 * f + 1]); /* flipped duplicate */
    }
    int32_t fin = add_v(&b, 1.3, 0, 0); /* fin on edge 0-... : a third face on an existing edge */
    add_t(&b, s.t[0], s.t[1], fin);
    add_v(&b, 0.2, 0.1, -0.3); /* unreferenced, inside */
    cage_result r;
    run_and_check("sphere with hole, duplicates", &b.m, 120, 0.01, &r);
    CHECK(r.rep.components == 1);
    free_result(&r);
    geom_free(&s);
    geom_free(&b.m);
}

static void test_point_cloud(void)
{
    builder b = {{0}, 0, 0};
    unsigned seed = 7;
    for (int i = 0; i < 3000; i++) {
        double x = geom_random(&seed, -1, 1), y = geom_random(&seed, -1, 1), z = geom_random(&seed, -1, 1);
        if (x * x + y * y + z * z < 1 && (x > -0.2 || z > 0.3)) add_v(&b, 2 * x, y, 0.5 * z);
    }
    cage_result r;
    if (make_cage(b.m.v, b.m.nv, NULL, 0, 80, 0.02, &r))
        check_cage("point cloud", b.m.v, b.m.nv, NULL, 0, 0.02, 80, &r);
    free_result(&r);
    geom_free(&b.m);
}

/* Far from the origin (coordinates ~1e5, size ~2): the same cage, moved. */
static void test_far_from_origin(void)
{
    test_mesh m = torus(1.0, 0.35, 48, 24);
    cage_result a, b;
    make_cage(m.v, m.nv, m.t, m.nt, 100, 0.01, &a);
    for (int32_t i = 0; i < m.nv; i++) {
        m.v[3 * i] += 1e5;
        m.v[3 * i + 1] -= 5e4;
        m.v[3 * i + 2] += 2e4;
    }
    run_and_check("torus at (1e5, -5e4, 2e4)", &m, 100, 0.01, &b);
    CHECK(a.nt == b.nt && a.nv == b.nv);
    CHECK_NEAR(b.rep.cage_volume, a.rep.cage_volume, 0.02 * a.rep.cage_volume);
    free_result(&a);
    free_result(&b);
    geom_free(&m);
}

static void test_deterministic_and_errors(void)
{
    test_mesh m = geom_icosphere(2);
    cage_result a, b;
    make_cage(m.v, m.nv, m.t, m.nt, 40, 0.02, &a);
    make_cage(m.v, m.nv, m.t, m.nt, 40, 0.02, &b);
    CHECK(a.nv == b.nv && a.nt == b.nt);
    CHECK(a.nv == b.nv && !memcmp(a.v, b.v, sizeof(double) * 3 * (size_t)a.nv));
    CHECK(a.nt == b.nt && !memcmp(a.t, b.t, sizeof(int32_t) * 3 * (size_t)a.nt));
    free_result(&a);
    free_result(&b);

    cd_context *ctx = make_context(0);
    cd_autocage_options o;
    cd_autocage_options_init(&o);
    CHECK(o.max_triangles >= 100 && o.max_triangles <= 1000 && o.margin > 0);
    double *v = (double *)1;
    int32_t *t = (int32_t *)1;
    int64_t nv = 5, nt = 5;
    o.max_triangles = 8;
    CHECK(cd_autocage(ctx, m.v, m.nv, m.t, m.nt, &o, &v, &nv, &t, &nt, NULL) == CD_ERR_ARGUMENT);
    CHECK(v == NULL && t == NULL && nv == 0 && nt == 0);
    CHECK(strstr(cd_last_error(ctx), "12") != NULL);
    cd_autocage_options_init(&o);
    o.margin = -1;
    CHECK(cd_autocage(ctx, m.v, m.nv, m.t, m.nt, &o, &v, &nv, &t, &nt, NULL) == CD_ERR_ARGUMENT);
    cd_autocage_options_init(&o);
    m.t[5] = m.nv;
    CHECK(cd_autocage(ctx, m.v, m.nv, m.t, m.nt, &o, &v, &nv, &t, &nt, NULL) == CD_ERR_INPUT);
    m.t[5] = 0;
    double saved = m.v[4];
    m.v[4] = NAN;
    CHECK(cd_autocage(ctx, m.v, m.nv, m.t, m.nt, &o, &v, &nv, &t, &nt, NULL) == CD_ERR_INPUT);
    m.v[4] = saved;
    double same[12] = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
    CHECK(cd_autocage(ctx, same, 4, NULL, 0, &o, &v, &nv, &t, &nt, NULL) == CD_ERR_INPUT);
    CHECK(cd_autocage(ctx, NULL, 4, NULL, 0, &o, &v, &nv, &t, &nt, NULL) == CD_ERR_ARGUMENT);
    cd_free(NULL);
    cd_context_destroy(ctx);
    geom_free(&m);
}

/* ------------------------------------------------------------------ */
/* Real models.                                                         */

static int load_obj(const char *path, cd_mesh **out)
{
    cd_context *ctx = make_context(0);
    cd_status st = cd_mesh_load_obj(ctx, path, out);
    if (st != CD_OK) fprintf(stderr, "    %s: %s\n", path, cd_last_error(ctx));
    cd_context_destroy(ctx);
    return st == CD_OK;
}

static void real_model(const char *rel, int gz, int32_t budget, double margin)
{
    const char *data = test_shared_data();
    if (!data) {
        test_skip("no shared data");
        return;
    }
    char path[1024], tmp[1100];
    snprintf(path, sizeof path, "%s/%s", data, rel);
    const char *use = path;
    FILE *f = fopen(path, "rb");
    if (!f) {
        test_skip("model not present");
        return;
    }
    fclose(f);
    if (gz) {
        snprintf(tmp, sizeof tmp, "%s/autocage_model.obj", test_tmpdir());
        char cmd[2400];
        snprintf(cmd, sizeof cmd, "gzip -dc '%s' > '%s'", path, tmp);
        if (system(cmd) != 0) {
            test_skip("gzip failed");
            return;
        }
        use = tmp;
    }
    cd_mesh *m = NULL;
    if (!load_obj(use, &m)) {
        CHECK(0);
        return;
    }
    cage_result r;
    if (make_cage(cd_mesh_vertices(m), cd_mesh_vertex_count(m), cd_mesh_triangles(m), cd_mesh_triangle_count(m), budget,
                  margin, &r)) {
        char name[256];
        snprintf(name, sizeof name, "%s, %d", rel, budget);
        check_cage(name, cd_mesh_vertices(m), cd_mesh_vertex_count(m), cd_mesh_triangles(m), cd_mesh_triangle_count(m),
                   margin, budget, &r);
    }
    free_result(&r);
    cd_mesh_destroy(m);
}

static void test_dragon(void) { real_model("models/stanford_dragon_vrip.obj.gz", 1, 200, 0.01); }
static void test_dragon_res4(void) { real_model("models/stanford_dragon_vrip_res4.obj", 0, 100, 0.01); }
static void test_igea(void) { real_model("models/igea.obj", 0, 200, 0.01); }
static void test_smpl_man(void) { real_model("models/smpl_human_man.obj", 0, 200, 0.005); }
static void test_smpl_woman(void) { real_model("models/smpl_human_woman.obj", 0, 120, 0.01); }
static void test_bunny(void) { real_model("models/stanford_bunny.obj", 0, 150, 0.01); }

/* Generated cage with the published cage's triangle count against the
 * published cage: properties checked, comparison printed. */
static void pair(const char *name, const char *cage_file)
{
    const char *data = test_shared_data();
    if (!data) {
        test_skip("no shared data");
        return;
    }
    char mp[1024], cp[1024];
    snprintf(mp, sizeof mp, "%s/pairs/%s/model.obj", data, name);
    snprintf(cp, sizeof cp, "%s/pairs/%s/%s", data, name, cage_file);
    FILE *f = fopen(mp, "rb");
    if (!f) {
        test_skip("pair not present");
        return;
    }
    fclose(f);
    cd_mesh *m = NULL, *pc = NULL;
    if (!load_obj(mp, &m) || !load_obj(cp, &pc)) {
        CHECK(0);
        cd_mesh_destroy(m);
        return;
    }
    int32_t budget = cd_mesh_triangle_count(pc);
    const double margin = 0.005;
    cage_result r;
    if (make_cage(cd_mesh_vertices(m), cd_mesh_vertex_count(m), cd_mesh_triangles(m), cd_mesh_triangle_count(m), budget,
                  margin, &r)) {
        char label[256];
        snprintf(label, sizeof label, "%s (%d)", name, budget);
        check_cage(label, cd_mesh_vertices(m), cd_mesh_vertex_count(m), cd_mesh_triangles(m), cd_mesh_triangle_count(m),
                   margin, budget, &r);
        cd_context *ctx = make_context(0);
        cd_autocage_report pr = {.struct_size = sizeof pr};
        cd_status st = cd_autocage_measure(ctx, cd_mesh_vertices(m), cd_mesh_vertex_count(m), cd_mesh_triangles(m),
                                           cd_mesh_triangle_count(m), cd_mesh_vertices(pc), cd_mesh_vertex_count(pc),
                                           cd_mesh_triangles(pc), cd_mesh_triangle_count(pc), &pr);
        CHECK(st == CD_OK);
        double d = pr.diagonal;
        if (st == CD_OK)
            fprintf(stderr,
                    "    published %s: vol/model %.3f max %.4f mean %.4f, %lld outside; generated: vol/model %.3f "
                    "max %.4f mean %.4f\n",
                    cage_file, pr.volume_ratio, pr.max_distance / d, pr.mean_distance / d, (long long)pr.outside_count,
                    r.rep.volume_ratio, r.rep.max_distance / d, r.rep.mean_distance / d);
        cd_context_destroy(ctx);
    }
    free_result(&r);
    cd_mesh_destroy(m);
    cd_mesh_destroy(pc);
}

static void test_pair_beast(void) { pair("qmvc_beast", "cage_pgc.obj"); }
static void test_pair_horse(void) { pair("pgc_horse", "cage_pgc.obj"); }
static void test_pair_armadillo(void) { pair("junyu_armadillo", "cage_robust6.obj"); }
static void test_pair_smpl(void) { pair("neuralcage_smpl_rest", "cage_neuralcage.obj"); }
static void test_pair_firehydrant(void) { pair("qmvc_firehydrant", "cage_qmvc.obj"); }
static void test_pair_octopus(void) { pair("pgc_octopus", "cage_pgc.obj"); }

void register_autocage_tests(void)
{
    test_register("autocage_sphere", test_sphere);
    test_register("autocage_torus", test_torus);
    test_register("autocage_two_boxes", test_two_boxes);
    test_register("autocage_u_shape", test_u_shape);
    test_register("autocage_l_shape", test_l_shape);
    test_register("autocage_broken_mesh", test_broken_mesh);
    test_register("autocage_point_cloud", test_point_cloud);
    test_register("autocage_far_from_origin", test_far_from_origin);
    test_register("autocage_deterministic_errors", test_deterministic_and_errors);
    test_register("autocage_real_dragon", test_dragon);
    test_register("autocage_real_dragon_res4", test_dragon_res4);
    test_register("autocage_real_igea", test_igea);
    test_register("autocage_real_smpl_man", test_smpl_man);
    test_register("autocage_real_smpl_woman", test_smpl_woman);
    test_register("autocage_real_bunny", test_bunny);
    test_register("autocage_pair_qmvc_beast", test_pair_beast);
    test_register("autocage_pair_pgc_horse", test_pair_horse);
    test_register("autocage_pair_junyu_armadillo", test_pair_armadillo);
    test_register("autocage_pair_neuralcage_smpl", test_pair_smpl);
    test_register("autocage_pair_qmvc_firehydrant", test_pair_firehydrant);
    test_register("autocage_pair_pgc_octopus", test_pair_octopus);
}
