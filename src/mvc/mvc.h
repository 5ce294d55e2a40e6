/* Mean value coordinates: the double-precision reference (mvc_reference.c),
 * shared by the reference backend and by the OpenCL backend's careful path. */
#ifndef CD_MVC_H
#define CD_MVC_H
#include "internal.h"

/* Per-triangle data precomputed from the cage. */
typedef struct cd_tri_geom {
    /* the careful batch's fields first, in this order: it loads them as
     * two rows of 8 doubles (CD_TRI_GEOM_BATCH_FIELDS) */
    double p[3][3];   /* corners */
    double normal[3]; /* (p1 - p0) x (p2 - p0) */
    double normal_length;
    double max_edge2;  /* longest edge, squared */
    double edge[3][3]; /* p[k+1] - p[k] */
    int32_t v[3];
} cd_tri_geom;
#define CD_TRI_GEOM_BATCH_FIELDS 14

/* What a bind keeps with its geometry for the next bind with it (a
 * streamed bind's tiles): the host kernel's plan of the cage (NULL until
 * made), freed by cd_geometry_free with free_host_plan. */
typedef struct cd_geometry_cache {
    void *host_plan;
    void (*free_host_plan)(void *);
} cd_geometry_cache;

typedef struct cd_cage_geometry {
    int32_t vertex_count, triangle_count;
    cd_geometry_cache *cache; /* never NULL after cd_geometry_build */
    cd_tri_geom *tris;
    double snap;         /* distance below which a point is on the surface */
    double near;         /* distance below which a point is "extremely close" (warned about) */
    double center[3];    /* bounding-box centre: float evaluators work relative to it */
    double kernel_scale; /* 2^-k, the diagonal times it in [1, 2): the bind kernels' coordinates
                            (relative to center) are scaled by it, exactly, so that their float
                            squares (det^2 ~ size^6 in the elevation test) neither overflow nor
                            underflow for any cage size; their unnormalised weights then come
                            out divided by it (normalised ones are the same) */
} cd_cage_geometry;

/* The kernels' elevation test (det^2 < tau^2 |N|^2 min_k |a_k|^2: pairs
 * near the triangle's plane go to the careful path) bounds the error of the
 * pairs it leaves to the fast formula on well-shaped triangles.  On a sliver
 * the formula's three edge terms cancel to the triangle's small solid angle
 * wherever the point is, and its error grows as longest edge^2 / |N| at any
 * elevation: a cube's sliver of |N| = 1e-7 edge^2 left interior float
 * weights 0.8 off, one of 1e-3 edge^2 1.6e-5.  Triangles with |N| below
 * CD_SLIVER_SHAPE x longest edge^2 therefore have every pair taken
 * carefully (an infinite elevation threshold).  The published cages' least
 * shape is 0.013 (`barral_human`, `navdeep`), most triangles' 0.1 to 0.5. */
#define CD_SLIVER_SHAPE 0.01
static inline int cd_is_sliver(const cd_tri_geom *t) { return t->normal_length < CD_SLIVER_SHAPE * t->max_edge2; }

cd_status cd_geometry_build(cd_context *ctx, const double *vertices, int32_t vertex_count, const int32_t *triangles,
                            int32_t triangle_count, cd_cage_geometry *out);
void cd_geometry_free(cd_cage_geometry *g);

/* Result of one point-triangle pair. */
enum { CD_PAIR_REGULAR = 0, CD_PAIR_ON_SURFACE = 1 };

/* Contribution of triangle t to the unnormalised weights of x (w[3] for the
 * triangle's corners).  If x lies on the triangle (within g->snap) returns
 * CD_PAIR_ON_SURFACE and w holds the surface interpolation weights instead.
 * Near-coplanar pairs are recomputed in quadruple precision. */
int cd_mvc_pair(const cd_cage_geometry *g, int32_t t, const double x[3], double w[3]);
/* cd_mvc_pair for the careful path (careful_pair.c): 1 and w as
 * cd_mvc_pair's double formula where the pair is regular (clear of the
 * surface, at an elevation over the triangle's plane of min_elevation or
 * more, not far), with an arctangent of its own; 0 (w untouched) where the
 * pair needs cd_mvc_pair.  min_elevation: CD_QUAD_ELEVATION (cd_mvc_pair's
 * own) for weights kept in double, CD_CAREFUL_ELEVATION_SINGLE for float. */
int cd_mvc_pair_regular(const cd_cage_geometry *g, int32_t t, const double x[3], double min_elevation, double w[3]);
/* cd_mvc_pair's pairs near the triangle's plane (below CD_QUAD_ELEVATION,
 * not far) in double-double (near_plane.c): 1 and w, or 0 (w untouched)
 * for the pairs it leaves to quad. */
int cd_mvc_pair_near_plane(const cd_tri_geom *tg, const double x[3], double w[3]);
/* cd_mvc_pair_regular on 1 <= count <= CD_PAIR_BATCH pairs (tri[l], point
 * x + 3 l) at once, vectorised where the CPU has AVX2 or AVX-512F (the
 * same bits): regular[l] CD_PAIR_BATCH_REGULAR for its result (w[3 l ..]
 * its weights where set), and CD_PAIR_BATCH_NEAR_PLANE for
 * cd_pair_near_plane's (where it is not set, cd_pair_near is 0).
 * Every lane is computed whole, with safe divisors where the scalar code
 * would have stopped (no division by zero; lanes it discards may still
 * raise the inexact or overflow flag). */
#define CD_PAIR_BATCH 16
enum { CD_PAIR_BATCH_REGULAR = 1, CD_PAIR_BATCH_NEAR_PLANE = 2 };
void cd_mvc_pair_batch(const cd_cage_geometry *g, int count, const int32_t *tri, const double *x, double min_elevation,
                       double *w, int *regular);
/* The variant cd_mvc_pair_batch runs here (2 AVX-512F, 1 AVX2, 0 scalar),
 * and the batch on a given one (up to this CPU's; tests). */
int cd_mvc_pair_batch_isa(void);
void cd_mvc_pair_batch_on(int isa, const cd_cage_geometry *g, int count, const int32_t *tri, const double *x,
                          double min_elevation, double *w, int *regular);
/* cd_mvc_point (reference.c) with the regular pairs through cd_mvc_pair_batch
 * (min_elevation as there), the others through cd_mvc_pair: a whole point
 * in double at the careful path's speed (the single-precision bind's
 * recomputed points, whose float sum cancelled).  Returns 1 on the surface. */
int cd_mvc_point_batched(const cd_cage_geometry *g, const double x[3], double min_elevation, double *row);
/* atan2(s, d) for s >= 0 in double (Cephes' atan; careful_pair.c). */
double cd_mvc_angle(double s, double d);
/* Below this sine of the elevation of x over a triangle's plane the double
 * formula loses more than ~1e-12 (its error grows as eps / elevation). */
#define CD_QUAD_ELEVATION 1e-4
/* The careful path's min_elevation for single-precision weights: the
 * double formula's error there, about eps / elevation = 2e-10 of the
 * weights, is 300 times below a float's rounding (6e-8), so the pairs
 * between this and CD_QUAD_ELEVATION (0.5% of a tight published cage's hard
 * pairs, each 40 times dearer in double-double) stay in the vectorised
 * batch. */
#define CD_CAREFUL_ELEVATION_SINGLE 1e-6
/* Seen from afar a triangle's edge terms cancel (error ~ eps (d / edge)^2):
 * beyond this distance-to-edge ratio, squared, the pair is done in quad. */
#define CD_QUAD_FAR2 (64.0 * 64.0)

/* 1 if x is within g->near of triangle t. */
int cd_pair_near(const cd_cage_geometry *g, int32_t t, const double x[3]);
/* cd_pair_near's first test: 1 if x is within g->near of the triangle's
 * plane (cd_pair_near is 0 where this is). */
int cd_pair_near_plane(const cd_cage_geometry *g, int32_t t, const double x[3]);

/* Normalised weights of x into row[vertex_count].  Returns 1 if x lies on
 * the cage surface; *near (may be NULL) is set to 1 if x is within g->near
 * of it. */
int cd_mvc_point(const cd_cage_geometry *g, const double x[3], double *row, int *near);

/* Generalised winding number of the cage at x. */
double cd_winding_point(const cd_cage_geometry *g, const double x[3]);

#endif
