/* Cage solver geometry: 1-ring adjacency, Laplacian and ARAP weights, the
 * sparse matrices L^T L and the weighted graph Laplacian, and the 3x3
 * rotation fit of the ARAP local step.  Used by cage_solver.c. */
#include "solver/solver_internal.h"
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static cd_status no_memory(cd_context *ctx, const char *what, size_t count, size_t size)
{
    return cd_fail(ctx, CD_ERR_MEMORY, "cage solver: out of memory for %s (%zu x %zu bytes)", what, count, size);
}

static int compare_int(const void *a, const void *b)
{
    int x = *(const int *)a, y = *(const int *)b;
    return (x > y) - (x < y);
}

/* Sorts a short int array in place (insertion sort; lists here are short). */
static void sort_ints(int *v, int count)
{
    if (count > 32) {
        qsort(v, (size_t)count, sizeof *v, compare_int);
        return;
    }
    for (int i = 1; i < count; i++) {
        int x = v[i], j = i - 1;
        while (j >= 0 && v[j] > x) {
            v[j + 1] = v[j];
            j--;
        }
        v[j + 1] = x;
    }
}

/* ------------------------------------------------------------------ */
/* Adjacency                                                            */

cd_status cd_adjacency_build(cd_context *ctx, int n, const int32_t *tri, int triangle_count, cd_adjacency *out)
{
    memset(out, 0, sizeof *out);
    if ((size_t)triangle_count > ((size_t)INT32_MAX) / 6)
        return cd_fail(ctx, CD_ERR_INPUT, "cage solver: too many triangles (%d)", triangle_count);
    int *count = cd_calloc_array((size_t)n + 1, sizeof *count);
    int *raw_start = cd_malloc_array((size_t)n + 1, sizeof *raw_start);
    int *raw = cd_malloc_array((size_t)triangle_count * 6, sizeof *raw);
    if (!count || !raw_start || !raw) {
        free(count);
        free(raw_start);
        free(raw);
        return no_memory(ctx, "the cage adjacency", (size_t)triangle_count * 6, sizeof(int));
    }
    for (int t = 0; t < triangle_count; t++)
        for (int k = 0; k < 3; k++) count[tri[3 * t + k]] += 2;
    raw_start[0] = 0;
    for (int i = 0; i < n; i++) raw_start[i + 1] = raw_start[i] + count[i];
    memset(count, 0, ((size_t)n + 1) * sizeof *count);
    for (int t = 0; t < triangle_count; t++) {
        for (int k = 0; k < 3; k++) {
            int a = tri[3 * t + k], b = tri[3 * t + (k + 1) % 3], c = tri[3 * t + (k + 2) % 3];
            raw[raw_start[a] + count[a]++] = b;
            raw[raw_start[a] + count[a]++] = c;
        }
    }
    /* Sort and make unique in place; count[i] becomes the unique count. */
    int total = 0;
    for (int i = 0; i < n; i++) {
        int *list = raw + raw_start[i];
        int m = raw_start[i + 1] - raw_start[i], u = 0;
        sort_ints(list, m);
        for (int k = 0; k < m; k++)
            if (list[k] != i && (u == 0 || list[u - 1] != list[k])) list[u++] = list[k];
        count[i] = u;
        total += u;
    }
    out->n = n;
    out->start = cd_malloc_array((size_t)n + 1, sizeof *out->start);
    out->nbr = cd_malloc_array((size_t)total, sizeof *out->nbr);
    if (!out->start || !out->nbr) {
        free(count);
        free(raw_start);
        free(raw);
        cd_adjacency_free(out);
        return no_memory(ctx, "the cage adjacency", (size_t)total, sizeof(int));
    }
    out->start[0] = 0;
    for (int i = 0; i < n; i++) {
        out->start[i + 1] = out->start[i] + count[i];
        memcpy(out->nbr + out->start[i], raw + raw_start[i], (size_t)count[i] * sizeof(int));
    }
    free(count);
    free(raw_start);
    free(raw);
    return CD_OK;
}

void cd_adjacency_free(cd_adjacency *adj)
{
    if (!adj) return;
    free(adj->start);
    free(adj->nbr);
    memset(adj, 0, sizeof *adj);
}

int cd_adjacency_find(const cd_adjacency *adj, int i, int j)
{
    int lo = adj->start[i], hi = adj->start[i + 1] - 1;
    while (lo <= hi) {
        int mid = lo + (hi - lo) / 2, v = adj->nbr[mid];
        if (v == j) return mid;
        if (v < j) lo = mid + 1;
        else hi = mid - 1;
    }
    return -1;
}

cd_status cd_components(cd_context *ctx, const cd_adjacency *adj, int *component, int *count)
{
    int n = adj->n, c = 0;
    int *stack = cd_malloc_array((size_t)n, sizeof *stack);
    if (!stack) return no_memory(ctx, "the cage components", (size_t)n, sizeof(int));
    for (int i = 0; i < n; i++) component[i] = -1;
    for (int s = 0; s < n; s++) {
        if (component[s] >= 0) continue;
        int top = 0;
        stack[top++] = s;
        component[s] = c;
        while (top) {
            int v = stack[--top];
            for (int k = adj->start[v]; k < adj->start[v + 1]; k++) {
                int w = adj->nbr[k];
                if (component[w] < 0) {
                    component[w] = c;
                    stack[top++] = w;
                }
            }
        }
        c++;
    }
    free(stack);
    *count = c;
    return CD_OK;
}

/* ------------------------------------------------------------------ */
/* Weights                                                              */

/* Cotangent weights and their guards.  For a triangle (a, b, c) the angle
 * at c has cot = (u . v) / |u x v| with u = a - c, v = b - c.  Near a
 * degenerate triangle |u x v| -> 0 and the cotangent explodes; we floor the
 * denominator at CD_COT_FLOOR * (|u|^2 + |v|^2), which leaves every angle
 * above about 0.006 degrees (and below 179.994) untouched and bounds
 * |cot| by 1 / (2 CD_COT_FLOOR) = 5000, since |u . v| <= (|u|^2 + |v|^2) / 2.
 * The row sum of the half-cotangent weights of a vertex is always positive
 * for non-degenerate triangles (cot A + cot B = sin C / (sin A sin B) for the
 * two angles opposite the vertex's edges), so it can only fail after the
 * guard has clamped a sliver; such a row, or one with heavy cancellation
 * (sum <= CD_COT_ROW_MIN * sum of |weights|, where normalising would blow
 * the weights up), uses the uniform weights instead.  Negative weights of
 * obtuse triangles are kept in the Laplacian (L^T L stays positive
 * semi-definite whatever their sign); for ARAP, whose global matrix must
 * be a positive graph Laplacian, they are clamped to CD_ARAP_MIN_WEIGHT. */
double cd_guarded_cot(const double *a, const double *b, const double *c)
{
    double u[3] = {a[0] - c[0], a[1] - c[1], a[2] - c[2]};
    double v[3] = {b[0] - c[0], b[1] - c[1], b[2] - c[2]};
    double dot = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    double x = u[1] * v[2] - u[2] * v[1], y = u[2] * v[0] - u[0] * v[2], z = u[0] * v[1] - u[1] * v[0];
    double cross = sqrt(x * x + y * y + z * z);
    double floor_ = CD_COT_FLOOR * (u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    double den = cross > floor_ ? cross : floor_;
    if (!(den > 0) || !isfinite(den) || !isfinite(dot)) return 0.0;
    double cot = dot / den;
    const double big = 0.5 / CD_COT_FLOOR;
    if (cot > big) cot = big;
    if (cot < -big) cot = -big;
    return cot;
}

cd_status cd_cotan_sums(cd_context *ctx, const cd_adjacency *adj, const double *vx, const int32_t *tri,
                        int triangle_count, double *edge_cot)
{
    for (int k = 0; k < adj->start[adj->n]; k++) edge_cot[k] = 0.0;
    for (int t = 0; t < triangle_count; t++) {
        for (int k = 0; k < 3; k++) {
            int a = tri[3 * t + k], b = tri[3 * t + (k + 1) % 3], c = tri[3 * t + (k + 2) % 3];
            double half = 0.5 * cd_guarded_cot(vx + 3 * a, vx + 3 * b, vx + 3 * c);
            int ab = cd_adjacency_find(adj, a, b), ba = cd_adjacency_find(adj, b, a);
            if (ab < 0 || ba < 0)
                return cd_fail(ctx, CD_ERR_INTERNAL, "cage solver: edge %d-%d missing from adjacency", a, b);
            edge_cot[ab] += half;
            edge_cot[ba] += half;
        }
    }
    return CD_OK;
}

cd_status cd_laplacian_weights(cd_context *ctx, const cd_adjacency *adj, const double *vx, const int32_t *tri,
                               int triangle_count, cd_laplacian kind, double *w, int *fallback_rows)
{
    int fallback = 0;
    if (kind == CD_LAPLACIAN_COTAN) {
        cd_status st = cd_cotan_sums(ctx, adj, vx, tri, triangle_count, w);
        if (st != CD_OK) return st;
    }
    for (int i = 0; i < adj->n; i++) {
        int s = adj->start[i], e = adj->start[i + 1], deg = e - s;
        if (deg == 0) continue;
        int uniform = kind != CD_LAPLACIAN_COTAN;
        if (!uniform) {
            double sum = 0.0, abs_sum = 0.0;
            for (int k = s; k < e; k++) {
                sum += w[k];
                abs_sum += fabs(w[k]);
            }
            if (isfinite(sum) && isfinite(abs_sum) && sum > CD_COT_ROW_MIN * abs_sum && sum > 0) {
                for (int k = s; k < e; k++) w[k] /= sum;
            } else {
                uniform = 1;
                fallback++;
            }
        }
        if (uniform)
            for (int k = s; k < e; k++) w[k] = 1.0 / deg;
    }
    if (fallback_rows) *fallback_rows = fallback;
    return CD_OK;
}

cd_status cd_arap_weights(cd_context *ctx, const cd_adjacency *adj, const double *vx, const int32_t *tri,
                          int triangle_count, cd_laplacian kind, double *w)
{
    int m = adj->start[adj->n];
    if (kind != CD_LAPLACIAN_COTAN) {
        for (int k = 0; k < m; k++) w[k] = 1.0;
        return CD_OK;
    }
    cd_status st = cd_cotan_sums(ctx, adj, vx, tri, triangle_count, w);
    if (st != CD_OK) return st;
    for (int k = 0; k < m; k++) {
        if (!isfinite(w[k])) w[k] = 1.0;
        else if (w[k] < CD_ARAP_MIN_WEIGHT) w[k] = CD_ARAP_MIN_WEIGHT;
    }
    return CD_OK;
}

/* ------------------------------------------------------------------ */
/* Sparse symmetric matrices                                            */

void cd_symmetric_free(cd_symmetric *m)
{
    if (!m) return;
    free(m->colptr);
    free(m->rowind);
    free(m->val);
    memset(m, 0, sizeof *m);
}

static cd_status symmetric_alloc(cd_context *ctx, cd_symmetric *m, int n, size_t nnz)
{
    memset(m, 0, sizeof *m);
    if (nnz > (size_t)INT32_MAX)
        return cd_fail(ctx, CD_ERR_MEMORY, "cage solver: the system has too many entries (%zu)", nnz);
    m->n = n;
    m->colptr = cd_malloc_array((size_t)n + 1, sizeof *m->colptr);
    m->rowind = cd_malloc_array(nnz, sizeof *m->rowind);
    m->val = cd_calloc_array(nnz, sizeof *m->val);
    if (!m->colptr || !m->rowind || !m->val) {
        cd_symmetric_free(m);
        return no_memory(ctx, "the system matrix", nnz, sizeof(double) + sizeof(int));
    }
    return CD_OK;
}

cd_status cd_graph_laplacian(cd_context *ctx, const cd_adjacency *adj, const double *w, cd_symmetric *out)
{
    int n = adj->n;
    cd_status st = symmetric_alloc(ctx, out, n, (size_t)adj->start[n] + (size_t)n);
    if (st != CD_OK) return st;
    int t = 0;
    for (int j = 0; j < n; j++) {
        out->colptr[j] = t;
        int diag_at = -1;
        double diag = 0.0;
        for (int k = adj->start[j]; k < adj->start[j + 1]; k++) {
            int i = adj->nbr[k];
            if (diag_at < 0 && i > j) diag_at = t++;
            out->rowind[t] = i;
            out->val[t] = -w[k];
            diag += w[k];
            t++;
        }
        if (diag_at < 0) diag_at = t++;
        out->rowind[diag_at] = j;
        out->val[diag_at] = diag;
    }
    out->colptr[n] = t;
    return CD_OK;
}

cd_status cd_normal_matrix(cd_context *ctx, const cd_adjacency *adj, const double *w, cd_symmetric *out)
{
    int n = adj->n;
    memset(out, 0, sizeof *out);
    /* Row k of L: (k, 1) and (j, -w_kj) for j in N(k).  L's pattern is
     * symmetric, so column j of L has rows {j} u N(j), and column j of
     * K = L^T L has the rows of the 2-ring of j. */
    int *mark = cd_malloc_array((size_t)n, sizeof *mark);
    int *pos = cd_malloc_array((size_t)n, sizeof *pos);
    if (!mark || !pos) {
        free(mark);
        free(pos);
        return no_memory(ctx, "the system pattern", (size_t)n, 2 * sizeof(int));
    }
    for (int i = 0; i < n; i++) mark[i] = -1;
    size_t nnz = 0;
    for (int j = 0; j < n; j++) {
        mark[j] = j;
        nnz++;
        for (int a = adj->start[j]; a < adj->start[j + 1]; a++) {
            int k = adj->nbr[a];
            if (mark[k] != j) {
                mark[k] = j;
                nnz++;
            }
            for (int b = adj->start[k]; b < adj->start[k + 1]; b++) {
                int i = adj->nbr[b];
                if (mark[i] != j) {
                    mark[i] = j;
                    nnz++;
                }
            }
        }
    }
    cd_status st = symmetric_alloc(ctx, out, n, nnz);
    if (st != CD_OK) {
        free(mark);
        free(pos);
        return st;
    }
    for (int i = 0; i < n; i++) mark[i] = -1;
    int t = 0;
    for (int j = 0; j < n; j++) {
        int first = t;
        out->colptr[j] = t;
        mark[j] = j;
        out->rowind[t++] = j;
        for (int a = adj->start[j]; a < adj->start[j + 1]; a++) {
            int k = adj->nbr[a];
            if (mark[k] != j) {
                mark[k] = j;
                out->rowind[t++] = k;
            }
            for (int b = adj->start[k]; b < adj->start[k + 1]; b++) {
                int i = adj->nbr[b];
                if (mark[i] != j) {
                    mark[i] = j;
                    out->rowind[t++] = i;
                }
            }
        }
        sort_ints(out->rowind + first, t - first);
        for (int q = first; q < t; q++) pos[out->rowind[q]] = q;
        /* K_ij = sum_k L_ki L_kj over the rows k with L_kj != 0. */
        for (int a = adj->start[j] - 1; a < adj->start[j + 1]; a++) {
            int k = a < adj->start[j] ? j : adj->nbr[a];
            double lkj;
            if (k == j) {
                lkj = 1.0;
            } else {
                int q = cd_adjacency_find(adj, k, j);
                lkj = q >= 0 ? -w[q] : 0.0;
            }
            if (adj->start[k] == adj->start[k + 1]) continue; /* isolated: zero row */
            out->val[pos[k]] += lkj;                          /* L_kk = 1 */
            for (int b = adj->start[k]; b < adj->start[k + 1]; b++) out->val[pos[adj->nbr[b]]] += -w[b] * lkj;
        }
    }
    out->colptr[n] = t;
    free(mark);
    free(pos);
    return CD_OK;
}

void cd_symmetric_mul3(const cd_symmetric *m, const double *x, double *y)
{
    int n = m->n;
    for (int c = 0; c < 3; c++) {
        const double *xc = x + (size_t)c * n;
        double *yc = y + (size_t)c * n;
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int t = m->colptr[j]; t < m->colptr[j + 1]; t++) s += m->val[t] * xc[m->rowind[t]];
            yc[j] = s; /* symmetric: column j = row j */
        }
    }
}

/* ------------------------------------------------------------------ */
/* Rotation fit (ARAP local step)                                       */

/* One-sided Jacobi SVD (Hestenes): right rotations orthogonalise the
 * columns of A = S until A = S V has orthogonal columns a_k = sigma_k u_k.
 * It works on S itself, not on S^T S, so small singular values keep their
 * relative accuracy, and a zero column (rank-deficient S, e.g. a planar
 * 1-ring) needs no division: the missing u is completed by cross products. */
void cd_rotation_fit(const double S[9], double R[9])
{
    static const double identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    double scale = 0.0;
    for (int k = 0; k < 9; k++) {
        double v = fabs(S[k]);
        if (!(v <= DBL_MAX)) { /* NaN or infinite */
            memcpy(R, identity, sizeof identity);
            return;
        }
        if (v > scale) scale = v;
    }
    if (!(scale > 0)) {
        memcpy(R, identity, sizeof identity);
        return;
    }
    double A[3][3], V[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) A[r][c] = S[3 * r + c] / scale;
    static const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    /* A column whose norm is at roundoff level of ||A|| (rank-deficient S)
     * has a meaningless direction: rotating it against the others would go
     * on forever, so it counts as zero. */
    double negligible = 0.0;
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) negligible += A[r][c] * A[r][c];
    negligible *= 1e-30;
    for (int sweep = 0; sweep < 40; sweep++) {
        int rotated = 0;
        for (int q = 0; q < 3; q++) {
            int p = pairs[q][0], r = pairs[q][1];
            double alpha = 0, beta = 0, gamma = 0;
            for (int k = 0; k < 3; k++) {
                alpha += A[k][p] * A[k][p];
                beta += A[k][r] * A[k][r];
                gamma += A[k][p] * A[k][r];
            }
            if (gamma == 0.0 || fabs(gamma) <= 1e-15 * sqrt(alpha * beta) || alpha <= negligible || beta <= negligible)
                continue;
            rotated = 1;
            double zeta = (beta - alpha) / (2.0 * gamma);
            double t = (zeta >= 0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
            double c = 1.0 / sqrt(1.0 + t * t), s = c * t;
            for (int k = 0; k < 3; k++) {
                double ap = A[k][p], ar = A[k][r];
                A[k][p] = c * ap - s * ar;
                A[k][r] = s * ap + c * ar;
                double vp = V[k][p], vr = V[k][r];
                V[k][p] = c * vp - s * vr;
                V[k][r] = s * vp + c * vr;
            }
        }
        if (!rotated) break;
    }
    double sigma[3];
    for (int c = 0; c < 3; c++) sigma[c] = sqrt(A[0][c] * A[0][c] + A[1][c] * A[1][c] + A[2][c] * A[2][c]);
    int o[3] = {0, 1, 2};
    for (int i = 0; i < 3; i++)
        for (int j = i + 1; j < 3; j++)
            if (sigma[o[j]] > sigma[o[i]]) {
                int tmp = o[i];
                o[i] = o[j];
                o[j] = tmp;
            }
    double u[3][3], v[3][3]; /* u[k], v[k]: k-th singular vectors */
    for (int k = 0; k < 3; k++)
        for (int r = 0; r < 3; r++) {
            u[k][r] = A[r][o[k]];
            v[k][r] = V[r][o[k]];
        }
    /* u0 = a0 / sigma0 (sigma0 > 0 because S != 0). */
    for (int r = 0; r < 3; r++) u[0][r] /= sigma[o[0]];
    /* u1: a1 orthogonalised against u0, or any unit vector orthogonal to u0. */
    double d = u[0][0] * u[1][0] + u[0][1] * u[1][1] + u[0][2] * u[1][2];
    for (int r = 0; r < 3; r++) u[1][r] -= d * u[0][r];
    double len = sqrt(u[1][0] * u[1][0] + u[1][1] * u[1][1] + u[1][2] * u[1][2]);
    if (len > 1e-13 * sigma[o[0]]) {
        for (int r = 0; r < 3; r++) u[1][r] /= len;
    } else {
        int axis = 0; /* the axis least aligned with u0 */
        for (int r = 1; r < 3; r++)
            if (fabs(u[0][r]) < fabs(u[0][axis])) axis = r;
        double e[3] = {0, 0, 0};
        e[axis] = 1.0;
        d = u[0][axis];
        for (int r = 0; r < 3; r++) u[1][r] = e[r] - d * u[0][r];
        len = sqrt(u[1][0] * u[1][0] + u[1][1] * u[1][1] + u[1][2] * u[1][2]);
        for (int r = 0; r < 3; r++) u[1][r] /= len;
    }
    /* u2 = u0 x u1 makes U a rotation (det +1). */
    u[2][0] = u[0][1] * u[1][2] - u[0][2] * u[1][1];
    u[2][1] = u[0][2] * u[1][0] - u[0][0] * u[1][2];
    u[2][2] = u[0][0] * u[1][1] - u[0][1] * u[1][0];
    /* det(V U^T) = det(V): a reflection flips the smallest singular vector. */
    double detv = v[0][0] * (v[1][1] * v[2][2] - v[1][2] * v[2][1]) -
                  v[0][1] * (v[1][0] * v[2][2] - v[1][2] * v[2][0]) + v[0][2] * (v[1][0] * v[2][1] - v[1][1] * v[2][0]);
    if (detv < 0)
        for (int r = 0; r < 3; r++) v[2][r] = -v[2][r];
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) R[3 * r + c] = v[0][r] * u[0][c] + v[1][r] * u[1][c] + v[2][r] * u[2][c];
}
