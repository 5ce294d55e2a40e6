/* Cage validation: every refusal names the element at fault. */
#include "cagedeform.h"
#include "geometry.h"
#include "test.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

static cd_context *reference_context(void)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = CD_BACKEND_REFERENCE;
    o.precision = CD_PRECISION_DOUBLE;
    cd_context *ctx = NULL;
    cd_context_create(&o, &ctx, NULL, 0);
    return ctx;
}

/* Expects cd_cage_create to refuse with CD_ERR_INPUT and a message containing want. */
static void expect_refused(const double *v, int32_t nv, const int32_t *t, int32_t nt, const char *want)
{
    cd_context *ctx = reference_context();
    cd_cage *cage = NULL;
    cd_status st = cd_cage_create(ctx, v, nv, t, nt, &cage, NULL);
    CHECK(st == CD_ERR_INPUT);
    CHECK(cage == NULL);
    int found = strstr(cd_last_error(ctx), want) != NULL;
    if (!found) fprintf(stderr, "    message '%s' lacks '%s'\n", cd_last_error(ctx), want);
    CHECK(found);
    CHECK(strstr(cd_last_error(ctx), "--") == NULL); /* the library names no command-line option */
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
}

static void test_valid_cube(void)
{
    test_mesh m = geom_cube();
    cd_context *ctx = reference_context();
    cd_cage *cage = NULL;
    cd_cage_report rep = {.struct_size = sizeof rep};
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, &rep) == CD_OK);
    CHECK(rep.flipped == 0);
    CHECK_NEAR(rep.volume, 8.0, 1e-12);
    CHECK_NEAR(rep.min_edge, 2.0, 1e-12);
    CHECK(cd_cage_vertex_count(cage) == 8 && cd_cage_triangle_count(cage) == 12);
    CHECK(memcmp(cd_cage_triangles(cage), m.t, sizeof(int32_t) * 36) == 0);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
}

/* Orientation and volume do not depend on where the cage is: an outward
 * icosphere moved far from the origin, and a tiny one near 1, stays as it
 * is with the volume it has at the origin (the volume summed in place
 * coordinates cancelled: at 1e6 the sphere came out inward and was flipped). */
static void test_far_from_origin(void)
{
    test_mesh m = geom_icosphere(2);
    cd_context *ctx = reference_context();
    cd_cage *cage = NULL;
    cd_cage_report at_origin = {.struct_size = sizeof at_origin};
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, &at_origin) == CD_OK && !at_origin.flipped);
    cd_cage_destroy(cage);
    const double scales[] = {1, 1, 1, 1, 1e-6, 1e-6}, shifts[] = {1e4, 1e6, -3e7, 1e9, 1.0, -25.0};
    double *v = malloc(sizeof(double) * 3 * (size_t)m.nv);
    for (int k = 0; v && k < 6; k++) {
        for (int i = 0; i < 3 * m.nv; i++) v[i] = m.v[i] * scales[k] + shifts[k] * (i % 3 == 1 ? -0.7 : 1.0);
        cd_cage_report r = {.struct_size = sizeof r};
        cage = NULL;
        CHECK(cd_cage_create(ctx, v, m.nv, m.t, m.nt, &cage, &r) == CD_OK);
        const double expect = at_origin.volume * scales[k] * scales[k] * scales[k];
        if (r.flipped || fabs(r.volume - expect) > 1e-5 * expect)
            fprintf(stderr, "    shift %g, scale %g: flipped %d, volume %.9g (expected %.9g)\n", shifts[k], scales[k],
                    r.flipped, r.volume, expect);
        CHECK(!r.flipped && fabs(r.volume - expect) <= 1e-5 * expect);
        CHECK(cage && memcmp(cd_cage_triangles(cage), m.t, sizeof(int32_t) * 3 * (size_t)m.nt) == 0);
        cd_cage_destroy(cage);
    }
    free(v);
    cd_context_destroy(ctx);
    geom_free(&m);
}

static void test_inward_cage_is_flipped(void)
{
    test_mesh m = geom_icosphere(1);
    for (int32_t f = 0; f < m.nt; f++) {
        int32_t s = m.t[3 * f + 1];
        m.t[3 * f + 1] = m.t[3 * f + 2];
        m.t[3 * f + 2] = s;
    }
    cd_context *ctx = reference_context();
    cd_cage *cage = NULL;
    cd_cage_report rep = {.struct_size = sizeof rep};
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, &rep) == CD_OK);
    CHECK(rep.flipped == 1);
    CHECK(rep.volume > 0);
    /* oriented outward now: winding number 1 at the centre */
    double centre[3] = {0.01, 0.02, -0.03}, w = 0;
    int64_t outside = -1;
    CHECK(cd_cage_winding(ctx, cage, centre, 1, &w, &outside) == CD_OK);
    CHECK_NEAR(w, 1.0, 1e-12);
    CHECK(outside == 0);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
}

static void test_open_cage(void)
{
    test_mesh m = geom_cube();
    expect_refused(m.v, m.nv, m.t, m.nt - 1, "not closed");
    expect_refused(m.v, m.nv, m.t, m.nt - 1, "edge");
    geom_free(&m);
}

static void test_non_manifold_edge(void)
{
    /* two tetrahedra glued along an edge plus a fin: edge 1-2 gets 3+ triangles */
    double v[] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1, 0, 0, -1};
    int32_t t[] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3, /* tet A */
                   1, 2, 4, 2, 1, 5, 1, 4, 5, 2, 5, 4 /* B shares edge 1-2 */};
    expect_refused(v, 6, t, 8, "not edge-manifold");
}

static void test_inconsistent_orientation(void)
{
    test_mesh m = geom_cube();
    int32_t s = m.t[3 * 4 + 1];
    m.t[3 * 4 + 1] = m.t[3 * 4 + 2];
    m.t[3 * 4 + 2] = s;
    expect_refused(m.v, m.nv, m.t, m.nt, "not consistently oriented");
    expect_refused(m.v, m.nv, m.t, m.nt, "triangles");
    geom_free(&m);
}

static void test_degenerate_and_duplicate(void)
{
    test_mesh m = geom_cube();
    int32_t *t = malloc(sizeof(int32_t) * 39);
    memcpy(t, m.t, sizeof(int32_t) * 36);
    t[36] = 0;
    t[37] = 2;
    t[38] = 1; /* triangle 1 again */
    expect_refused(m.v, m.nv, t, 13, "duplicates");
    memcpy(t, m.t, sizeof(int32_t) * 36);
    t[3 * 5 + 1] = t[3 * 5]; /* repeats a vertex */
    expect_refused(m.v, m.nv, t, 12, "triangle 5 is degenerate");
    /* zero area: move vertex 3 onto the line through 1 and 2 (triangle 1 2 3 collapses) */
    double v[24];
    memcpy(v, m.v, sizeof v);
    for (int j = 0; j < 3; j++) v[9 + j] = 0.5 * (v[3 + j] + v[6 + j]);
    expect_refused(v, 8, m.t, 12, "zero area");
    free(t);
    geom_free(&m);
}

static void test_bad_counts_indices_values(void)
{
    test_mesh m = geom_cube();
    expect_refused(m.v, 3, m.t, 1, "at least 4 vertices");
    int32_t t[36];
    memcpy(t, m.t, sizeof t);
    t[20] = 8;
    expect_refused(m.v, m.nv, t, 12, "refers to vertex 8,");
    double v[27];
    memcpy(v, m.v, sizeof(double) * 24);
    v[4] = NAN;
    expect_refused(v, 8, m.t, 12, "cage vertex 1 has a non-finite");
    memcpy(v, m.v, sizeof(double) * 24);
    v[24] = v[25] = v[26] = 5; /* vertex 9 unused */
    expect_refused(v, 9, m.t, 12, "vertex 8 is not used");
    cd_cage *cage = (cd_cage *)1;
    CHECK(cd_cage_create(NULL, NULL, 8, m.t, 12, &cage, NULL) == CD_ERR_ARGUMENT);
    CHECK(cage == NULL);
    geom_free(&m);
}

static void test_winding_both_backends(void)
{
    test_mesh m = geom_icosphere(2);
    double pts[] = {0, 0, 0, 0.5, 0.3, -0.2, 2, 0, 0, 0, -3, 1, 0.99, 0, 0};
    for (int backend = 0; backend < 2; backend++) {
        cd_context_options o;
        cd_context_options_init(&o);
        o.backend = backend ? CD_BACKEND_REFERENCE : CD_BACKEND_OPENCL;
        cd_context *ctx;
        CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
        cd_cage *cage;
        CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
        double w[5];
        int64_t outside = -1;
        cd_status st = cd_cage_winding(ctx, cage, pts, 5, w, &outside);
        if (st == CD_ERR_DEVICE) {
            test_skip(cd_last_error(ctx));
        } else {
            CHECK(st == CD_OK);
            double tol = backend ? 1e-12 : 1e-5;
            CHECK_NEAR(w[0], 1, tol);
            CHECK_NEAR(w[1], 1, tol);
            CHECK_NEAR(w[2], 0, tol);
            CHECK_NEAR(w[3], 0, tol);
            CHECK_NEAR(w[4], 1, tol);
            CHECK(outside == 2);
        }
        cd_cage_destroy(cage);
        cd_context_destroy(ctx);
    }
    geom_free(&m);
}

void register_cage_tests(void)
{
    test_register("cage/valid_cube", test_valid_cube);
    test_register("cage/inward_is_flipped", test_inward_cage_is_flipped);
    test_register("cage/far_from_origin", test_far_from_origin);
    test_register("cage/open", test_open_cage);
    test_register("cage/non_manifold_edge", test_non_manifold_edge);
    test_register("cage/inconsistent_orientation", test_inconsistent_orientation);
    test_register("cage/degenerate_and_duplicate", test_degenerate_and_duplicate);
    test_register("cage/bad_counts_indices_values", test_bad_counts_indices_values);
    test_register("cage/winding_both_backends", test_winding_both_backends);
}
