/* Generated test geometry. */
#ifndef CD_TEST_GEOMETRY_H
#define CD_TEST_GEOMETRY_H
#include <stdint.h>

typedef struct test_mesh {
    int32_t nv, nt;
    double *v;
    int32_t *t;
} test_mesh;

/* Axis-aligned cube [-1,1]^3, 8 vertices, 12 outward triangles. */
test_mesh geom_cube(void);
/* The cube with its top face fanned around (0, -1 + h, 1): triangle 10,
 * (4, 5, 8), is a sliver of height h on the edge y = -1 (|N| / longest
 * edge^2 = h / 2); 9 vertices, 14 triangles. */
test_mesh geom_sliver_cube(double h);
/* Unit icosphere subdivided `levels` times (20 * 4^levels triangles). */
test_mesh geom_icosphere(int levels);
/* A closed prism cage: `sides`-gon walls, fan caps (sides = 11: 24 vertices, 44 triangles). */
test_mesh geom_prism_cage(int sides, double radius, double half_height);
/* 1-to-4 midpoint subdivision (flat: new triangles are coplanar), a new mesh. */
test_mesh geom_subdivide(test_mesh in, int levels);
void geom_free(test_mesh *m);
/* Deterministic uniform random numbers in [lo, hi). */
double geom_random(unsigned *state, double lo, double hi);
#endif
