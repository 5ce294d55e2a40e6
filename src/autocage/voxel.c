/* Voxel stage of the automatic cage: which cells the cage must enclose.
 *
 *  - AC_NEAR: every cell whose cube comes within the margin of a model point
 *    (tested against the box of the points of each occupied cell, so the
 *    cubes left free are at least the margin from every point);
 *  - AC_SURF: cells a model triangle touches (conservative triangle-cube test);
 *  - AC_VOTE: cells inside by a majority of three axis-aligned ray parities
 *    (identical crossings from duplicate faces counted once), which closes
 *    holes in scans;
 *  - AC_SOLID: everything the outside flood fill from the grid border cannot
 *    reach, minus solid pieces holding no point, optionally closed by a ball,
 *    then made well-composed (no edge or vertex critical configurations), so
 *    the boundary of the solid is a closed 2-manifold. */
#include "autocage/autocage.h"
#include <float.h>
#include <stdlib.h>
#include <string.h>

cd_status ac_vox_init(cd_context *ctx, ac_vox *g, const double lo[3], const double hi[3], double h, int pad)
{
    memset(g, 0, sizeof *g);
    size_t count = 1;
    for (int k = 0; k < 3; k++) {
        double cells = ceil((hi[k] - lo[k]) / h) + 1 + 2.0 * pad;
        if (!(cells < 4096))
            return cd_fail(ctx, CD_ERR_ARGUMENT, "autocage: voxel grid too large (%g cells on an axis)", cells);
        g->n[k] = (int)cells;
        g->origin[k] = 0.5 * (lo[k] + hi[k]) - 0.5 * g->n[k] * h;
        count *= (size_t)g->n[k];
    }
    if (count > (size_t)INT32_MAX / 2)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "autocage: voxel grid too large (%zu cells)", count);
    g->h = h;
    g->count = count;
    g->flag = calloc(count, 1);
    if (!g->flag) return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory for a %zu-cell voxel grid", count);
    return CD_OK;
}

void ac_vox_free(ac_vox *g)
{
    if (!g) return;
    free(g->flag);
    memset(g, 0, sizeof *g);
}

static int cell_of(const ac_vox *g, double x, int axis)
{
    double f = floor((x - g->origin[axis]) / g->h);
    if (f < 0) return 0;
    if (f > g->n[axis] - 1) return g->n[axis] - 1;
    return (int)f;
}

cd_status ac_vox_mark_points(cd_context *ctx, ac_vox *g, const double *pts, int32_t n, double margin)
{
    uint32_t *start = cd_calloc_array(g->count + 1, sizeof(uint32_t));
    uint32_t *cell = cd_malloc_array((size_t)n, sizeof(uint32_t));
    int32_t *order = cd_malloc_array((size_t)n, sizeof(int32_t));
    if (!start || !cell || !order) {
        free(start);
        free(cell);
        free(order);
        return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory marking points");
    }
    for (int32_t i = 0; i < n; i++) {
        const double *p = pts + 3 * (size_t)i;
        size_t c = ac_vox_index(g, cell_of(g, p[0], 0), cell_of(g, p[1], 1), cell_of(g, p[2], 2));
        cell[i] = (uint32_t)c;
        start[c + 1]++;
    }
    for (size_t c = 0; c < g->count; c++) start[c + 1] += start[c];
    {
        uint32_t *fill = cd_malloc_array(g->count, sizeof(uint32_t));
        if (!fill) {
            free(start);
            free(cell);
            free(order);
            return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory marking points");
        }
        memcpy(fill, start, sizeof(uint32_t) * g->count);
        for (int32_t i = 0; i < n; i++) order[fill[cell[i]]++] = i;
        free(fill);
    }
    const double h = g->h, m2 = margin * margin;
    for (size_t c = 0; c < g->count; c++) {
        if (start[c] == start[c + 1]) continue;
        double bl[3] = {DBL_MAX, DBL_MAX, DBL_MAX}, bh[3] = {-DBL_MAX, -DBL_MAX, -DBL_MAX};
        for (uint32_t q = start[c]; q < start[c + 1]; q++) {
            const double *p = pts + 3 * (size_t)order[q];
            for (int k = 0; k < 3; k++) {
                bl[k] = fmin(bl[k], p[k]);
                bh[k] = fmax(bh[k], p[k]);
            }
        }
        g->flag[c] |= AC_PT | AC_NEAR;
        int lo[3], hi[3];
        for (int k = 0; k < 3; k++) {
            lo[k] = cell_of(g, bl[k] - margin, k);
            hi[k] = cell_of(g, bh[k] + margin, k);
        }
        for (int z = lo[2]; z <= hi[2]; z++) {
            double cz0 = g->origin[2] + z * h, gz = fmax(0, fmax(cz0 - bh[2], bl[2] - (cz0 + h)));
            for (int y = lo[1]; y <= hi[1]; y++) {
                double cy0 = g->origin[1] + y * h, gy = fmax(0, fmax(cy0 - bh[1], bl[1] - (cy0 + h)));
                double gyz = gy * gy + gz * gz;
                if (gyz >= m2) continue;
                size_t row = ac_vox_index(g, 0, y, z);
                for (int x = lo[0]; x <= hi[0]; x++) {
                    double cx0 = g->origin[0] + x * h, gx = fmax(0, fmax(cx0 - bh[0], bl[0] - (cx0 + h)));
                    if (gx * gx + gyz < m2) g->flag[row + (size_t)x] |= AC_NEAR;
                }
            }
        }
    }
    free(start);
    free(cell);
    free(order);
    return CD_OK;
}

void ac_vox_mark_triangles(ac_vox *g, const double *v, const int32_t *t, int32_t nt)
{
    const double h = g->h, half = 0.5 * h * (1 + 1e-9);
    for (int32_t f = 0; f < nt; f++) {
        const double *a = v + 3 * (size_t)t[3 * f], *b = v + 3 * (size_t)t[3 * f + 1],
                     *c = v + 3 * (size_t)t[3 * f + 2];
        int lo[3], hi[3];
        for (int k = 0; k < 3; k++) {
            lo[k] = cell_of(g, fmin(a[k], fmin(b[k], c[k])) - 1e-9 * h, k);
            hi[k] = cell_of(g, fmax(a[k], fmax(b[k], c[k])) + 1e-9 * h, k);
        }
        if (lo[0] == hi[0] && lo[1] == hi[1] && lo[2] == hi[2]) {
            g->flag[ac_vox_index(g, lo[0], lo[1], lo[2])] |= AC_SURF;
            continue;
        }
        for (int z = lo[2]; z <= hi[2]; z++)
            for (int y = lo[1]; y <= hi[1]; y++)
                for (int x = lo[0]; x <= hi[0]; x++) {
                    size_t i = ac_vox_index(g, x, y, z);
                    if (g->flag[i] & AC_SURF) continue;
                    double ctr[3] = {g->origin[0] + (x + 0.5) * h, g->origin[1] + (y + 0.5) * h,
                                     g->origin[2] + (z + 0.5) * h};
                    if (ac_tri_box_overlap(ctr, half, a, b, c)) g->flag[i] |= AC_SURF;
                }
    }
}

/* ------------------------------------------------------------------ */
/* Ray parity vote.                                                     */

typedef struct {
    int32_t col;
    int32_t up;
    double depth;
} crossing;

static int cmp_crossing(const void *x, const void *y)
{
    const crossing *a = x, *b = y;
    if (a->col != b->col) return a->col < b->col ? -1 : 1;
    if (a->depth != b->depth) return a->depth < b->depth ? -1 : 1;
    return a->up - b->up;
}

/* Edge function of x against the line p->q, exactly antisymmetric in p, q. */
static double edge_fn(const double p[2], const double q[2], const double x[2], int *canonical_forward)
{
    int fwd = p[0] < q[0] || (p[0] == q[0] && p[1] < q[1]);
    const double *s = fwd ? p : q, *e = fwd ? q : p;
    double v = (e[0] - s[0]) * (x[1] - s[1]) - (e[1] - s[1]) * (x[0] - s[0]);
    *canonical_forward = fwd;
    return fwd ? v : -v;
}

cd_status ac_vox_vote(cd_context *ctx, ac_vox *g, const double *v, const int32_t *t, int32_t nt)
{
    uint8_t *votes = calloc(g->count, 1);
    if (!votes) return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (ray vote)");
    const double h = g->h;
    static const double off[3][2] = {{1.37e-4, 2.91e-4}, {3.11e-4, 1.73e-4}, {2.23e-4, 4.07e-4}};
    cd_status st = CD_OK;
    for (int a = 0; a < 3 && st == CD_OK; a++) {
        int b = (a + 1) % 3, c = (a + 2) % 3;
        size_t cap = 1024, n = 0;
        crossing *cr = malloc(cap * sizeof *cr);
        if (!cr) {
            st = cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (ray vote)");
            break;
        }
        for (int32_t f = 0; f < nt; f++) {
            const double *P[3] = {v + 3 * (size_t)t[3 * f], v + 3 * (size_t)t[3 * f + 1], v + 3 * (size_t)t[3 * f + 2]};
            double q[3][2];
            for (int k = 0; k < 3; k++) {
                q[k][0] = P[k][b];
                q[k][1] = P[k][c];
            }
            double minb = fmin(q[0][0], fmin(q[1][0], q[2][0])), maxb = fmax(q[0][0], fmax(q[1][0], q[2][0]));
            double minc = fmin(q[0][1], fmin(q[1][1], q[2][1])), maxc = fmax(q[0][1], fmax(q[1][1], q[2][1]));
            int ib0 = (int)ceil((minb - g->origin[b]) / h - 0.5 - off[a][0]);
            int ib1 = (int)floor((maxb - g->origin[b]) / h - 0.5 - off[a][0]);
            int ic0 = (int)ceil((minc - g->origin[c]) / h - 0.5 - off[a][1]);
            int ic1 = (int)floor((maxc - g->origin[c]) / h - 0.5 - off[a][1]);
            if (ib0 < 0) ib0 = 0;
            if (ic0 < 0) ic0 = 0;
            if (ib1 > g->n[b] - 1) ib1 = g->n[b] - 1;
            if (ic1 > g->n[c] - 1) ic1 = g->n[c] - 1;
            if (ib0 > ib1 || ic0 > ic1) continue;
            int fw;
            double area = edge_fn(q[0], q[1], q[2], &fw);
            if (area == 0) continue; /* seen edge-on: its neighbours carry the crossing */
            double sgn = area > 0 ? 1 : -1;
            /* geometric side of each edge's third vertex for the tie rule */
            int tie_in[3];
            for (int k = 0; k < 3; k++) {
                double s = edge_fn(q[k], q[(k + 1) % 3], q[(k + 2) % 3], &fw);
                double canon = fw ? s : -s; /* against the canonical direction */
                tie_in[k] = canon > 0;
            }
            for (int ic = ic0; ic <= ic1; ic++)
                for (int ib = ib0; ib <= ib1; ib++) {
                    double x[2] = {g->origin[b] + (ib + 0.5 + off[a][0]) * h,
                                   g->origin[c] + (ic + 0.5 + off[a][1]) * h};
                    double e[3];
                    int in = 1;
                    for (int k = 0; k < 3 && in; k++) {
                        e[k] = edge_fn(q[k], q[(k + 1) % 3], x, &fw);
                        if (e[k] == 0) in = tie_in[k];
                        else in = (e[k] > 0) == (sgn > 0);
                    }
                    if (!in) continue;
                    /* barycentric weight of vertex k is e[k+1] / area */
                    double depth = (e[1] * P[0][a] + e[2] * P[1][a] + e[0] * P[2][a]) / area;
                    if (n == cap) {
                        crossing *bigger = realloc(cr, 2 * cap * sizeof *cr);
                        if (!bigger) {
                            st = cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (ray vote)");
                            goto axis_done;
                        }
                        cr = bigger;
                        cap *= 2;
                    }
                    cr[n].col = ib + g->n[b] * ic;
                    cr[n].up = area > 0; /* orientation of the face along the ray */
                    cr[n].depth = depth;
                    n++;
                }
        }
        qsort(cr, n, sizeof *cr, cmp_crossing);
        for (size_t i = 0; i < n;) {
            size_t j = i;
            while (j < n && cr[j].col == cr[i].col) j++;
            /* Merge identical crossings of the same orientation (duplicate
             * faces); coincident opposite ones (two solids touching) both count. */
            size_t m = i;
            for (size_t k = i; k < j; k++) {
                int dup = 0;
                for (size_t q = m; q > i && !dup && cr[k].depth - cr[q - 1].depth <= 1e-9 * h; q--)
                    dup = cr[q - 1].up == cr[k].up;
                if (!dup) cr[m++] = cr[k];
            }
            int ib = cr[i].col % g->n[b], ic = cr[i].col / g->n[b];
            size_t next = i;
            int parity = 0;
            for (int ia = 0; ia < g->n[a]; ia++) {
                double centre = g->origin[a] + (ia + 0.5) * h;
                while (next < m && cr[next].depth < centre) {
                    parity ^= 1;
                    next++;
                }
                if (parity) {
                    int idx[3];
                    idx[a] = ia;
                    idx[b] = ib;
                    idx[c] = ic;
                    votes[ac_vox_index(g, idx[0], idx[1], idx[2])]++;
                }
            }
            i = j;
        }
    axis_done:
        free(cr);
    }
    if (st == CD_OK)
        for (size_t i = 0; i < g->count; i++)
            if (votes[i] >= 2) g->flag[i] |= AC_VOTE;
    free(votes);
    return st;
}

/* ------------------------------------------------------------------ */
/* Flood fills, distance transforms, closing, well-composed repair.     */

/* Marks with `mark` every cell reachable from the border through cells
 * for which free_cell() holds (6-connected). */
typedef int (*cell_pred)(const ac_vox *g, size_t i, const void *user);

static cd_status flood_from_border(cd_context *ctx, ac_vox *g, uint8_t mark, cell_pred free_cell, const void *user)
{
    int32_t *queue = cd_malloc_array(g->count, sizeof(int32_t));
    if (!queue) return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (flood fill)");
    size_t head = 0, tail = 0;
    const int nx = g->n[0], ny = g->n[1], nz = g->n[2];
    for (int z = 0; z < nz; z++)
        for (int y = 0; y < ny; y++)
            for (int x = 0; x < nx; x++) {
                if (!(x == 0 || y == 0 || z == 0 || x == nx - 1 || y == ny - 1 || z == nz - 1)) continue;
                size_t i = ac_vox_index(g, x, y, z);
                if ((g->flag[i] & mark) || !free_cell(g, i, user)) continue;
                g->flag[i] |= mark;
                queue[tail++] = (int32_t)i;
            }
    const size_t sx = 1, sy = (size_t)nx, sz = (size_t)nx * (size_t)ny;
    while (head < tail) {
        size_t i = (size_t)queue[head++];
        int x = (int)(i % (size_t)nx), y = (int)((i / sy) % (size_t)ny), z = (int)(i / sz);
        size_t nb[6];
        int cnt = 0;
        if (x > 0) nb[cnt++] = i - sx;
        if (x < nx - 1) nb[cnt++] = i + sx;
        if (y > 0) nb[cnt++] = i - sy;
        if (y < ny - 1) nb[cnt++] = i + sy;
        if (z > 0) nb[cnt++] = i - sz;
        if (z < nz - 1) nb[cnt++] = i + sz;
        for (int k = 0; k < cnt; k++) {
            size_t j = nb[k];
            if ((g->flag[j] & mark) || !free_cell(g, j, user)) continue;
            g->flag[j] |= mark;
            queue[tail++] = (int32_t)j;
        }
    }
    free(queue);
    return CD_OK;
}

/* Felzenszwalb & Huttenlocher squared distance transform of one line. */
static void dt1d(const double *f, double *d, int n, int *v, double *z)
{
    int k = 0;
    v[0] = 0;
    z[0] = -DBL_MAX;
    z[1] = DBL_MAX;
    for (int q = 1; q < n; q++) {
        double s = ((f[q] + (double)q * q) - (f[v[k]] + (double)v[k] * v[k])) / (2.0 * q - 2.0 * v[k]);
        while (s <= z[k]) {
            k--;
            s = ((f[q] + (double)q * q) - (f[v[k]] + (double)v[k] * v[k])) / (2.0 * q - 2.0 * v[k]);
        }
        k++;
        v[k] = q;
        z[k] = s;
        z[k + 1] = DBL_MAX;
    }
    k = 0;
    for (int q = 0; q < n; q++) {
        while (z[k + 1] < q) k++;
        d[q] = (double)(q - v[k]) * (q - v[k]) + f[v[k]];
    }
}

#define AC_FAR 1e30

/* Squared distance (in cells) from every cell to the nearest cell with a
 * flag in mask. */
static cd_status edt(cd_context *ctx, const ac_vox *g, uint8_t mask, double *d)
{
    int nmax = g->n[0] > g->n[1] ? g->n[0] : g->n[1];
    if (g->n[2] > nmax) nmax = g->n[2];
    double *f = malloc(sizeof(double) * (size_t)nmax), *out = malloc(sizeof(double) * (size_t)nmax);
    double *z = malloc(sizeof(double) * (size_t)(nmax + 1));
    int *v = malloc(sizeof(int) * (size_t)nmax);
    if (!f || !out || !z || !v) {
        free(f);
        free(out);
        free(z);
        free(v);
        return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (distance transform)");
    }
    for (size_t i = 0; i < g->count; i++) d[i] = (g->flag[i] & mask) ? 0 : AC_FAR;
    const size_t stride[3] = {1, (size_t)g->n[0], (size_t)g->n[0] * (size_t)g->n[1]};
    for (int a = 0; a < 3; a++) {
        int b = (a + 1) % 3, c = (a + 2) % 3, n = g->n[a];
        for (int j = 0; j < g->n[c]; j++)
            for (int i = 0; i < g->n[b]; i++) {
                size_t base = (size_t)i * stride[b] + (size_t)j * stride[c];
                for (int q = 0; q < n; q++) f[q] = d[base + (size_t)q * stride[a]];
                dt1d(f, out, n, v, z);
                for (int q = 0; q < n; q++) d[base + (size_t)q * stride[a]] = out[q];
            }
    }
    free(f);
    free(out);
    free(z);
    free(v);
    return CD_OK;
}

typedef struct {
    uint8_t blocked;
} block_mask;
static int free_unless(const ac_vox *g, size_t i, const void *user)
{
    return !(g->flag[i] & ((const block_mask *)user)->blocked);
}
typedef struct {
    const double *d;
    double r2;
} far_from;
static int free_if_far(const ac_vox *g, size_t i, const void *user)
{
    (void)g;
    const far_from *ff = user;
    return ff->d[i] > ff->r2;
}

/* Drops 6-connected solid pieces that hold no model point. */
static cd_status drop_orphans(cd_context *ctx, ac_vox *g)
{
    int32_t *queue = cd_malloc_array(g->count, sizeof(int32_t));
    if (!queue) return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (components)");
    const int nx = g->n[0], ny = g->n[1], nz = g->n[2];
    const size_t sy = (size_t)nx, sz = (size_t)nx * (size_t)ny;
    for (size_t s = 0; s < g->count; s++) {
        if (!(g->flag[s] & AC_SOLID) || (g->flag[s] & AC_TMP)) continue;
        size_t head = 0, tail = 0;
        int has_point = 0;
        g->flag[s] |= AC_TMP;
        queue[tail++] = (int32_t)s;
        while (head < tail) {
            size_t i = (size_t)queue[head++];
            if (g->flag[i] & AC_PT) has_point = 1;
            int x = (int)(i % sy), y = (int)((i / sy) % (size_t)ny), z = (int)(i / sz);
            size_t nb[6];
            int cnt = 0;
            if (x > 0) nb[cnt++] = i - 1;
            if (x < nx - 1) nb[cnt++] = i + 1;
            if (y > 0) nb[cnt++] = i - sy;
            if (y < ny - 1) nb[cnt++] = i + sy;
            if (z > 0) nb[cnt++] = i - sz;
            if (z < nz - 1) nb[cnt++] = i + sz;
            for (int k = 0; k < cnt; k++) {
                size_t j = nb[k];
                if ((g->flag[j] & (AC_SOLID | AC_TMP)) != AC_SOLID) continue;
                g->flag[j] |= AC_TMP;
                queue[tail++] = (int32_t)j;
            }
        }
        if (!has_point)
            for (size_t q = 0; q < tail; q++) g->flag[queue[q]] &= (uint8_t)~AC_SOLID;
    }
    for (size_t i = 0; i < g->count; i++) g->flag[i] &= (uint8_t)~AC_TMP;
    free(queue);
    return CD_OK;
}

/* Critical configurations of a 2x2x2 block (bit x + 2y + 4z set = solid):
 * a diagonal pair in any 2x2 slab (edge), or two opposite corners alone
 * (vertex), for the solid or the empty cells. */
static void critical_table(uint8_t table[256])
{
    for (int p = 0; p < 256; p++) {
        int crit = 0;
        for (int a = 0; a < 3 && !crit; a++)
            for (int s = 0; s < 2 && !crit; s++) {
                int bu = 1 << ((a + 1) % 3), bv = 1 << ((a + 2) % 3), base = s << a;
                int c00 = (p >> base) & 1, c10 = (p >> (base + bu)) & 1, c01 = (p >> (base + bv)) & 1,
                    c11 = (p >> (base + bu + bv)) & 1;
                if (c00 == c11 && c10 == c01 && c00 != c10) crit = 1;
            }
        int pop = 0;
        for (int b = 0; b < 8; b++) pop += (p >> b) & 1;
        if (pop == 2 || pop == 6) {
            int q = pop == 2 ? p : (~p & 255);
            for (int b = 0; b < 8; b++)
                if ((q >> b) & 1 && (q >> (7 - b)) & 1) crit = 1;
        }
        table[p] = (uint8_t)crit;
    }
}

static void make_well_composed(ac_vox *g)
{
    uint8_t table[256];
    critical_table(table);
    const int nx = g->n[0], ny = g->n[1], nz = g->n[2];
    const size_t sy = (size_t)nx, sz = (size_t)nx * (size_t)ny;
    const size_t off[8] = {0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1};
    int changed = 1;
    for (int pass = 0; changed && pass < 1000; pass++) {
        changed = 0;
        for (int z = 0; z + 1 < nz; z++)
            for (int y = 0; y + 1 < ny; y++) {
                size_t row = ac_vox_index(g, 0, y, z);
                for (int x = 0; x + 1 < nx; x++) {
                    size_t b = row + (size_t)x;
                    int p = 0;
                    for (int k = 0; k < 8; k++) p |= ((g->flag[b + off[k]] & AC_SOLID) ? 1 : 0) << k;
                    if (p == 0 || p == 255 || !table[p]) continue;
                    for (int k = 0; k < 8; k++) g->flag[b + off[k]] |= AC_SOLID;
                    changed = 1;
                }
            }
    }
}

cd_status ac_vox_solidify(cd_context *ctx, ac_vox *g, double closing_cells, int use_vote, size_t *solid)
{
    for (size_t i = 0; i < g->count; i++) g->flag[i] &= (uint8_t) ~(AC_SOLID | AC_TMP);
    block_mask bm = {(uint8_t)(AC_SURF | AC_NEAR | (use_vote ? AC_VOTE : 0))};
    cd_status st = flood_from_border(ctx, g, AC_TMP, free_unless, &bm);
    if (st != CD_OK) return st;
    for (size_t i = 0; i < g->count; i++) {
        if (!(g->flag[i] & AC_TMP)) g->flag[i] |= AC_SOLID;
        g->flag[i] &= (uint8_t)~AC_TMP;
    }
    st = drop_orphans(ctx, g);
    if (st != CD_OK) return st;
    if (closing_cells > 0) {
        double *d = cd_malloc_array(g->count, sizeof(double));
        if (!d) return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (closing)");
        st = edt(ctx, g, AC_SOLID, d);
        far_from ff = {d, closing_cells * closing_cells};
        if (st == CD_OK) st = flood_from_border(ctx, g, AC_TMP, free_if_far, &ff);
        if (st == CD_OK) st = edt(ctx, g, AC_TMP, d);
        if (st == CD_OK)
            for (size_t i = 0; i < g->count; i++) {
                if (d[i] > ff.r2) g->flag[i] |= AC_SOLID;
                g->flag[i] &= (uint8_t)~AC_TMP;
            }
        free(d);
        if (st != CD_OK) return st;
    }
    make_well_composed(g);
    size_t count = 0;
    for (size_t i = 0; i < g->count; i++) count += (g->flag[i] & AC_SOLID) != 0;
    if (solid) *solid = count;
    return CD_OK;
}

double ac_vox_model_volume(cd_context *ctx, ac_vox *g)
{
    block_mask bm = {AC_SURF | AC_VOTE};
    if (flood_from_border(ctx, g, AC_TMP, free_unless, &bm) != CD_OK) return 0;
    double cells = 0;
    for (size_t i = 0; i < g->count; i++) {
        if (!(g->flag[i] & AC_TMP)) cells += (g->flag[i] & AC_SURF) ? 0.5 : 1.0;
        g->flag[i] &= (uint8_t)~AC_TMP;
    }
    return cells * g->h * g->h * g->h;
}

/* ------------------------------------------------------------------ */
/* Boundary extraction.                                                 */

cd_status ac_vox_extract(cd_context *ctx, const ac_vox *g, double **verts_out, int32_t *nv_out, int32_t **tris_out,
                         int32_t *nt_out)
{
    *verts_out = NULL;
    *tris_out = NULL;
    *nv_out = *nt_out = 0;
    const int nx = g->n[0], ny = g->n[1], nz = g->n[2];
    const size_t sy = (size_t)nx, sz = (size_t)nx * (size_t)ny;
    /* cells on the grid border are never solid (padding), so neighbours exist */
    size_t faces = 0;
    for (int z = 1; z + 1 < nz; z++)
        for (int y = 1; y + 1 < ny; y++)
            for (int x = 1; x + 1 < nx; x++) {
                size_t i = ac_vox_index(g, x, y, z);
                if (!(g->flag[i] & AC_SOLID)) continue;
                faces += !(g->flag[i - 1] & AC_SOLID) + !(g->flag[i + 1] & AC_SOLID) + !(g->flag[i - sy] & AC_SOLID) +
                         !(g->flag[i + sy] & AC_SOLID) + !(g->flag[i - sz] & AC_SOLID) + !(g->flag[i + sz] & AC_SOLID);
            }
    if (faces == 0) return cd_fail(ctx, CD_ERR_INTERNAL, "autocage: the voxel solid is empty");
    if (faces > (size_t)INT32_MAX / 8) return cd_fail(ctx, CD_ERR_MEMORY, "autocage: voxel surface too large");
    size_t nodes = (size_t)(nx + 1) * (size_t)(ny + 1) * (size_t)(nz + 1);
    int32_t *node = cd_malloc_array(nodes, sizeof(int32_t));
    int32_t *tris = cd_malloc_array(faces * 6, sizeof(int32_t));
    double *verts = cd_malloc_array(faces * 12, sizeof(double)); /* at most four nodes per face */
    if (!node || !tris || !verts) {
        free(node);
        free(tris);
        free(verts);
        return cd_fail(ctx, CD_ERR_MEMORY, "autocage: out of memory (surface extraction)");
    }
    for (size_t i = 0; i < nodes; i++) node[i] = -1;
    int32_t nv = 0;
    size_t nt = 0;
    const size_t ny1 = (size_t)(ny + 1), nx1 = (size_t)(nx + 1);
    /* corner offsets (dx, dy, dz) of the quad of each direction, outward order */
    static const int quad[6][4][3] = {
        {{1, 0, 0}, {1, 1, 0}, {1, 1, 1}, {1, 0, 1}}, /* +x */
        {{0, 0, 0}, {0, 0, 1}, {0, 1, 1}, {0, 1, 0}}, /* -x */
        {{0, 1, 0}, {0, 1, 1}, {1, 1, 1}, {1, 1, 0}}, /* +y */
        {{0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1}}, /* -y */
        {{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}}, /* +z */
        {{0, 0, 0}, {0, 1, 0}, {1, 1, 0}, {1, 0, 0}}, /* -z */
    };
    for (int z = 1; z + 1 < nz; z++)
        for (int y = 1; y + 1 < ny; y++)
            for (int x = 1; x + 1 < nx; x++) {
                size_t i = ac_vox_index(g, x, y, z);
                if (!(g->flag[i] & AC_SOLID)) continue;
                const size_t nb[6] = {i + 1, i - 1, i + sy, i - sy, i + sz, i - sz};
                for (int d = 0; d < 6; d++) {
                    if (g->flag[nb[d]] & AC_SOLID) continue;
                    int32_t id[4];
                    for (int c = 0; c < 4; c++) {
                        int px = x + quad[d][c][0], py = y + quad[d][c][1], pz = z + quad[d][c][2];
                        size_t ni = (size_t)px + nx1 * ((size_t)py + ny1 * (size_t)pz);
                        if (node[ni] < 0) {
                            node[ni] = nv;
                            verts[3 * (size_t)nv] = g->origin[0] + px * g->h;
                            verts[3 * (size_t)nv + 1] = g->origin[1] + py * g->h;
                            verts[3 * (size_t)nv + 2] = g->origin[2] + pz * g->h;
                            nv++;
                        }
                        id[c] = node[ni];
                    }
                    int32_t *t = tris + 3 * nt;
                    t[0] = id[0];
                    t[1] = id[1];
                    t[2] = id[2];
                    t[3] = id[0];
                    t[4] = id[2];
                    t[5] = id[3];
                    nt += 2;
                }
            }
    free(node);
    double *shrunk = realloc(verts, sizeof(double) * 3 * (size_t)nv);
    *verts_out = shrunk ? shrunk : verts;
    *tris_out = tris;
    *nv_out = nv;
    *nt_out = (int32_t)nt;
    return CD_OK;
}
