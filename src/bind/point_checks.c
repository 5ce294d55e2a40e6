/* Checks of the points to bind: finite coordinates, and none too far from
 * the cage for its weights.
 *
 * Mean value weights grow linearly with the distance: a point D cage
 * diagonals away has weights of about D in size that cancel to a sum of 1.
 * Beyond a distance set by the binding's precision the stored weights no
 * longer add up to 1, and beyond about 1e150 diagonals the double formula
 * overflows: NaN weights had been written without a word, then refused by
 * every evaluation.  Sums of the stored weights measured on an icosphere
 * cage (80 triangles): in float 1.0006 at 1e5 diagonals, 1.01 at 1e6, -0.22
 * at 1e8; in double 1 to 1e-11 at 1e11, 0.99998 at 1e12.  So a bind refuses
 * points beyond 1e5 diagonals (single) or 1e11 (double), naming the first. */
#include "bind/binding.h"
#include <inttypes.h>
#include <math.h>

double cd_far_limit(cd_precision precision)
{
    return precision == CD_PRECISION_DOUBLE ? CD_FAR_POINT_LIMIT_DOUBLE : CD_FAR_POINT_LIMIT_SINGLE;
}

cd_status cd_check_far_points(cd_context *ctx, const cd_cage *cage, cd_precision precision, const double *pd,
                              const float *pf, int64_t n, double max_abs)
{
    double lo[3], hi[3], centre[3], centre_abs = 0;
    const double diag = cd_bbox(cage->vertices, cage->vertex_count, lo, hi), limit = cd_far_limit(precision) * diag;
    for (int j = 0; j < 3; j++) {
        centre[j] = 0.5 * (lo[j] + hi[j]);
        centre_abs = fmax(centre_abs, fabs(centre[j]));
    }
    /* no coordinate of any point can be farther from the centre's (the usual case: no second pass) */
    if (max_abs >= 0 && max_abs + centre_abs <= limit) return CD_OK;
    for (int64_t i = 0; i < n; i++) {
        double x[3], far = 0;
        for (int j = 0; j < 3; j++) {
            x[j] = pd ? pd[3 * i + j] : (double)pf[3 * i + j];
            far = fmax(far, fabs(x[j] - centre[j]));
        }
        if (far > limit) {
            const double d[3] = {(x[0] - centre[0]) / far, (x[1] - centre[1]) / far, (x[2] - centre[2]) / far};
            const double single = precision != CD_PRECISION_DOUBLE;
            return cd_fail(ctx, CD_ERR_INPUT,
                           "point %" PRId64 " (%.6g, %.6g, %.6g) is %.3g cage diagonals from the cage's centre, "
                           "beyond the %.0e where its weights (which grow with the distance) still add up to 1 in %s "
                           "precision; %s",
                           i, x[0], x[1], x[2], far / diag * sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]),
                           cd_far_limit(precision), single ? "single" : "double",
                           single ? "bind in double precision (up to 1e+11 diagonals) or leave the point out"
                                  : "leave the point out");
        }
    }
    return CD_OK;
}

cd_status cd_check_points(cd_context *ctx, const cd_cage *cage, const double *points, int64_t n)
{
    double max_abs = 0;
    for (int64_t i = 0; i < 3 * n; i++) {
        if (!isfinite(points[i]))
            return cd_fail(ctx, CD_ERR_INPUT, "point %" PRId64 " has a non-finite coordinate (%g)", i / 3, points[i]);
        max_abs = fmax(max_abs, fabs(points[i]));
    }
    return cd_check_far_points(ctx, cage, ctx->options.precision, points, NULL, n, max_abs);
}
