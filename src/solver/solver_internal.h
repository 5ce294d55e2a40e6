/* Internal interface of the cage solver (cage_solver.c, cage_laplacian.c).
 *
 * Conventions: indices are CHOLMOD "int" (the cage uses int32_t, the same
 * type on every platform the library builds on); n x 3 blocks of
 * coordinates inside the solver are column-major (x[0..n), y[n..2n),
 * z[2n..3n)), the layout of a cholmod_dense with leading dimension n. */
#ifndef CD_CAGE_SOLVER_INTERNAL_H
#define CD_CAGE_SOLVER_INTERNAL_H

#include "internal.h"
#include <cholmod.h>

/* 1-ring adjacency: the unique neighbours of vertex i, sorted ascending, are
 * nbr[start[i] .. start[i+1]).  Every undirected edge appears twice. */
typedef struct cd_adjacency {
    int n;
    int *start; /* n + 1 */
    int *nbr;   /* start[n] */
} cd_adjacency;

/* Symmetric n x n matrix in compressed columns with BOTH triangles stored,
 * row indices sorted within each column, the diagonal always present
 * (possibly an explicit zero).  The pattern is structural: entries are
 * never dropped because their value is zero. */
typedef struct cd_symmetric {
    int n;
    int *colptr; /* n + 1 */
    int *rowind; /* colptr[n] */
    double *val; /* colptr[n] */
} cd_symmetric;

/* Builds the adjacency from the triangles (indices must be in [0, n)). */
cd_status cd_adjacency_build(cd_context *ctx, int n, const int32_t *triangles, int triangle_count, cd_adjacency *out);
void cd_adjacency_free(cd_adjacency *adj);
/* Position of neighbour j in the list of i, or -1. */
int cd_adjacency_find(const cd_adjacency *adj, int i, int j);

/* Connected components of the adjacency: component[i] in [0, count). */
cd_status cd_components(cd_context *ctx, const cd_adjacency *adj, int *component, int *count);

/* Cotangent of the angle at c in triangle (a, b, c) (points xyz), guarded:
 * |cross| is floored at CD_COT_FLOOR * (|a-c|^2 + |b-c|^2) so the result
 * lies in [-1/(2 CD_COT_FLOOR), 1/(2 CD_COT_FLOOR)]; 0 when a, b and c
 * coincide or anything is not finite. */
#define CD_COT_FLOOR 1e-4
double cd_guarded_cot(const double *a, const double *b, const double *c);

/* Per directed edge (parallel to adj->nbr) the half cotangent sum
 * (cot alpha + cot beta) / 2 over the triangles of that edge.  vertices are
 * interleaved xyz. */
cd_status cd_cotan_sums(cd_context *ctx, const cd_adjacency *adj, const double *vertices, const int32_t *triangles,
                        int triangle_count, double *edge_cot);

/* Row weights of the normalised Laplacian delta_i = p_i - sum_j w_ij p_j
 * (sum_j w_ij = 1), parallel to adj->nbr.  Uniform: 1/|N(i)|.  Cotan: the
 * half cotangent sums divided by their row sum; a row whose sum is not
 * finite or not above CD_COT_ROW_MIN times the sum of the absolute values
 * falls back to uniform weights.  *fallback_rows (may be NULL) counts them. */
#define CD_COT_ROW_MIN 1e-3
cd_status cd_laplacian_weights(cd_context *ctx, const cd_adjacency *adj, const double *vertices,
                               const int32_t *triangles, int triangle_count, cd_laplacian kind, double *weights,
                               int *fallback_rows);

/* Symmetric edge weights for ARAP, parallel to adj->nbr: 1 (uniform) or the
 * half cotangent sums clamped below at CD_ARAP_MIN_WEIGHT (a non-finite
 * sum falls back to the uniform weight 1). */
#define CD_ARAP_MIN_WEIGHT 1e-3
cd_status cd_arap_weights(cd_context *ctx, const cd_adjacency *adj, const double *vertices, const int32_t *triangles,
                          int triangle_count, cd_laplacian kind, double *weights);

/* K = L^T L for the normalised Laplacian L = I - W (W from
 * cd_laplacian_weights).  Pattern: the 2-ring of every vertex. */
cd_status cd_normal_matrix(cd_context *ctx, const cd_adjacency *adj, const double *weights, cd_symmetric *out);
/* K = weighted graph Laplacian: K_ii = sum_j w_ij, K_ij = -w_ij (1-ring). */
cd_status cd_graph_laplacian(cd_context *ctx, const cd_adjacency *adj, const double *weights, cd_symmetric *out);
void cd_symmetric_free(cd_symmetric *m);
/* y = K x for one column-major n x 3 block. */
void cd_symmetric_mul3(const cd_symmetric *m, const double *x, double *y);

/* Rotation R (row-major 3x3, det +1) maximising tr(R S), i.e. the R of the
 * ARAP local step with S = sum_j w_ij e_ij e'_ij^T (row-major): from the
 * SVD S = U Sigma V^T, R = V U^T with the column of V of the smallest
 * singular value negated if det(V U^T) < 0.  Robust for rank-deficient S
 * (a planar 1-ring); S = 0 or a non-finite S gives the identity. */
void cd_rotation_fit(const double S[9], double R[9]);

/* Numeric factorisation of A (stype 1) into *factor.  When *factor is NULL
 * it is analysed first (*analyses is incremented); otherwise a copy of it
 * is refactorised and replaces it only on success.  On any failure *factor
 * is unchanged and the message names `what`, the CHOLMOD status number and
 * its meaning (CD_ERR_SOLVER, CD_ERR_MEMORY for CHOLMOD running out of
 * memory).  *seconds_analyse / *seconds_factor (may be NULL) get the times. */
cd_status cd_cholmod_factor(cd_context *ctx, cholmod_common *cm, cholmod_sparse *A, cholmod_factor **factor,
                            int *analyses, int *factorizations, const char *what, double *seconds_analyse,
                            double *seconds_factor);
/* "CHOLMOD_NOT_POSDEF: matrix not positive definite" etc. */
const char *cd_cholmod_status_text(int status);
/* Starts a cholmod_common that never prints and has no error handler. */
int cd_cholmod_start(cholmod_common *cm);

/* Figures for benchmarks and tests. */
typedef struct cd_solver_stats {
    int n;                       /* unknowns (cage vertices) */
    long matrix_nnz;             /* entries of the upper triangle factorised */
    long factor_nnz;             /* entries of the Cholesky factor */
    int supernodal;              /* 1 if CHOLMOD chose a supernodal factor */
    double analyse_seconds;      /* last cholmod_analyze */
    double factor_seconds;       /* last cholmod_factorize */
    int laplacian_fallback_rows; /* cotan rows that fell back to uniform */
} cd_solver_stats;
void cd_solver_get_stats(const cd_solver *solver, cd_solver_stats *stats);

#endif
