/* cd_binding_outside: the same outside points as cd_cage_winding, point for
 * point, on convex and concave cages, a torus, points just outside and just
 * inside the surface, on it, far away; the bind's classification is used
 * where it is sound, and only there. */
#include "cagedeform.h"
#include "geometry.h"
#include "test.h"
#include <stdlib.h>
#include <string.h>

typedef struct {
    double *p;
    int64_t n, cap;
} point_set;

static void add_point(point_set *s, double x, double y, double z)
{
    if (s->n == s->cap) {
        s->cap = s->cap ? 2 * s->cap : 256;
        s->p = realloc(s->p, sizeof(double) * 3 * (size_t)s->cap);
    }
    s->p[3 * s->n] = x;
    s->p[3 * s->n + 1] = y;
    s->p[3 * s->n + 2] = z;
    s->n++;
}

static double mesh_diagonal(const test_mesh *m)
{
    double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
    for (int32_t i = 0; i < m->nv; i++)
        for (int k = 0; k < 3; k++) {
            lo[k] = fmin(lo[k], m->v[3 * i + k]);
            hi[k] = fmax(hi[k], m->v[3 * i + k]);
        }
    return sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                (hi[2] - lo[2]) * (hi[2] - lo[2]));
}

/* Random points in a box around the cage, points on the triangles moved
 * along the normal by +-delta (just inside, just outside, within and beyond
 * the near distance of 1e-6 diagonal), the vertices, edge midpoints, and
 * points far away. */
static point_set probe_points(const test_mesh *m, unsigned seed)
{
    point_set s = {0};
    const double d = mesh_diagonal(m);
    for (int i = 0; i < 600; i++)
        add_point(&s, geom_random(&seed, -0.8, 0.8) * d, geom_random(&seed, -0.8, 0.8) * d,
                  geom_random(&seed, -0.8, 0.8) * d);
    static const double deltas[] = {3e-7, 9e-7, 1.5e-6, 5e-6, 1e-4, 1e-2, 0.08};
    for (int32_t t = 0; t < m->nt; t++) {
        const double *a = m->v + 3 * m->t[3 * t], *b = m->v + 3 * m->t[3 * t + 1], *c = m->v + 3 * m->t[3 * t + 2];
        double e1[3], e2[3], n[3];
        for (int k = 0; k < 3; k++) {
            e1[k] = b[k] - a[k];
            e2[k] = c[k] - a[k];
        }
        n[0] = e1[1] * e2[2] - e1[2] * e2[1];
        n[1] = e1[2] * e2[0] - e1[0] * e2[2];
        n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (int j = 0; j < 4; j++) {
            double u = geom_random(&seed, 0, 1), v = geom_random(&seed, 0, 1);
            if (u + v > 1) {
                u = 1 - u;
                v = 1 - v;
            }
            double delta = deltas[(t * 4 + j) % 7] * d * (j % 2 ? 1 : -1);
            double x[3];
            for (int k = 0; k < 3; k++) x[k] = a[k] + u * e1[k] + v * e2[k] + delta * n[k] / len;
            add_point(&s, x[0], x[1], x[2]);
        }
        add_point(&s, (a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2);
    }
    for (int32_t i = 0; i < m->nv; i++) add_point(&s, m->v[3 * i], m->v[3 * i + 1], m->v[3 * i + 2]);
    for (int i = 0; i < 60; i++) {
        double far = (i % 3 == 0 ? 3 : i % 3 == 1 ? 40 : 2000) * d;
        double x = geom_random(&seed, -1, 1), y = geom_random(&seed, -1, 1), z = geom_random(&seed, -1, 1);
        double r = sqrt(x * x + y * y + z * z) + 1e-12;
        add_point(&s, far * x / r, far * y / r, far * z / r);
    }
    return s;
}

/* Outside counts and flags agree with cd_cage_winding and with the full
 * winding test (a deserialized binding knows no sides); returns how many
 * points the fast path gave a winding number (-1 on a failure). */
static int64_t compare(const char *name, const test_mesh *m, const point_set *s, cd_precision precision)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.precision = precision;
    cd_context *ctx = NULL;
    cd_cage *cage = NULL;
    cd_binding *b = NULL, *copy = NULL;
    int64_t count = -1, reference = -2, full = -3, winding = -1, winding_full = -1;
    unsigned char *fast = calloc((size_t)s->n, 1), *slow = calloc((size_t)s->n, 1);
    void *bytes = NULL;
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
    CHECK(cd_cage_create(ctx, m->v, m->nv, m->t, m->nt, &cage, NULL) == CD_OK);
    CHECK(cd_bind(ctx, cage, s->p, s->n, &b) == CD_OK);
    CHECK(cd_binding_outside(ctx, b, &count, &winding, fast, (size_t)s->n) == CD_OK);
    CHECK(cd_cage_winding(ctx, cage, s->p, s->n, NULL, &reference) == CD_OK);
    size_t size = (size_t)cd_binding_serialized_size(b);
    bytes = malloc(size);
    CHECK(cd_binding_serialize(ctx, b, bytes, size) == CD_OK);
    CHECK(cd_binding_deserialize(ctx, bytes, size, &copy) == CD_OK);
    CHECK(cd_binding_outside(ctx, copy, &full, &winding_full, slow, (size_t)s->n) == CD_OK);
    CHECK(count == reference);
    CHECK(full == reference);
    CHECK(winding_full == s->n);
    CHECK(!memcmp(fast, slow, (size_t)s->n));
    int64_t flagged = 0;
    for (int64_t i = 0; i < s->n; i++) flagged += fast[i];
    CHECK(flagged == count);
    fprintf(stderr, "    %-26s %s: %lld points, %lld outside, winding numbers for %lld\n", name,
            precision == CD_PRECISION_DOUBLE ? "double" : "single", (long long)s->n, (long long)count,
            (long long)winding);
    free(bytes);
    free(fast);
    free(slow);
    cd_binding_destroy(b);
    cd_binding_destroy(copy);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    return count == reference ? winding : -1;
}

static void check_cage(const char *name, test_mesh m, int fast_path_expected)
{
    point_set s = probe_points(&m, 17);
    for (int dbl = 0; dbl < 2; dbl++) {
        int64_t w = compare(name, &m, &s, dbl ? CD_PRECISION_DOUBLE : CD_PRECISION_SINGLE);
        /* the fast path must be taken where it is sound, and only there */
        if (fast_path_expected) CHECK(w >= 0 && w < s.n / 2);
        else CHECK(w == s.n);
    }
    free(s.p);
    geom_free(&m);
}

/* A prism whose cross-section is a star: deep concave notches. */
static test_mesh star_prism(int points, double inner)
{
    test_mesh m = geom_prism_cage(2 * points, 1.0, 0.7);
    for (int i = 1; i < 2 * points; i += 2)
        for (int k = 0; k < 2; k++) {
            m.v[3 * (2 * i + k)] *= inner;
            m.v[3 * (2 * i + k) + 1] *= inner;
        }
    return m;
}

static test_mesh torus(int around, int tube, double major, double minor)
{
    test_mesh m = {around * tube, 2 * around * tube, malloc(sizeof(double) * 3 * (size_t)(around * tube)),
                   malloc(sizeof(int32_t) * 6 * (size_t)(around * tube))};
    for (int i = 0; i < around; i++)
        for (int j = 0; j < tube; j++) {
            double a = 2 * 3.14159265358979323846 * i / around, c = 2 * 3.14159265358979323846 * j / tube;
            double *p = m.v + 3 * (i * tube + j);
            p[0] = (major + minor * cos(c)) * cos(a);
            p[1] = (major + minor * cos(c)) * sin(a);
            p[2] = minor * sin(c);
        }
    for (int i = 0; i < around; i++)
        for (int j = 0; j < tube; j++) {
            int32_t a = i * tube + j, b = ((i + 1) % around) * tube + j, c = ((i + 1) % around) * tube + (j + 1) % tube,
                    d = i * tube + (j + 1) % tube;
            int32_t *t = m.t + 6 * (i * tube + j);
            t[0] = a;
            t[1] = b;
            t[2] = c;
            t[3] = a;
            t[4] = c;
            t[5] = d;
        }
    return m;
}

/* Bumps and dents on a sphere: concave, still one surface. */
static test_mesh dented_sphere(void)
{
    test_mesh m = geom_icosphere(2);
    for (int32_t i = 0; i < m.nv; i++) {
        double *p = m.v + 3 * i;
        double r = 1 + 0.45 * sin(3 * p[0]) * sin(3 * p[1] + 1) * cos(2 * p[2]);
        for (int k = 0; k < 3; k++) p[k] *= r;
    }
    return m;
}

/* Two spheres, one inside the other, both outward: winding 2 between them
 * would be counted inside; the sum's sign is not sound there. */
static test_mesh nested_spheres(void)
{
    test_mesh a = geom_icosphere(1);
    test_mesh m = {2 * a.nv, 2 * a.nt, malloc(sizeof(double) * 6 * (size_t)a.nv),
                   malloc(sizeof(int32_t) * 6 * (size_t)a.nt)};
    for (int32_t i = 0; i < 3 * a.nv; i++) {
        m.v[i] = a.v[i];
        m.v[3 * a.nv + i] = 0.5 * a.v[i];
    }
    for (int32_t i = 0; i < 3 * a.nt; i++) {
        m.t[i] = a.t[i];
        m.t[3 * a.nt + i] = a.t[i] + a.nv;
    }
    geom_free(&a);
    return m;
}

/* A sphere with one vertex pushed through the far side: one connected
 * surface that intersects itself. */
static test_mesh pierced_sphere(void)
{
    test_mesh m = geom_icosphere(1);
    for (int k = 0; k < 3; k++) m.v[k] *= -1.6;
    return m;
}

static void test_outside_convex(void)
{
    check_cage("cube", geom_cube(), 1);
    check_cage("icosphere", geom_icosphere(1), 1);
}

static void test_outside_concave(void)
{
    check_cage("star prism", star_prism(7, 0.3), 1);
    check_cage("dented sphere", dented_sphere(), 1);
    check_cage("torus", torus(16, 8, 1.0, 0.35), 1);
}

static void test_outside_unsound_cages(void)
{
    check_cage("nested spheres", nested_spheres(), 0);
    check_cage("pierced sphere", pierced_sphere(), 0);
}

/* Published cages that leave some model vertices outside (MANIFEST.md). */
static void test_outside_real_cages(void)
{
    const char *data = test_shared_data();
    if (!data) {
        test_skip("no ../shared/data");
        return;
    }
    static const char *pairs[][2] = {{"qmvc_ogre", "cage_qmvc.obj"},
                                     {"junyu_armadillo", "cage_100.obj"},
                                     {"neuralcage_smpl_rest", "cage_neuralcage_v77.obj"}};
    for (int i = 0; i < 3; i++) {
        char mp[1024], cp[1024];
        snprintf(mp, sizeof mp, "%s/pairs/%s/model.obj", data, pairs[i][0]);
        snprintf(cp, sizeof cp, "%s/pairs/%s/%s", data, pairs[i][0], pairs[i][1]);
        cd_mesh *model = NULL, *cm = NULL;
        if (cd_mesh_load_obj(NULL, mp, &model) != CD_OK || cd_mesh_load_obj(NULL, cp, &cm) != CD_OK) {
            CHECK(!"real model or cage unreadable");
            cd_mesh_destroy(model);
            continue;
        }
        test_mesh m = {cd_mesh_vertex_count(cm), cd_mesh_triangle_count(cm), (double *)cd_mesh_vertices(cm),
                       (int32_t *)cd_mesh_triangles(cm)};
        point_set s = {(double *)cd_mesh_vertices(model), cd_mesh_vertex_count(model), 0};
        CHECK(compare(pairs[i][0], &m, &s, CD_PRECISION_SINGLE) >= 0);
        cd_mesh_destroy(model);
        cd_mesh_destroy(cm);
    }
}

void register_outside_tests(void)
{
    test_register("outside_convex", test_outside_convex);
    test_register("outside_concave", test_outside_concave);
    test_register("outside_unsound_cages", test_outside_unsound_cages);
    test_register("outside_real_cages", test_outside_real_cages);
}
