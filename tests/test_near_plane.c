/* The pairs near a triangle's plane in double-double (src/mvc/near_plane.c):
 * its arithmetic and its arctangent table against __float128, the pairs it
 * takes against formula.h in quad (as cd_mvc_pair had computed every such
 * pair) to 1e-17 of the weights' scale, the pairs it must leave to quad,
 * and cd_mvc_pair's results near a plane against the quad formula. */
#include "test.h"
#include "geometry.h"
#include "mvc/mvc.h"
#include "mvc/near_plane.h"
#include "mvc/dd_atan_table.h"
#include <math.h>
#include <quadmath.h>
#include <string.h>

#define MVC_REAL __float128
#define MVC_SQRT sqrtq
#define MVC_ATAN2 atan2q
#define MVC_NAME formula_quad
#include "mvc/formula.h"

static __float128 q_of(cd_dd a) { return (__float128)a.hi + (__float128)a.lo; }

static double rel(cd_dd got, __float128 want)
{
    return want == 0 ? fabs(got.hi) : (double)fabsq((q_of(got) - want) / want);
}

/* A double-double from a random double and a random rest below its ulp,
 * not far below (so that the value, 106 bits, is exact in __float128). */
static cd_dd random_dd(unsigned *seed, double lo, double hi)
{
    const double h = geom_random(seed, lo, hi), rest = geom_random(seed, 0.5, 1) * 1e-17 * h;
    return dd_two_sum(h, geom_random(seed, -1, 1) < 0 ? -rest : rest);
}

static void test_arithmetic(void)
{
    unsigned seed = 5;
    double worst[6] = {0};
    for (int i = 0; i < 20000; i++) {
        const cd_dd a = random_dd(&seed, -4, 4), b = random_dd(&seed, -4, 4), p = random_dd(&seed, 1e-3, 9);
        const __float128 qa = q_of(a), qb = q_of(b), qp = q_of(p);
        worst[0] = fmax(worst[0], rel(dd_add(a, b), qa + qb));
        worst[1] = fmax(worst[1], rel(dd_mul(a, b), qa * qb));
        worst[2] = fmax(worst[2], rel(dd_div(a, p), qa / qp));
        worst[3] = fmax(worst[3], rel(dd_sqrt(p), sqrtq(qp)));
        /* a sum that cancels to 1e-12 of its terms keeps its relative precision */
        const cd_dd near_a = dd_add(dd_neg(a), dd_from(a.hi * 1e-12));
        worst[4] = fmax(worst[4], rel(dd_add(a, near_a), qa + q_of(near_a)));
        worst[5] = fmax(worst[5], rel(dd_two_prod(a.hi, b.hi), (__float128)a.hi * (__float128)b.hi));
    }
    fprintf(stderr, "    double-double relative errors: add %.2g mul %.2g div %.2g sqrt %.2g cancelling add %.2g\n",
            worst[0], worst[1], worst[2], worst[3], worst[4]);
    for (int k = 0; k < 5; k++) CHECK(worst[k] <= 1e-31);
    CHECK(worst[5] == 0); /* Dekker's product is exact */
}

/* The generated table against libquadmath's atanq. */
static void test_atan_table(void)
{
    double worst = 0;
    for (int j = 1; j <= CD_DD_ATAN_STEPS; j++)
        worst = fmax(worst, rel(CD_DD_ATAN_TABLE[j], atanq((__float128)j / CD_DD_ATAN_STEPS)));
    CHECK(CD_DD_ATAN_TABLE[0].hi == 0 && CD_DD_ATAN_TABLE[0].lo == 0);
    for (int k = 0; k < CD_DD_ATAN_TERMS; k++)
        worst = fmax(worst, rel(CD_DD_ATAN_SERIES[k], (k % 2 ? -1 : 1) / (__float128)(2 * k + 1)));
    worst = fmax(worst, rel(CD_DD_PI, M_PIq));
    worst = fmax(worst, rel(CD_DD_PI_2, M_PI_2q));
    fprintf(stderr, "    arctangent table: worst relative error to atanq %.2g\n", worst);
    CHECK(worst <= 1e-32);
}

/* The arctangent against atan2q in every octant, at t = 1 (the table's
 * last step), d = 0 and s << |d|. */
static void test_angle(void)
{
    unsigned seed = 29;
    double worst = 0;
    for (int i = 0; i < 40000; i++) {
        cd_dd s = random_dd(&seed, 0, 1), d = random_dd(&seed, -1, 1);
        if (i % 8 == 1) s = d.hi < 0 ? dd_neg(d) : d;           /* t = 1 */
        if (i % 8 == 2) d = dd_from(0);                         /* pi / 2 */
        if (i % 8 == 3) s = dd_mul_d(s, 1e-12);                 /* near 0 or pi */
        if (i % 8 == 4) d = dd_mul_d(d, 1e-12);                 /* near pi / 2 */
        if (i % 8 == 5) s = dd_mul(d, dd_from(1.0 / 128 * 37)); /* on a table step */
        if (s.hi < 0) s = dd_neg(s);
        if (s.hi == 0 && d.hi == 0) continue;
        worst = fmax(worst, rel(cd_dd_angle(s, d), atan2q(q_of(s), q_of(d))));
    }
    fprintf(stderr, "    double-double atan2: worst relative error to atan2q %.2g\n", worst);
    CHECK(worst <= 1e-31);
}

/* cd_mvc_pair's quad path, as it was for every pair near a plane: formula.h
 * in __float128 with the normal and edges from the corners; the elevation
 * |det| / (|N| dmin) into *elevation (all in quad: no overflow). */
static void quad_pair(const cd_tri_geom *tg, const double x[3], __float128 w[3], double *elevation)
{
    __float128 p[3][3], e[3][3], n[3], xq[3], d2 = 1e300 * (__float128)1e300;
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) p[k][j] = tg->p[k][j];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) e[k][j] = p[(k + 1) % 3][j] - p[k][j];
    n[0] = e[0][1] * (p[2][2] - p[0][2]) - e[0][2] * (p[2][1] - p[0][1]);
    n[1] = e[0][2] * (p[2][0] - p[0][0]) - e[0][0] * (p[2][2] - p[0][2]);
    n[2] = e[0][0] * (p[2][1] - p[0][1]) - e[0][1] * (p[2][0] - p[0][0]);
    for (int j = 0; j < 3; j++) xq[j] = x[j];
    for (int k = 0; k < 3; k++) {
        const __float128 s = (p[k][0] - xq[0]) * (p[k][0] - xq[0]) + (p[k][1] - xq[1]) * (p[k][1] - xq[1]) +
                             (p[k][2] - xq[2]) * (p[k][2] - xq[2]);
        d2 = s < d2 ? s : d2;
    }
    const __float128 det = (p[0][0] - xq[0]) * n[0] + (p[0][1] - xq[1]) * n[1] + (p[0][2] - xq[2]) * n[2];
    *elevation = (double)(fabsq(det) / sqrtq(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) / sqrtq(d2));
    formula_quad(p, e, n, xq, w);
}

static double nearest_corner(const cd_tri_geom *tg, const double x[3])
{
    double d2 = INFINITY;
    for (int k = 0; k < 3; k++) {
        double s = 0;
        for (int j = 0; j < 3; j++) s += (tg->p[k][j] - x[j]) * (tg->p[k][j] - x[j]);
        d2 = fmin(d2, s);
    }
    return sqrt(d2);
}

/* A random triangle (every fourth a sliver 1e-3 wide) and a point beside
 * its plane or over it at elevation 10^-18 .. 10^-4 of its distance, not
 * far (within CD_QUAD_FAR2), then both scaled by 1e6, 1e-6, 1, 2^400 or
 * 2^-250 (whose squares and products of three lengths leave the double
 * range: the pair scales itself). */
static int near_plane_case(unsigned *seed, int i, cd_cage_geometry *g, double x[3])
{
    double v[9];
    for (int k = 0; k < 9; k++) v[k] = geom_random(seed, -1, 1);
    if (i % 4 == 0)
        for (int j = 0; j < 3; j++) v[6 + j] = 0.5 * (v[j] + v[3 + j]) + geom_random(seed, -5e-4, 5e-4);
    const int32_t t[3] = {0, 1, 2};
    if (cd_geometry_build(NULL, v, 3, t, 1, g) != CD_OK) return 0;
    const cd_tri_geom *tg = &g->tris[0];
    const double u = geom_random(seed, -3.5, 4.5), s = geom_random(seed, -3.5, 4.5);
    for (int j = 0; j < 3; j++) x[j] = tg->p[0][j] + u * tg->edge[0][j] - s * tg->edge[2][j];
    const double up = pow(10, geom_random(seed, -18, -4)) * nearest_corner(tg, x);
    for (int j = 0; j < 3; j++) x[j] += up * tg->normal[j] / tg->normal_length;
    const double dmin = nearest_corner(tg, x);
    if (!(dmin > 0 && dmin * dmin <= CD_QUAD_FAR2 * tg->max_edge2)) return 0;
    const double size = i % 5 == 0 ? 1e6 : i % 5 == 1 ? 1e-6 : i % 5 == 2 ? 1 : i % 5 == 3 ? 0x1p400 : 0x1p-250;
    for (int k = 0; k < 9; k++) v[k] *= size;
    for (int j = 0; j < 3; j++) x[j] *= size;
    cd_geometry_free(g);
    return cd_geometry_build(NULL, v, 3, t, 1, g) == CD_OK;
}

/* The pair's weight scale: 1 / the nearest corner's distance, or the
 * weights where they are larger (over the face). */
static double weight_scale(const cd_tri_geom *tg, const double x[3], const __float128 wq[3])
{
    __float128 d2 = 1e300 * (__float128)1e300;
    for (int k = 0; k < 3; k++) {
        __float128 s = 0;
        for (int j = 0; j < 3; j++) s += ((__float128)tg->p[k][j] - x[j]) * ((__float128)tg->p[k][j] - x[j]);
        d2 = s < d2 ? s : d2;
    }
    double scale = (double)(1 / sqrtq(d2));
    for (int k = 0; k < 3; k++) scale = fmax(scale, fabs((double)wq[k]));
    return scale;
}

static void test_pairs_against_quad(void)
{
    unsigned seed = 17;
    int taken = 0, declined = 0, moderate = 0, moderate_taken = 0;
    double worst = 0;
    for (int i = 0; i < 60000; i++) {
        cd_cage_geometry g;
        double x[3], w[3];
        if (!near_plane_case(&seed, i, &g, x)) {
            cd_geometry_free(&g);
            continue;
        }
        const cd_tri_geom *tg = &g.tris[0];
        __float128 wq[3];
        double elevation;
        quad_pair(tg, x, wq, &elevation);
        const int is_moderate = elevation >= 1e-9 && i % 4 != 0; /* what real cages send here */
        moderate += is_moderate;
        if (cd_mvc_pair_near_plane(tg, x, w)) {
            taken++;
            moderate_taken += is_moderate;
            CHECK(elevation >= 1e-10 * 0.99);
            const double scale = weight_scale(tg, x, wq);
            double e = 0;
            for (int k = 0; k < 3; k++) e = fmax(e, fabs(w[k] - (double)wq[k]) / scale);
            if (!(e <= 1e-17) && worst <= 1e-17)
                fprintf(stderr, "    pair %d (elevation %.3g): weights %.17g %.17g %.17g, quad %.17g %.17g %.17g\n", i,
                        elevation, w[0], w[1], w[2], (double)wq[0], (double)wq[1], (double)wq[2]);
            worst = fmax(worst, e);
        } else {
            declined++;
        }
        cd_geometry_free(&g);
    }
    fprintf(stderr,
            "    %d pairs taken (%d of %d at elevation >= 1e-9 on a plain triangle), %d left to quad: worst error "
            "%.2g of the weights' scale\n",
            taken, moderate_taken, moderate, declined, worst);
    CHECK(worst <= 1e-17);
    CHECK(taken > 10000 && declined > 10000);
    CHECK(moderate_taken >= 0.98 * moderate); /* not a path that declines everything */
}

/* What it must leave to quad: in the plane to 1e-12, a sliver's plane, an
 * edge's line, at any size; points that are not finite. */
static void test_declines(void)
{
    const double v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0}, sliver[9] = {0, 0, 0, 1, 0, 0, 0.5, 1e-9, 0};
    const int32_t t[3] = {0, 1, 2};
    cd_cage_geometry g, s;
    CHECK(cd_geometry_build(NULL, v, 3, t, 1, &g) == CD_OK);
    CHECK(cd_geometry_build(NULL, sliver, 3, t, 1, &s) == CD_OK);
    double w[3];
    const double beside[3] = {2, 2, 1e-6}, flat[3] = {2, 2, 1e-12}, on_line[3] = {3, 0, 1e-9};
    const double over_sliver[3] = {0.5, 0.25, 1e-5};
    CHECK(cd_mvc_pair_near_plane(g.tris, beside, w));
    CHECK(!cd_mvc_pair_near_plane(g.tris, flat, w));
    CHECK(!cd_mvc_pair_near_plane(g.tris, on_line, w));
    CHECK(!cd_mvc_pair_near_plane(s.tris, over_sliver, w));
    /* the same at 2^400 (products of lengths overflow in double), and non-finite points */
    const double L = 0x1p400, huge[9] = {0, 0, 0, L, 0, 0, 0, L, 0};
    const double beside_huge[3] = {2 * L, 2 * L, 1e-6 * L}, flat_huge[3] = {2 * L, 2 * L, 1e-30 * L};
    const double on_line_huge[3] = {3 * L, 0, 1e-9 * L}, not_finite[3] = {2, 2, NAN};
    cd_cage_geometry b;
    CHECK(cd_geometry_build(NULL, huge, 3, t, 1, &b) == CD_OK);
    CHECK(cd_mvc_pair_near_plane(b.tris, beside_huge, w));
    double w_unit[3];
    CHECK(cd_mvc_pair_near_plane(g.tris, beside, w_unit));
    for (int k = 0; k < 3; k++) CHECK(w[k] == w_unit[k] / L); /* weights scale as 1 / length, exactly */
    CHECK(!cd_mvc_pair_near_plane(b.tris, flat_huge, w));
    CHECK(!cd_mvc_pair_near_plane(b.tris, on_line_huge, w));
    CHECK(!cd_mvc_pair_near_plane(g.tris, not_finite, w));
    cd_geometry_free(&g);
    cd_geometry_free(&s);
    cd_geometry_free(&b);
}

/* cd_mvc_pair near a plane, whichever arithmetic it takes: the quad
 * formula's weights to 1e-17 of the scale, down to the elevation where it
 * drops the contribution (quad's 1e-17). */
static void test_cd_mvc_pair(void)
{
    unsigned seed = 23;
    double worst = 0;
    int pairs = 0;
    for (int i = 0; i < 20000; i++) {
        cd_cage_geometry g;
        double x[3], w[3];
        if (near_plane_case(&seed, i, &g, x)) {
            const cd_tri_geom *tg = &g.tris[0];
            __float128 wq[3];
            double elevation;
            quad_pair(tg, x, wq, &elevation);
            const double height = elevation * nearest_corner(tg, x);
            /* sizes whose squares stay in the double range (cd_mvc_pair's own tests are in double) */
            if (i % 5 < 3 && elevation > 2e-17 && height > g.snap && elevation < CD_QUAD_ELEVATION) {
                CHECK(cd_mvc_pair(&g, 0, x, w) == CD_PAIR_REGULAR);
                const double scale = weight_scale(tg, x, wq);
                double e = 0;
                for (int k = 0; k < 3; k++) e = fmax(e, fabs(w[k] - (double)wq[k]) / scale);
                worst = fmax(worst, e);
                pairs++;
            }
        }
        cd_geometry_free(&g);
    }
    fprintf(stderr, "    cd_mvc_pair near a plane: %d pairs, worst error %.2g of the weights' scale\n", pairs, worst);
    CHECK(pairs > 5000);
    CHECK(worst <= 1e-17);
}

void register_near_plane_tests(void)
{
    test_register("near_plane/double_double_arithmetic", test_arithmetic);
    test_register("near_plane/atan_table", test_atan_table);
    test_register("near_plane/angle_against_atan2q", test_angle);
    test_register("near_plane/pairs_against_quad", test_pairs_against_quad);
    test_register("near_plane/declines", test_declines);
    test_register("near_plane/cd_mvc_pair", test_cd_mvc_pair);
}
