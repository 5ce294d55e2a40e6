/* The careful path's own double pair (src/mvc/careful_pair.c): its
 * arctangent against libm's atan2 over every octant and the edge cases, and
 * the weights it gives (with cd_mvc_pair where it declines, as the careful
 * path uses it) against the independent quad evaluation, as good as
 * cd_mvc_pair's alone; the pairs it must leave to cd_mvc_pair (in the
 * plane, on the surface, far away) it declines. */
#include "test.h"
#include "geometry.h"
#include "mvc/mvc.h"
#include "mvc_independent.h"
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define PI 3.14159265358979323846

/* |got - want| in units of want's last place (want > 0). */
static double ulps(double got, double want) { return fabs(got - want) / (nextafter(want, INFINITY) - want); }

static void test_angle_matches_atan2(void)
{
    unsigned seed = 11;
    double worst = 0;
    for (int i = 0; i < 200000; i++) {
        /* magnitudes over 40 decades, both signs of d, every octant */
        const double s = pow(10, geom_random(&seed, -20, 20)), m = pow(10, geom_random(&seed, -20, 20));
        const double d = i % 2 ? m : -m;
        const double want = atan2(s, d);
        worst = fmax(worst, ulps(cd_mvc_angle(s, d), want));
    }
    for (int i = 0; i < 20000; i++) { /* around the reduction's switch (t = 0.66) and the diagonal */
        const double t = geom_random(&seed, 0.6, 1.0);
        worst = fmax(worst, ulps(cd_mvc_angle(t, 1), atan2(t, 1)));
        worst = fmax(worst, ulps(cd_mvc_angle(1, t), atan2(1, t)));
        worst = fmax(worst, ulps(cd_mvc_angle(1, -t), atan2(1, -t)));
    }
    fprintf(stderr, "    cd_mvc_angle: worst %.2f ulp from atan2\n", worst);
    CHECK(worst <= 2);
    CHECK(cd_mvc_angle(0, 1) == 0);
    CHECK(fabs(cd_mvc_angle(0, -1) - PI) <= DBL_EPSILON * PI);
    CHECK(fabs(cd_mvc_angle(1, 0) - PI / 2) <= DBL_EPSILON);
    CHECK(fabs(cd_mvc_angle(1, 1) - PI / 4) <= DBL_EPSILON);
    CHECK(fabs(cd_mvc_angle(DBL_MIN, 1) - DBL_MIN) <= DBL_MIN * DBL_EPSILON);
}

/* Point x's normalised weights from every triangle's pair, by cd_mvc_pair
 * alone (careful = 0) or by cd_mvc_pair_regular with cd_mvc_pair where it
 * declines (as the careful path does); counts the regular pairs. */
static void point_weights(const cd_cage_geometry *g, const double x[3], int careful, double min_elevation, double *row,
                          int *regular)
{
    for (int32_t v = 0; v < g->vertex_count; v++) row[v] = 0;
    for (int32_t t = 0; t < g->triangle_count; t++) {
        double w[3];
        if (careful && cd_mvc_pair_regular(g, t, x, min_elevation, w)) ++*regular;
        else cd_mvc_pair(g, t, x, w);
        for (int k = 0; k < 3; k++) row[g->tris[t].v[k]] += w[k];
    }
    double sum = 0;
    for (int32_t v = 0; v < g->vertex_count; v++) sum += row[v];
    for (int32_t v = 0; v < g->vertex_count; v++) row[v] /= sum;
}

/* Points inside, outside and near the surface of an icosphere cage: the
 * careful pairs' weights against the independent quad evaluation are as
 * good as cd_mvc_pair's (libm's atan2): at the double formula's noise floor
 * both, so per point they differ by rounding, not in accuracy. */
static void test_weights_as_good_as_libm(void)
{
    test_mesh cage = geom_icosphere(1);
    cd_cage_geometry g;
    CHECK(cd_geometry_build(NULL, cage.v, cage.nv, cage.t, cage.nt, &g) == CD_OK);
    double *mine = malloc(sizeof(double) * (size_t)cage.nv), *libm = malloc(sizeof(double) * (size_t)cage.nv);
    double *quad = malloc(sizeof(double) * (size_t)cage.nv);
    unsigned seed = 3;
    int regular = 0, points = 0;
    double worst_mine = 0, worst_libm = 0, worst_excess = 0;
    for (int i = 0; i < 600; i++) {
        const double r = i % 3 == 0   ? geom_random(&seed, 0, 0.9)
                         : i % 3 == 1 ? geom_random(&seed, 0.93, 1.02)
                                      : geom_random(&seed, 1.1, 4);
        double x[3] = {geom_random(&seed, -1, 1), geom_random(&seed, -1, 1), geom_random(&seed, -1, 1)};
        const double len = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
        for (int k = 0; k < 3; k++) x[k] *= r / len;
        if (mvcq_weights(cage.v, cage.nv, cage.t, cage.nt, x, 0, quad, NULL, NULL, NULL) != MVCQ_REGULAR) continue;
        points++;
        point_weights(&g, x, 1, CD_QUAD_ELEVATION, mine, &regular);
        point_weights(&g, x, 0, CD_QUAD_ELEVATION, libm, &regular);
        double e_mine = 0, e_libm = 0;
        for (int32_t v = 0; v < cage.nv; v++) {
            e_mine = fmax(e_mine, fabs(mine[v] - quad[v]));
            e_libm = fmax(e_libm, fabs(libm[v] - quad[v]));
        }
        worst_mine = fmax(worst_mine, e_mine);
        worst_libm = fmax(worst_libm, e_libm);
        worst_excess = fmax(worst_excess, e_mine - 4 * e_libm);
    }
    /* the pairs it declines, w left alone: in a triangle's plane beside it,
     * very far away, on a corner */
    const cd_tri_geom *tg = &g.tris[0];
    double in_plane[3], far[3], w[3] = {7, 7, 7};
    for (int k = 0; k < 3; k++) {
        in_plane[k] = tg->p[0][k] + 2.0 * tg->edge[0][k] - 1.0 * tg->edge[2][k];
        far[k] = 1e6 * (tg->p[0][k] + tg->normal[k]);
    }
    for (int single = 0; single < 2; single++) {
        const double min_elevation = single ? CD_CAREFUL_ELEVATION_SINGLE : CD_QUAD_ELEVATION;
        CHECK(!cd_mvc_pair_regular(&g, 0, in_plane, min_elevation, w) && w[0] == 7);
        CHECK(!cd_mvc_pair_regular(&g, 0, far, min_elevation, w));
        CHECK(!cd_mvc_pair_regular(&g, 0, tg->p[1], min_elevation, w));
    }
    fprintf(stderr,
            "    %d points, %d regular pairs: largest weight error to quad %.2g (libm's atan2: %.2g); worst excess "
            "over 4x libm's %.2g\n",
            points, regular, worst_mine, worst_libm, worst_excess);
    CHECK(points > 500 && regular > 10000);
    /* per point within 4x libm's error or the double formula's own 1e-12
     * (the reference's tolerance in tests/test_mvc.c); over all points as
     * good, within rounding */
    CHECK(worst_excess <= 1e-12);
    CHECK(worst_mine <= 1.25 * worst_libm + 1e-15);
    free(mine);
    free(libm);
    free(quad);
    cd_geometry_free(&g);
    geom_free(&cage);
}

/* The vectorised batch gives the scalar cd_mvc_pair_regular's decisions
 * and bits, and cd_pair_near_plane's decision, on every variant this CPU has, for batches of every length and
 * pairs of every kind (inside, near the surface, in a plane, far away). */
static void test_batch_same_bits(void)
{
    test_mesh cage = geom_icosphere(1);
    cd_cage_geometry g;
    CHECK(cd_geometry_build(NULL, cage.v, cage.nv, cage.t, cage.nt, &g) == CD_OK);
    unsigned seed = 9;
    int mismatches = 0, regular = 0, irregular = 0, near_plane = 0;
    for (int isa = 0; isa <= cd_mvc_pair_batch_isa(); isa++)
        for (int b = 0; b < 3000; b++) {
            const int count = 1 + b % CD_PAIR_BATCH;
            int32_t tri[CD_PAIR_BATCH];
            double x[3 * CD_PAIR_BATCH], w[3 * CD_PAIR_BATCH];
            int reg[CD_PAIR_BATCH];
            for (int l = 0; l < count; l++) {
                tri[l] = (int32_t)(geom_random(&seed, 0, 1) * cage.nt) % cage.nt;
                const cd_tri_geom *tg = &g.tris[tri[l]];
                const int kind = (b + l) % 4;
                const double u = geom_random(&seed, -0.5, 1.5), v = geom_random(&seed, -0.5, 1.5);
                const double off = geom_random(&seed, -1, 1);
                for (int k = 0; k < 3; k++) {
                    const double in_plane = tg->p[0][k] + u * tg->edge[0][k] - v * tg->edge[2][k];
                    x[3 * l + k] = kind == 0   ? geom_random(&seed, -0.9, 0.9)
                                   : kind == 1 ? in_plane + (b % 3 ? 1e-6 : 1e-5) * tg->normal[k] * off
                                   : kind == 2 ? in_plane
                                               : 200 * geom_random(&seed, -1, 1);
                }
            }
            /* both elevation limits, and kinds 1 and 2 also at elevations between them */
            const double min_elevation = b % 2 ? CD_CAREFUL_ELEVATION_SINGLE : CD_QUAD_ELEVATION;
            cd_mvc_pair_batch_on(isa, &g, count, tri, x, min_elevation, w, reg);
            for (int l = 0; l < count; l++) {
                double want[3];
                const int want_regular = cd_mvc_pair_regular(&g, tri[l], x + 3 * l, min_elevation, want);
                const int want_plane = cd_pair_near_plane(&g, tri[l], x + 3 * l);
                regular += want_regular, irregular += !want_regular, near_plane += want_plane;
                if (!(reg[l] & CD_PAIR_BATCH_REGULAR) != !want_regular ||
                    !(reg[l] & CD_PAIR_BATCH_NEAR_PLANE) != !want_plane ||
                    (want_regular && memcmp(w + 3 * l, want, sizeof want) != 0))
                    mismatches++;
            }
        }
    /* the plane test at its boundary: the near distance set to |det| / |N|
     * and one ulp either side, and a NaN point */
    int boundary = 0;
    for (int isa = 0; isa <= cd_mvc_pair_batch_isa(); isa++)
        for (int i = 0; i < 300; i++) {
            const int32_t t = i % cage.nt;
            const cd_tri_geom *tg = &g.tris[t];
            double x[3], w[3];
            for (int k = 0; k < 3; k++) x[k] = tg->p[0][k] + 0.3 * tg->edge[0][k] + 1e-7 * i * tg->normal[k];
            if (i == 299) x[1] = NAN;
            const double a0[3] = {tg->p[0][0] - x[0], tg->p[0][1] - x[1], tg->p[0][2] - x[2]};
            const double det = fabs(a0[0] * tg->normal[0] + a0[1] * tg->normal[1] + a0[2] * tg->normal[2]);
            const double saved = g.near, at = det / tg->normal_length;
            const double nears[3] = {nextafter(at, 0), at, nextafter(at, INFINITY)};
            for (int k = 0; k < 3; k++) {
                int reg;
                g.near = nears[k];
                cd_mvc_pair_batch_on(isa, &g, 1, &t, x, CD_QUAD_ELEVATION, w, &reg);
                boundary += !(reg & CD_PAIR_BATCH_NEAR_PLANE) != !cd_pair_near_plane(&g, t, x);
            }
            g.near = saved;
        }
    mismatches += boundary;
    fprintf(stderr,
            "    variants 0..%d: %d regular and %d irregular pairs (%d near a plane), %d mismatches (%d at the near "
            "test's boundary)\n",
            cd_mvc_pair_batch_isa(), regular, irregular, near_plane, mismatches, boundary);
    CHECK(mismatches == 0);
    CHECK(regular > 1000 && irregular > 1000 && near_plane > 1000 && near_plane < regular + irregular - 1000);
    cd_geometry_free(&g);
    geom_free(&cage);
}

/* Points near a face's plane, at elevations over it between
 * CD_CAREFUL_ELEVATION_SINGLE and CD_QUAD_ELEVATION, above and below, over
 * the face and beside it: with the single-precision limit the careful
 * pairs take the double formula there, and the points' weights stay within
 * 1e-9 of cd_mvc_pair's (double-double), far below a float's rounding
 * (6e-8); with the double limit those pairs are declined.  Below the
 * single limit they are declined too. */
static void test_single_elevation_accurate(void)
{
    test_mesh cage = geom_icosphere(1);
    cd_cage_geometry g;
    CHECK(cd_geometry_build(NULL, cage.v, cage.nv, cage.t, cage.nt, &g) == CD_OK);
    double *mine = malloc(sizeof(double) * (size_t)cage.nv), *exact = malloc(sizeof(double) * (size_t)cage.nv);
    unsigned seed = 21;
    int taken = 0, declined_double = 0, declined_below = 0, regular = 0;
    double worst = 0;
    for (int i = 0; i < 400; i++) {
        const int32_t t = i % cage.nt;
        const cd_tri_geom *tg = &g.tris[t];
        const double u = geom_random(&seed, -0.4, 1.2), v = geom_random(&seed, -0.4, 1.2 - (u > 0 ? u : 0));
        const double elevation = pow(10, geom_random(&seed, -5.9, -4.1)) * (i % 2 ? 1 : -1);
        double base[3], x[3], dmin = INFINITY;
        for (int k = 0; k < 3; k++) base[k] = tg->p[0][k] + u * tg->edge[0][k] - v * tg->edge[2][k];
        for (int c = 0; c < 3; c++) {
            double d2 = 0;
            for (int k = 0; k < 3; k++) d2 += (tg->p[c][k] - base[k]) * (tg->p[c][k] - base[k]);
            dmin = fmin(dmin, sqrt(d2));
        }
        for (int k = 0; k < 3; k++) x[k] = base[k] + 1.2 * elevation * dmin * tg->normal[k] / tg->normal_length;
        double w[3];
        const int single = cd_mvc_pair_regular(&g, t, x, CD_CAREFUL_ELEVATION_SINGLE, w);
        taken += single;
        declined_double += !cd_mvc_pair_regular(&g, t, x, CD_QUAD_ELEVATION, w);
        point_weights(&g, x, 1, CD_CAREFUL_ELEVATION_SINGLE, mine, &regular);
        point_weights(&g, x, 0, CD_CAREFUL_ELEVATION_SINGLE, exact, &regular);
        for (int32_t c = 0; c < cage.nv; c++) worst = fmax(worst, fabs(mine[c] - exact[c]));
        /* a tenth of the single limit: declined */
        for (int k = 0; k < 3; k++)
            x[k] = base[k] + 0.1 * CD_CAREFUL_ELEVATION_SINGLE * dmin * tg->normal[k] / tg->normal_length;
        declined_below += !cd_mvc_pair_regular(&g, t, x, CD_CAREFUL_ELEVATION_SINGLE, w);
    }
    fprintf(stderr,
            "    400 points: %d pairs near their face taken at the single limit (%d declined at the double one), %d "
            "below it declined; largest weight difference to double-double %.2g\n",
            taken, declined_double, declined_below, worst);
    CHECK(taken >= 390 && declined_double == 400 && declined_below == 400);
    CHECK(worst <= 1e-9);
    free(mine);
    free(exact);
    cd_geometry_free(&g);
    geom_free(&cage);
}

void register_careful_pair_tests(void)
{
    test_register("careful_pair/angle_matches_atan2", test_angle_matches_atan2);
    test_register("careful_pair/weights_as_good_as_libm", test_weights_as_good_as_libm);
    test_register("careful_pair/batch_same_bits", test_batch_same_bits);
    test_register("careful_pair/single_elevation_accurate", test_single_elevation_accurate);
}
