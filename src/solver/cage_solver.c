/* Cage solver: Laplacian least squares (Sorkine et al. 2004) and ARAP
 * (Sorkine & Alexa 2007) from positional handle constraints, factored once
 * with CHOLMOD.
 *
 * Laplacian method.  With L the normalised Laplacian (uniform or cotan,
 * cage_laplacian.c), delta = L P and handle targets u, the penalty form
 * minimises |L P* - delta|^2 + w^2 sum_j |P*_I(j) - u_j|^2, i.e. solves
 *     (K + w^2 C^T C) P* = K P + w^2 C^T u,      K = L^T L
 * (L^T delta = L^T L P = K P).  The exact form eliminates the handle
 * unknowns: (L_F^T L_F) x_F = L_F^T (delta - L_H u), i.e.
 *     K_FF x_F = (K P)_F - K_FH u.
 *
 * ARAP method.  With symmetric edge weights w_ij (uniform 1 or cotan clamped
 * positive) and the weighted graph Laplacian K, the energy
 *     1/2 sum_i sum_{j in N(i)} w_ij |(p'_i - p'_j) - R_i (p_i - p_j)|^2
 *     + w^2 sum_j |p'_I(j) - u_j|^2        (the penalty term; or exact)
 * is minimised by alternating the local step (R_i from the SVD of
 * S_i = sum_j w_ij e_ij e'_ij^T) and the global step
 *     (K + w^2 C^T C) P' = b(R) + w^2 C^T u,
 *     b_i = sum_j w_ij / 2 (R_i + R_j) (p_i - p_j),
 * whose matrix does not depend on R: it is factored once and reused by every
 * iteration of every solve.  The initial guess is the same system with all
 * R_i = I (Laplacian editing with the ARAP Laplacian), so every solve
 * depends only on its targets.  Iterations stop after arap_iterations or
 * when max_i |p_i^(k) - p_i^(k-1)| / (rest bounding-box diagonal) falls below
 * arap_tolerance.
 *
 * One matrix pattern for every handle set.  Both forms are stored on the full
 * n x n pattern of K: the penalty adds w^2 to handle diagonals (always
 * present in K's pattern), the exact form keeps the handle rows and columns
 * as explicit zeros with a unit diagonal (x_H = u, decoupled).  So
 * cholmod_analyze runs once per solver and cd_solver_set_handles only
 * refactors numerically.  Handles are written exactly at their targets in
 * exact mode. */
#include "solver/solver_internal.h"
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <stddef.h>

struct cd_solver {
    cholmod_common cm;
    int cm_started;
    cd_solver_options opt;
    double w2; /* weight squared (penalty form) */
    int n;
    double *rest;    /* n x 3 column-major */
    double diagonal; /* rest bounding-box diagonal (ARAP tolerance scale) */
    int *component;  /* connected component of each vertex */
    int component_count;
    cd_adjacency adj;  /* ARAP cells */
    double *edge_w;    /* ARAP edge weights, parallel to adj.nbr */
    cd_symmetric K;    /* L^T L (Laplacian) or graph Laplacian (ARAP) */
    double *b0;        /* K P, n x 3 */
    cholmod_sparse *A; /* upper triangle of the system, stype 1 */
    cholmod_factor *F;
    cholmod_dense *B, *X, *Y, *E; /* right-hand side; cholmod_solve2 workspace */
    int32_t *handles;
    int handle_count;
    int *handle_pos; /* n: position in handles or -1 */
    double *u;       /* handle_count x 3 interleaved: current targets */
    double *rot;     /* ARAP: 9 n */
    double *cur;     /* n x 3: the solution (ARAP: current iterate) */
    double *rhs;     /* ARAP: n x 3 */
    int analyses, factorizations, last_iterations;
    int fallback_rows;
    double analyse_seconds, factor_seconds;
};

void cd_solver_options_init(cd_solver_options *o)
{
    if (!o) return;
    memset(o, 0, sizeof *o);
    o->struct_size = sizeof *o;
    o->method = CD_METHOD_LAPLACIAN;
    o->laplacian = CD_LAPLACIAN_UNIFORM;
    o->weight = 1.0;
    o->exact = 0;
    o->arap_iterations = 10;
    o->arap_tolerance = 1e-6;
}

/* ------------------------------------------------------------------ */
/* CHOLMOD                                                              */

const char *cd_cholmod_status_text(int status)
{
    switch (status) {
    case CHOLMOD_OK: return "CHOLMOD_OK: success";
    case CHOLMOD_NOT_INSTALLED: return "CHOLMOD_NOT_INSTALLED: method not installed";
    case CHOLMOD_OUT_OF_MEMORY: return "CHOLMOD_OUT_OF_MEMORY: out of memory";
    case CHOLMOD_TOO_LARGE: return "CHOLMOD_TOO_LARGE: integer overflow";
    case CHOLMOD_INVALID: return "CHOLMOD_INVALID: invalid input";
    case CHOLMOD_GPU_PROBLEM: return "CHOLMOD_GPU_PROBLEM: GPU error";
    case CHOLMOD_NOT_POSDEF: return "CHOLMOD_NOT_POSDEF: matrix not positive definite";
    case CHOLMOD_DSMALL: return "CHOLMOD_DSMALL: diagonal entry of the factor too small";
    }
    return "unknown CHOLMOD status";
}

int cd_cholmod_start(cholmod_common *cm)
{
    if (!cholmod_start(cm)) return 0;
    cm->print = 0;            /* never print, not even errors */
    cm->error_handler = NULL; /* status is checked after every call */
    /* Simplicial factors are computed as LL' (not LDL'): LDL' would accept an
     * indefinite matrix without complaint, LL' reports CHOLMOD_NOT_POSDEF. */
    cm->final_ll = 1;
    return 1;
}

static cd_status cholmod_failure(cd_context *ctx, cholmod_common *cm, const char *what)
{
    int status = cm->status;
    if (status == CHOLMOD_OK) status = CHOLMOD_INVALID; /* returned failure without status */
    return cd_fail(ctx, status == CHOLMOD_OUT_OF_MEMORY ? CD_ERR_MEMORY : CD_ERR_SOLVER,
                   "cage solver: %s failed: CHOLMOD status %d (%s)", what, status, cd_cholmod_status_text(status));
}

cd_status cd_cholmod_factor(cd_context *ctx, cholmod_common *cm, cholmod_sparse *A, cholmod_factor **factor,
                            int *analyses, int *factorizations, const char *what, double *seconds_analyse,
                            double *seconds_factor)
{
    cholmod_factor *f;
    char label[160];
    if (!*factor) {
        double t0 = cd_now();
        cm->status = CHOLMOD_OK;
        f = cholmod_analyze(A, cm);
        if (!f || cm->status < CHOLMOD_OK) {
            if (f) cholmod_free_factor(&f, cm);
            snprintf(label, sizeof label, "symbolic analysis of %s", what);
            return cholmod_failure(ctx, cm, label);
        }
        if (seconds_analyse) *seconds_analyse = cd_now() - t0;
        (*analyses)++;
    } else {
        cm->status = CHOLMOD_OK;
        f = cholmod_copy_factor(*factor, cm);
        if (!f || cm->status < CHOLMOD_OK) {
            if (f) cholmod_free_factor(&f, cm);
            snprintf(label, sizeof label, "copying the factor of %s", what);
            return cholmod_failure(ctx, cm, label);
        }
    }
    double t0 = cd_now();
    cm->status = CHOLMOD_OK;
    int ok = cholmod_factorize(A, f, cm);
    double t1 = cd_now();
    if (!ok || cm->status != CHOLMOD_OK || f->minor < f->n) {
        cd_status st;
        if (cm->status == CHOLMOD_NOT_POSDEF || (ok && cm->status == CHOLMOD_OK)) {
            int status = cm->status == CHOLMOD_OK ? CHOLMOD_NOT_POSDEF : cm->status;
            st = cd_fail(ctx, CD_ERR_SOLVER,
                         "cage solver: factorisation of %s failed: CHOLMOD status %d (%s) at "
                         "column %d of %d; the handles may leave part of the cage unconstrained",
                         what, status, cd_cholmod_status_text(status), (int)f->minor, (int)f->n);
        } else {
            snprintf(label, sizeof label, "factorisation of %s", what);
            st = cholmod_failure(ctx, cm, label);
        }
        cholmod_free_factor(&f, cm);
        return st;
    }
    /* Positive pivots can still hide a numerically singular matrix (a
     * singular one factorises with roundoff-sized pivots).  cholmod_rcond
     * gives (min diag L / max diag L)^2, an upper bound on the reciprocal
     * condition number, so a value below machine epsilon means singular. */
    double rcond = cholmod_rcond(f, cm);
    if (!(rcond >= DBL_EPSILON)) {
        cholmod_free_factor(&f, cm);
        return cd_fail(ctx, CD_ERR_SOLVER,
                       "cage solver: %s is numerically singular (CHOLMOD reciprocal condition "
                       "estimate %.3g); the handles may leave part of the cage unconstrained",
                       what, rcond);
    }
    if (seconds_factor) *seconds_factor = t1 - t0;
    (*factorizations)++;
    if (*factor) cholmod_free_factor(factor, cm);
    *factor = f;
    return CD_OK;
}

/* ------------------------------------------------------------------ */
/* Handles                                                              */

/* Checks a handle set (count, range, repeats, one per component) and
 * returns the positions array (n entries, -1 for free vertices). */
static cd_status check_handles(cd_context *ctx, const cd_solver *s, const int32_t *handles, int32_t count,
                               int **pos_out)
{
    *pos_out = NULL;
    if (count < 1)
        return cd_fail(ctx, CD_ERR_ARGUMENT,
                       "cage solver: at least one handle is needed: the system is singular "
                       "without one (handle_count is %d)",
                       (int)count);
    if (!handles) return cd_fail(ctx, CD_ERR_ARGUMENT, "cage solver: handles is NULL");
    int *pos = cd_malloc_array((size_t)s->n, sizeof *pos);
    int *seen = cd_calloc_array((size_t)s->component_count, sizeof *seen);
    if (!pos || !seen) {
        free(pos);
        free(seen);
        return cd_fail(ctx, CD_ERR_MEMORY, "cage solver: out of memory for the handle set");
    }
    for (int i = 0; i < s->n; i++) pos[i] = -1;
    cd_status st = CD_OK;
    for (int32_t k = 0; k < count && st == CD_OK; k++) {
        int32_t v = handles[k];
        if (v < 0 || v >= s->n)
            st = cd_fail(ctx, CD_ERR_INPUT,
                         "cage solver: handle %d is vertex %d, out of range (the cage has %d "
                         "vertices, 0..%d)",
                         (int)k, (int)v, s->n, s->n - 1);
        else if (pos[v] >= 0)
            st = cd_fail(ctx, CD_ERR_INPUT,
                         "cage solver: vertex %d is repeated: handles %d and %d (indices must be "
                         "unique)",
                         (int)v, pos[v], (int)k);
        else {
            pos[v] = (int)k;
            seen[s->component[v]] = 1;
        }
    }
    for (int v = 0; v < s->n && st == CD_OK; v++) {
        if (seen[s->component[v]]) continue;
        if (s->adj.start[v] == s->adj.start[v + 1])
            st = cd_fail(ctx, CD_ERR_INPUT,
                         "cage solver: vertex %d is used by no triangle and is not a handle: "
                         "nothing determines its position (make it a handle or remove it)",
                         v);
        else
            st = cd_fail(ctx, CD_ERR_INPUT,
                         "cage solver: the cage has %d separate parts and the part containing "
                         "vertex %d has no handle: the system is singular without one",
                         s->component_count, v);
        seen[s->component[v]] = 1; /* report once */
    }
    free(seen);
    if (st != CD_OK) {
        free(pos);
        return st;
    }
    *pos_out = pos;
    return CD_OK;
}

/* Fills the numeric values of A (upper triangle of K, same pattern) for the
 * handle positions `pos`. */
static void fill_system(cd_solver *s, const int *pos)
{
    int *Ap = s->A->p;
    double *Ax = s->A->x;
    for (int j = 0; j < s->n; j++) {
        int a = Ap[j];
        for (int t = s->K.colptr[j]; t < s->K.colptr[j + 1]; t++) {
            int i = s->K.rowind[t];
            if (i > j) break;
            double v = s->K.val[t];
            if (s->opt.exact) {
                if (pos[i] >= 0 || pos[j] >= 0) v = i == j ? 1.0 : 0.0;
            } else if (i == j && pos[i] >= 0) {
                v += s->w2;
            }
            Ax[a++] = v;
        }
    }
}

/* B = base + handle terms (column-major n x 3) for targets s->u. */
static void build_rhs(cd_solver *s, const double *base)
{
    int n = s->n;
    double *B = s->B->x;
    memcpy(B, base, (size_t)n * 3 * sizeof *B);
    for (int k = 0; k < s->handle_count; k++) {
        int v = s->handles[k];
        const double *u = s->u + 3 * k;
        if (s->opt.exact) {
            for (int t = s->K.colptr[v]; t < s->K.colptr[v + 1]; t++) {
                int i = s->K.rowind[t];
                if (s->handle_pos[i] >= 0) continue;
                double kv = s->K.val[t];
                B[i] -= kv * u[0];
                B[i + n] -= kv * u[1];
                B[i + 2 * n] -= kv * u[2];
            }
        } else {
            B[v] += s->w2 * u[0];
            B[v + n] += s->w2 * u[1];
            B[v + 2 * n] += s->w2 * u[2];
        }
    }
    if (s->opt.exact)
        for (int k = 0; k < s->handle_count; k++)
            for (int c = 0; c < 3; c++) B[s->handles[k] + c * n] = s->u[3 * k + c];
}

/* X = A^-1 B; in exact mode the handle rows are set to the targets. */
static cd_status solve_system(cd_context *ctx, cd_solver *s, double *x)
{
    cholmod_common *cm = &s->cm;
    cm->status = CHOLMOD_OK;
    if (!cholmod_solve2(CHOLMOD_A, s->F, s->B, NULL, &s->X, NULL, &s->Y, &s->E, cm) || cm->status < CHOLMOD_OK || !s->X)
        return cholmod_failure(ctx, cm, "cholmod_solve2");
    int n = s->n;
    const double *X = s->X->x;
    for (size_t k = 0; k < (size_t)n * 3; k++)
        if (!isfinite(X[k]))
            return cd_fail(ctx, CD_ERR_SOLVER,
                           "cage solver: the solution is not finite at vertex %d (the system is "
                           "numerically singular)",
                           (int)(k % (size_t)n));
    memcpy(x, X, (size_t)n * 3 * sizeof *x);
    if (s->opt.exact)
        for (int k = 0; k < s->handle_count; k++)
            for (int c = 0; c < 3; c++) x[s->handles[k] + c * n] = s->u[3 * k + c];
    return CD_OK;
}

/* ------------------------------------------------------------------ */
/* Create / destroy                                                     */

void cd_solver_destroy(cd_solver *s)
{
    if (!s) return;
    if (s->cm_started) {
        cholmod_free_factor(&s->F, &s->cm);
        cholmod_free_sparse(&s->A, &s->cm);
        cholmod_free_dense(&s->B, &s->cm);
        cholmod_free_dense(&s->X, &s->cm);
        cholmod_free_dense(&s->Y, &s->cm);
        cholmod_free_dense(&s->E, &s->cm);
        cholmod_finish(&s->cm);
    }
    free(s->rest);
    free(s->component);
    cd_adjacency_free(&s->adj);
    free(s->edge_w);
    cd_symmetric_free(&s->K);
    free(s->b0);
    free(s->handles);
    free(s->handle_pos);
    free(s->u);
    free(s->rot);
    free(s->cur);
    free(s->rhs);
    free(s);
}

static cd_status check_options(cd_context *ctx, const cd_solver_options *o)
{
    if (o->method != CD_METHOD_LAPLACIAN && o->method != CD_METHOD_ARAP)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cage solver: unknown method %d", (int)o->method);
    if (o->laplacian != CD_LAPLACIAN_UNIFORM && o->laplacian != CD_LAPLACIAN_COTAN)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cage solver: unknown Laplacian %d", (int)o->laplacian);
    if (!(o->weight > 0) || !isfinite(o->weight) || !(o->weight * o->weight > 0) || !isfinite(o->weight * o->weight))
        return cd_fail(ctx, CD_ERR_ARGUMENT,
                       "cage solver: handle weight must be positive and finite (and so must its "
                       "square), got %g",
                       o->weight);
    if (o->exact != 0 && o->exact != 1)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cage solver: exact must be 0 or 1, got %d", o->exact);
    if (o->arap_iterations < 0)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cage solver: arap_iterations must be >= 0, got %d", o->arap_iterations);
    if (!(o->arap_tolerance >= 0) || !isfinite(o->arap_tolerance))
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cage solver: arap_tolerance must be finite and >= 0, got %g",
                       o->arap_tolerance);
    return CD_OK;
}

static cd_status check_cage(cd_context *ctx, const cd_cage *cage)
{
    if (cage->vertex_count < 1 || cage->triangle_count < 1 || !cage->vertices || !cage->triangles)
        return cd_fail(ctx, CD_ERR_INPUT, "cage solver: the cage is empty (%d vertices, %d triangles)",
                       (int)cage->vertex_count, (int)cage->triangle_count);
    for (int32_t t = 0; t < cage->triangle_count; t++)
        for (int k = 0; k < 3; k++) {
            int32_t v = cage->triangles[3 * t + k];
            if (v < 0 || v >= cage->vertex_count)
                return cd_fail(ctx, CD_ERR_INPUT, "cage solver: triangle %d uses vertex %d, out of range (%d vertices)",
                               (int)t, (int)v, (int)cage->vertex_count);
        }
    for (int64_t k = 0; k < 3 * (int64_t)cage->vertex_count; k++)
        if (!isfinite(cage->vertices[k]))
            return cd_fail(ctx, CD_ERR_INPUT, "cage solver: vertex %d has a non-finite coordinate", (int)(k / 3));
    return CD_OK;
}

cd_status cd_solver_create(cd_context *ctx, const cd_cage *cage, const int32_t *handles, int64_t handle_count_in,
                           const cd_solver_options *options, cd_solver **out)
{
    if (!out) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_solver_create: out is NULL");
    *out = NULL;
    if (!cage) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_solver_create: cage is NULL");
    if (cd_check_max_count(ctx, "cd_solver_create", "handle", handle_count_in) != CD_OK) return CD_ERR_ARGUMENT;
    const int32_t handle_count = handle_count_in < 0 ? -1 : (int32_t)handle_count_in;
    cd_solver_options opt;
    cd_solver_options_init(&opt);
    if (options) {
        if (cd_struct_size_check(ctx, NULL, 0, "cd_solver_create: options", options,
                                 CD_STRUCT_MIN(cd_solver_options, arap_tolerance), sizeof opt) != CD_OK)
            return CD_ERR_ARGUMENT;
        cd_struct_read(&opt, sizeof opt, options);
    }
    cd_status status = check_options(ctx, &opt);
    if (status != CD_OK) return status;
    if (handle_count < 1)
        return cd_fail(ctx, CD_ERR_ARGUMENT,
                       "cage solver: at least one handle is needed: the system is singular "
                       "without one (handle_count is %lld)",
                       (long long)handle_count_in);
    if (!handles) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_solver_create: handles is NULL");
    status = check_cage(ctx, cage);
    if (status != CD_OK) return status;

    cd_solver *s = calloc(1, sizeof *s);
    if (!s) return cd_fail_alloc(ctx, "a cage solver", 1, sizeof *s);
    int *pos = NULL;
    double *lap_w = NULL;
    s->opt = opt;
    s->w2 = opt.weight * opt.weight;
    int n = s->n = cage->vertex_count;
    const double *vx = cage->vertices;
    const int32_t *tri = cage->triangles;
    int tcount = cage->triangle_count;

    CD_TRY_ALLOC(ctx, s->rest, (size_t)n * 3, "the rest cage");
    for (int i = 0; i < n; i++)
        for (int c = 0; c < 3; c++) s->rest[i + (size_t)c * n] = vx[3 * i + c];
    double lo[3], hi[3];
    s->diagonal = cd_bbox(vx, n, lo, hi);
    if (!(s->diagonal > 0) || !isfinite(s->diagonal)) s->diagonal = 1.0;

    CD_TRY(cd_adjacency_build(ctx, n, tri, tcount, &s->adj));
    CD_TRY_ALLOC(ctx, s->component, n, "the cage components");
    CD_TRY(cd_components(ctx, &s->adj, s->component, &s->component_count));
    CD_TRY(check_handles(ctx, s, handles, handle_count, &pos));

    int m = s->adj.start[n];
    if (opt.method == CD_METHOD_ARAP) {
        CD_TRY_ALLOC(ctx, s->edge_w, m, "the ARAP weights");
        CD_TRY(cd_arap_weights(ctx, &s->adj, vx, tri, tcount, opt.laplacian, s->edge_w));
        CD_TRY(cd_graph_laplacian(ctx, &s->adj, s->edge_w, &s->K));
        CD_TRY_ALLOC(ctx, s->rot, (size_t)n * 9, "the ARAP rotations");
        CD_TRY_ALLOC(ctx, s->rhs, (size_t)n * 3, "the ARAP right-hand side");
    } else {
        CD_TRY_ALLOC(ctx, lap_w, m, "the Laplacian weights");
        CD_TRY(cd_laplacian_weights(ctx, &s->adj, vx, tri, tcount, opt.laplacian, lap_w, &s->fallback_rows));
        CD_TRY(cd_normal_matrix(ctx, &s->adj, lap_w, &s->K));
        free(lap_w);
        lap_w = NULL;
    }
    CD_TRY_ALLOC(ctx, s->b0, (size_t)n * 3, "the right-hand side");
    CD_TRY_ALLOC(ctx, s->cur, (size_t)n * 3, "the solution");
    cd_symmetric_mul3(&s->K, s->rest, s->b0);

    if (!cd_cholmod_start(&s->cm)) {
        status = cd_fail(ctx, CD_ERR_SOLVER, "cage solver: cholmod_start failed");
        goto done;
    }
    s->cm_started = 1;
    size_t upper = 0;
    for (int j = 0; j < n; j++)
        for (int t = s->K.colptr[j]; t < s->K.colptr[j + 1] && s->K.rowind[t] <= j; t++) upper++;
    s->cm.status = CHOLMOD_OK;
    s->A = cholmod_allocate_sparse((size_t)n, (size_t)n, upper, 1, 1, 1, CHOLMOD_REAL, &s->cm);
    s->B = cholmod_allocate_dense((size_t)n, 3, (size_t)n, CHOLMOD_REAL, &s->cm);
    if (!s->A || !s->B || s->cm.status < CHOLMOD_OK) {
        status = cholmod_failure(ctx, &s->cm, "allocating the system");
        goto done;
    }
    {
        int *Ap = s->A->p, *Ai = s->A->i, a = 0;
        for (int j = 0; j < n; j++) {
            Ap[j] = a;
            for (int t = s->K.colptr[j]; t < s->K.colptr[j + 1] && s->K.rowind[t] <= j; t++) Ai[a++] = s->K.rowind[t];
        }
        Ap[n] = a;
    }
    fill_system(s, pos);
    CD_TRY(cd_cholmod_factor(ctx, &s->cm, s->A, &s->F, &s->analyses, &s->factorizations, "the cage system",
                             &s->analyse_seconds, &s->factor_seconds));

    CD_TRY_ALLOC(ctx, s->handles, handle_count, "the handles");
    CD_TRY_ALLOC(ctx, s->u, (size_t)handle_count * 3, "the handle targets");
    memcpy(s->handles, handles, (size_t)handle_count * sizeof *handles);
    s->handle_count = handle_count;
    s->handle_pos = pos;
    *out = s;
    return CD_OK;
done:
    free(pos);
    free(lap_w);
    cd_solver_destroy(s);
    return status;
}

cd_status cd_solver_set_handles(cd_context *ctx, cd_solver *s, const int32_t *handles, int64_t handle_count_in)
{
    if (!s) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_solver_set_handles: solver is NULL");
    if (cd_check_max_count(ctx, "cd_solver_set_handles", "handle", handle_count_in) != CD_OK) return CD_ERR_ARGUMENT;
    const int32_t handle_count = handle_count_in < 0 ? -1 : (int32_t)handle_count_in;
    int *pos = NULL;
    cd_status st = check_handles(ctx, s, handles, handle_count, &pos);
    if (st != CD_OK) return st;
    int32_t *h = cd_malloc_array((size_t)handle_count, sizeof *h);
    double *u = cd_malloc_array((size_t)handle_count * 3, sizeof *u);
    if (!h || !u) {
        free(pos);
        free(h);
        free(u);
        return cd_fail(ctx, CD_ERR_MEMORY, "cage solver: out of memory for the handle set");
    }
    memcpy(h, handles, (size_t)handle_count * sizeof *h);
    /* The same set in another order keeps the factorisation. */
    int same = handle_count == s->handle_count;
    for (int32_t k = 0; same && k < handle_count; k++) same = s->handle_pos[handles[k]] >= 0;
    if (!same) {
        fill_system(s, pos);
        st = cd_cholmod_factor(ctx, &s->cm, s->A, &s->F, &s->analyses, &s->factorizations, "the cage system", NULL,
                               &s->factor_seconds);
        if (st != CD_OK) {
            fill_system(s, s->handle_pos); /* A back to the factor that is kept */
            free(pos);
            free(h);
            free(u);
            return st;
        }
    }
    free(s->handles);
    free(s->handle_pos);
    free(s->u);
    s->handles = h;
    s->handle_pos = pos;
    s->u = u;
    s->handle_count = handle_count;
    return CD_OK;
}

/* ------------------------------------------------------------------ */
/* Solve                                                                */

/* ARAP local step: rotations R_i from the current iterate. */
static void arap_local(cd_solver *s)
{
    int n = s->n;
    const double *P = s->rest, *Q = s->cur;
    for (int i = 0; i < n; i++) {
        double S[9] = {0};
        for (int k = s->adj.start[i]; k < s->adj.start[i + 1]; k++) {
            int j = s->adj.nbr[k];
            double w = s->edge_w[k];
            double e[3] = {P[i] - P[j], P[i + n] - P[j + n], P[i + 2 * n] - P[j + 2 * n]};
            double f[3] = {Q[i] - Q[j], Q[i + n] - Q[j + n], Q[i + 2 * n] - Q[j + 2 * n]};
            for (int r = 0; r < 3; r++) {
                double we = w * e[r];
                S[3 * r] += we * f[0];
                S[3 * r + 1] += we * f[1];
                S[3 * r + 2] += we * f[2];
            }
        }
        cd_rotation_fit(S, s->rot + 9 * (size_t)i);
    }
}

/* ARAP right-hand side b_i = sum_j w_ij / 2 (R_i + R_j) (p_i - p_j). */
static void arap_rhs(cd_solver *s)
{
    int n = s->n;
    const double *P = s->rest;
    for (int i = 0; i < n; i++) {
        const double *Ri = s->rot + 9 * (size_t)i;
        double b[3] = {0, 0, 0};
        for (int k = s->adj.start[i]; k < s->adj.start[i + 1]; k++) {
            int j = s->adj.nbr[k];
            const double *Rj = s->rot + 9 * (size_t)j;
            double h = 0.5 * s->edge_w[k];
            double e[3] = {P[i] - P[j], P[i + n] - P[j + n], P[i + 2 * n] - P[j + 2 * n]};
            for (int r = 0; r < 3; r++)
                b[r] += h * ((Ri[3 * r] + Rj[3 * r]) * e[0] + (Ri[3 * r + 1] + Rj[3 * r + 1]) * e[1] +
                             (Ri[3 * r + 2] + Rj[3 * r + 2]) * e[2]);
        }
        s->rhs[i] = b[0];
        s->rhs[i + n] = b[1];
        s->rhs[i + 2 * n] = b[2];
    }
}

cd_status cd_solver_solve(cd_context *ctx, cd_solver *s, const double *targets, size_t targets_len, double *out,
                          size_t out_capacity)
{
    if (!s) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_solver_solve: solver is NULL");
    if (!targets) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_solver_solve: targets is NULL");
    if (!out) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_solver_solve: out is NULL");
    int n = s->n;
    if (out_capacity < (size_t)n * 3)
        return cd_fail(ctx, CD_ERR_ARGUMENT,
                       "cd_solver_solve: out_capacity %zu is too small: %d cage vertices need %zu "
                       "values",
                       out_capacity, n, (size_t)n * 3);
    if (targets_len < (size_t)s->handle_count * 3)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_solver_solve: the targets have %zu values, %d handles need %zu",
                       targets_len, s->handle_count, (size_t)s->handle_count * 3);
    for (int k = 0; k < s->handle_count; k++)
        for (int c = 0; c < 3; c++)
            if (!isfinite(targets[3 * k + c]))
                return cd_fail(ctx, CD_ERR_INPUT,
                               "cd_solver_solve: target of handle %d (vertex %d) is not finite: "
                               "(%g, %g, %g)",
                               k, (int)s->handles[k], targets[3 * k], targets[3 * k + 1], targets[3 * k + 2]);
    memcpy(s->u, targets, (size_t)s->handle_count * 3 * sizeof *s->u);
    s->last_iterations = 0;
    double *x = s->cur;
    build_rhs(s, s->b0);
    cd_status st = solve_system(ctx, s, x);
    if (st == CD_OK && s->opt.method == CD_METHOD_ARAP) {
        int it = 0;
        const double *X = s->X->x;
        for (it = 0; it < s->opt.arap_iterations;) {
            arap_local(s);
            arap_rhs(s);
            build_rhs(s, s->rhs);
            double *prev = s->cur;
            cholmod_common *cm = &s->cm;
            cm->status = CHOLMOD_OK;
            if (!cholmod_solve2(CHOLMOD_A, s->F, s->B, NULL, &s->X, NULL, &s->Y, &s->E, cm) ||
                cm->status < CHOLMOD_OK || !s->X) {
                st = cholmod_failure(ctx, cm, "cholmod_solve2");
                break;
            }
            X = s->X->x;
            double change = 0.0;
            int finite = 1;
            for (int c = 0; c < 3; c++)
                for (int i = 0; i < n; i++) {
                    double v = X[i + (size_t)c * n];
                    if (!isfinite(v)) finite = 0;
                    if (s->opt.exact && s->handle_pos[i] >= 0) v = s->u[3 * s->handle_pos[i] + c];
                    double d = fabs(v - prev[i + (size_t)c * n]);
                    if (d > change) change = d;
                    prev[i + (size_t)c * n] = v;
                }
            it++;
            if (!finite) {
                st = cd_fail(ctx, CD_ERR_SOLVER, "cage solver: ARAP iteration %d gave a non-finite cage", it);
                break;
            }
            if (change / s->diagonal < s->opt.arap_tolerance) break;
        }
        s->last_iterations = it;
    }
    if (st == CD_OK)
        for (int i = 0; i < n; i++)
            for (int c = 0; c < 3; c++) out[3 * i + c] = x[i + (size_t)c * n];
    return st;
}

int64_t cd_solver_handle_count(const cd_solver *s) { return s ? s->handle_count : 0; }
int cd_solver_factorization_count(const cd_solver *s) { return s ? s->factorizations : 0; }
int cd_solver_analysis_count(const cd_solver *s) { return s ? s->analyses : 0; }
int cd_solver_last_iterations(const cd_solver *s) { return s ? s->last_iterations : 0; }

void cd_solver_get_stats(const cd_solver *s, cd_solver_stats *st)
{
    memset(st, 0, sizeof *st);
    if (!s) return;
    st->n = s->n;
    st->matrix_nnz = s->A ? (long)((int *)s->A->p)[s->n] : 0;
    if (s->F) {
        st->supernodal = s->F->is_super;
        if (s->F->is_super) {
            /* entries of the supernodal factor (dense blocks) */
            st->factor_nnz = (long)s->F->xsize;
        } else {
            long nz = 0;
            for (size_t j = 0; j < s->F->n; j++) nz += ((int *)s->F->nz)[j];
            st->factor_nnz = nz;
        }
    }
    st->analyse_seconds = s->analyse_seconds;
    st->factor_seconds = s->factor_seconds;
    st->laplacian_fallback_rows = s->fallback_rows;
}
