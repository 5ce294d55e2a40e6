/* The pairs near a triangle's plane in double-double (src/mvc/near_plane.c):
 * its arithmetic and its arctangent table against __float128, the pairs it
 * takes against formula.h in quad (as cd_mvc_pair had computed every such
 * pair) to 1e-17 of the weights' scale, the pairs it must leave to quad,
 * and cd_mvc_pair's results near a plane against the quad formula. */
#include "test.h"
#include "geometry.h"
#include "mvc/mvc.h"
#include "mvc/double_double.h"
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

/* cd_mvc_pair's quad path, as it was for every pair near a plane: formula.h
 * in __float128 with the normal and edges from the corners; the elevation
 * |det| / (|N| dmin) into *elevation. */
static void quad_pair(const cd_tri_geom *tg, const double x[3], double dmin, __float128 w[3], double *elevation)
{
    __float128 p[3][3], e[3][3], n[3], xq[3];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) p[k][j] = tg->p[k][j];
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) e[k][j] = p[(k + 1) % 3][j] - p[k][j];
    n[0] = e[0][1] * (p[2][2] - p[0][2]) - e[0][2] * (p[2][1] - p[0][1]);
    n[1] = e[0][2] * (p[2][0] - p[0][0]) - e[0][0] * (p[2][2] - p[0][2]);
    n[2] = e[0][0] * (p[2][1] - p[0][1]) - e[0][1] * (p[2][0] - p[0][0]);
    for (int j = 0; j < 3; j++) xq[j] = x[j];
    const __float128 det = (p[0][0] - xq[0]) * n[0] + (p[0][1] - xq[1]) * n[1] + (p[0][2] - xq[2]) * n[2];
    *elevation = (double)(fabsq(det) / sqrtq(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) / dmin);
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

/* A random triangle (every fourth a sliver 1e-3 wide) at a random scale
 * (1e-6, 1, 1e6) and a point beside its plane or over it at elevation
 * 10^-18 .. 10^-4 of its distance, not far (within CD_QUAD_FAR2). */
static int near_plane_case(unsigned *seed, int i, cd_cage_geometry *g, double x[3])
{
    double v[9];
    for (int k = 0; k < 9; k++) v[k] = geom_random(seed, -1, 1);
    if (i % 4 == 0)
        for (int j = 0; j < 3; j++) v[6 + j] = 0.5 * (v[j] + v[3 + j]) + geom_random(seed, -5e-4, 5e-4);
    const double size = i % 3 == 0 ? 1e6 : i % 3 == 1 ? 1e-6 : 1;
    for (int k = 0; k < 9; k++) v[k] *= size;
    const int32_t t[3] = {0, 1, 2};
    if (cd_geometry_build(NULL, v, 3, t, 1, g) != CD_OK) return 0;
    const cd_tri_geom *tg = &g->tris[0];
    const double u = geom_random(seed, -3.5, 4.5), s = geom_random(seed, -3.5, 4.5);
    for (int j = 0; j < 3; j++) x[j] = tg->p[0][j] + u * tg->edge[0][j] - s * tg->edge[2][j];
    const double up = pow(10, geom_random(seed, -18, -4)) * nearest_corner(tg, x);
    for (int j = 0; j < 3; j++) x[j] += up * tg->normal[j] / tg->normal_length;
    const double dmin = nearest_corner(tg, x);
    return dmin > 0 && dmin * dmin <= CD_QUAD_FAR2 * tg->max_edge2;
}

static void test_pairs_against_quad(void)
{
    unsigned seed = 17;
    int taken = 0, declined = 0, moderate = 0, moderate_taken = 0;
    double worst = 0, worst_declined_elevation = 0;
    for (int i = 0; i < 60000; i++) {
        cd_cage_geometry g;
        double x[3], w[3];
        if (!near_plane_case(&seed, i, &g, x)) {
            cd_geometry_free(&g);
            continue;
        }
        const cd_tri_geom *tg = &g.tris[0];
        const double dmin = nearest_corner(tg, x);
        __float128 wq[3];
        double elevation;
        quad_pair(tg, x, dmin, wq, &elevation);
        const int is_moderate = elevation >= 1e-9 && i % 4 != 0; /* what real cages send here */
        moderate += is_moderate;
        if (cd_mvc_pair_near_plane(tg, x, dmin, w)) {
            taken++;
            moderate_taken += is_moderate;
            CHECK(elevation >= 1e-10 * 0.99);
            /* the pair's weight scale: 1 / dmin, or the weights where they are larger (over the face) */
            double scale = 1 / dmin, e = 0;
            for (int k = 0; k < 3; k++) scale = fmax(scale, fabs((double)wq[k]));
            for (int k = 0; k < 3; k++) e = fmax(e, fabs(w[k] - (double)wq[k]) / scale);
            if (!(e <= 1e-17) && worst <= 1e-17)
                fprintf(stderr, "    pair %d (elevation %.3g): weights %.17g %.17g %.17g, quad %.17g %.17g %.17g\n", i,
                        elevation, w[0], w[1], w[2], (double)wq[0], (double)wq[1], (double)wq[2]);
            worst = fmax(worst, e);
        } else {
            declined++;
            if (elevation >= 1e-9 && i % 4 != 0) worst_declined_elevation = fmax(worst_declined_elevation, elevation);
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
 * edge's line, lengths whose squares overflow. */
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
    CHECK(cd_mvc_pair_near_plane(g.tris, beside, nearest_corner(g.tris, beside), w));
    CHECK(!cd_mvc_pair_near_plane(g.tris, flat, nearest_corner(g.tris, flat), w));
    CHECK(!cd_mvc_pair_near_plane(g.tris, on_line, nearest_corner(g.tris, on_line), w));
    CHECK(!cd_mvc_pair_near_plane(s.tris, over_sliver, nearest_corner(s.tris, over_sliver), w));
    const double big[9] = {1e300, 0, 0, 1e300 + 1e285, 0, 0, 1e300, 1e285, 0}, x_big[3] = {1e300 + 2e285, 2e285, 1e279};
    cd_cage_geometry b;
    CHECK(cd_geometry_build(NULL, big, 3, t, 1, &b) == CD_OK);
    CHECK(!cd_mvc_pair_near_plane(b.tris, x_big, nearest_corner(b.tris, x_big), w));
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
            const double dmin = nearest_corner(tg, x);
            __float128 wq[3];
            double elevation;
            quad_pair(tg, x, dmin, wq, &elevation);
            const double height = elevation * dmin;
            if (elevation > 2e-17 && height > g.snap && elevation < CD_QUAD_ELEVATION) {
                CHECK(cd_mvc_pair(&g, 0, x, w) == CD_PAIR_REGULAR);
                double scale = 1 / dmin, e = 0;
                for (int k = 0; k < 3; k++) scale = fmax(scale, fabs((double)wq[k]));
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
    test_register("near_plane/pairs_against_quad", test_pairs_against_quad);
    test_register("near_plane/declines", test_declines);
    test_register("near_plane/cd_mvc_pair", test_cd_mvc_pair);
}
