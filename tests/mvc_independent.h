/* An independent, quadruple-precision evaluation of 3D mean value
 * coordinates for a closed triangle mesh, written from the pseudo-code of
 * Ju, Schaefer & Warren 2005, "Mean Value Coordinates for Closed Triangular
 * Meshes" (Figure 5), for checking the library.  Shares no code and no
 * formula with src/ (the library uses the mean-vector form).
 *
 * Everything is evaluated in __float128 (about 34 digits); the snapping
 * tolerances are tiny (1e-28 relative to the cage's bounding-box diagonal),
 * so for double inputs the result is correct to ~1e-16 also at 1e-9 (and
 * much closer) from vertices, edges and faces. */
#ifndef MVC_INDEPENDENT_H
#define MVC_INDEPENDENT_H
#include <stdint.h>

/* What mvcq_weights found. */
enum {
    MVCQ_ERROR = -1,    /* bad input (total weight zero or not finite) */
    MVCQ_REGULAR = 0,   /* the general formula */
    MVCQ_ON_VERTEX = 1, /* x is a cage vertex: that vertex's weight is 1 */
    MVCQ_ON_EDGE = 2,   /* x is on a cage edge: linear interpolation of its ends */
    MVCQ_ON_FACE = 3    /* x is on a triangle: barycentric weights (paper's pi - h < eps rule) */
};

/* Options. */
enum {
    MVCQ_NO_EDGE_RULE = 1 /* skip the explicit on-edge test (then the on-face rule must cover it) */
};

/* Normalised mean value coordinates of x with respect to the cage
 * (vertex_count x 3 doubles, triangle_count x 3 indices, any consistent
 * orientation) into w[vertex_count] (rounded from quad).  If residual is not
 * NULL it receives |sum_i w_i p_i - x| / diagonal evaluated in quad before
 * rounding (linear precision of this evaluation itself).  If face is not
 * NULL it receives the triangle (ON_FACE) or -1.  If cond is not NULL it
 * receives the cancellation in the normalisation, sum over triangles and
 * corners of |w_ti| / |sum of w_ti| (1 for a regular interior point of a
 * convex cage, large far outside; 1 when the point is on the cage): the
 * factor by which rounding errors of the contributions grow in the
 * normalised weights.  Returns an MVCQ_ kind. */
int mvcq_weights(const double *vertices, int32_t vertex_count, const int32_t *triangles, int32_t triangle_count,
                 const double x[3], int options, double *w, double *residual, int32_t *face, double *cond);

#endif
