/* Internal interface of the automatic cage generator (src/autocage*.c).
 *
 *  autocage.c            public entry point: attempts, fallbacks, report
 *  autocage_geom.c       distances, intersections, solid angles, triangle-box
 *  autocage_voxel.c      voxel grid: points, triangles, ray votes, flood fill,
 *                        closing, well-composed repair, boundary extraction
 *  autocage_points.c     bounding-sphere tree over the model points: clearance
 *                        and winding checks of local cage changes, validation
 *  autocage_decimate.c   constrained quadric-error edge collapse, tightening
 */
#ifndef CD_AUTOCAGE_H
#define CD_AUTOCAGE_H
#include "internal.h"
#include <math.h>
#include <stddef.h>
#include <stdint.h>

static inline double ac_min(double a, double b) { return a < b ? a : b; }
static inline double ac_max(double a, double b) { return a > b ? a : b; }
static inline void ac_sub(double r[3], const double a[3], const double b[3])
{
    r[0] = a[0] - b[0];
    r[1] = a[1] - b[1];
    r[2] = a[2] - b[2];
}
static inline double ac_dot(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static inline void ac_cross(double r[3], const double a[3], const double b[3])
{
    double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2], z = a[0] * b[1] - a[1] * b[0];
    r[0] = x;
    r[1] = y;
    r[2] = z;
}
static inline double ac_dist2(const double a[3], const double b[3])
{
    double x = a[0] - b[0], y = a[1] - b[1], z = a[2] - b[2];
    return x * x + y * y + z * z;
}
static inline double ac_norm(const double a[3]) { return sqrt(ac_dot(a, a)); }
/* Unnormalised normal (b - a) x (c - a). */
static inline void ac_tri_normal(double n[3], const double a[3], const double b[3], const double c[3])
{
    double e1[3], e2[3];
    ac_sub(e1, b, a);
    ac_sub(e2, c, a);
    ac_cross(n, e1, e2);
}

/* ------------------------------------------------------------------ */
/* Geometry (autocage_geom.c).                                          */

double ac_point_tri_dist2(const double p[3], const double a[3], const double b[3], const double c[3]);
double ac_seg_seg_dist2(const double p1[3], const double q1[3], const double p2[3], const double q2[3]);
/* Squared distance between segment pq and triangle abc (0 if they meet). */
double ac_seg_tri_dist2(const double p[3], const double q[3], const double a[3], const double b[3], const double c[3]);
/* 1 if segment pq and triangle abc come closer than eps (conservative). */
int ac_seg_tri_near(const double p[3], const double q[3], const double a[3], const double b[3], const double c[3],
                    double eps);
/* 1 if triangles a and b (three vertex pointers each) come closer than eps. */
int ac_tri_tri_near(const double *const a[3], const double *const b[3], double eps);
/* Signed solid angle of triangle abc seen from x (Van Oosterom & Strackee). */
double ac_solid_angle(const double x[3], const double a[3], const double b[3], const double c[3]);
/* Eigen-decomposition of a symmetric 3x3 matrix (cyclic Jacobi): A is
 * destroyed, columns of V are the eigenvectors of the eigenvalues w. */
void ac_jacobi3(double A[3][3], double V[3][3], double w[3]);
/* Akenine-Moller triangle / axis-aligned cube overlap (cube centre, half side). */
int ac_tri_box_overlap(const double centre[3], double half, const double a[3], const double b[3], const double c[3]);
/* 4 sqrt(3) area / sum of squared edges: 1 equilateral, 0 degenerate. */
double ac_tri_quality(const double a[3], const double b[3], const double c[3]);

/* ------------------------------------------------------------------ */
/* Growable int32 list.                                                 */

typedef struct ac_ilist {
    int32_t *a;
    int32_t n, cap;
} ac_ilist;
int ac_ilist_push(ac_ilist *l, int32_t v); /* 0 on allocation failure */
void ac_ilist_remove(ac_ilist *l, int32_t v);

/* ------------------------------------------------------------------ */
/* Voxel grid (autocage_voxel.c).                                       */

enum {
    AC_SURF = 1,   /* a model triangle touches the cell */
    AC_NEAR = 2,   /* the cell is within the margin of a model point */
    AC_VOTE = 4,   /* inside by a majority of axis ray parities */
    AC_PT = 8,     /* the cell holds a model point */
    AC_SOLID = 16, /* final solid */
    AC_TMP = 32
};

typedef struct ac_vox {
    int n[3];
    size_t count;
    double origin[3], h;
    uint8_t *flag;
} ac_vox;

static inline size_t ac_vox_index(const ac_vox *g, int i, int j, int k)
{
    return (size_t)i + (size_t)g->n[0] * ((size_t)j + (size_t)g->n[1] * (size_t)k);
}

/* Allocates a grid of cell size h covering [lo, hi] plus pad cells each side. */
cd_status ac_vox_init(cd_context *ctx, ac_vox *g, const double lo[3], const double hi[3], double h, int pad);
void ac_vox_free(ac_vox *g);
/* AC_PT for cells holding a point, AC_NEAR for every cell whose cube comes
 * within margin of a point (conservatively: of the box of the points of a cell). */
cd_status ac_vox_mark_points(cd_context *ctx, ac_vox *g, const double *pts, int32_t n, double margin);
void ac_vox_mark_triangles(ac_vox *g, const double *v, const int32_t *t, int32_t nt);
cd_status ac_vox_vote(cd_context *ctx, ac_vox *g, const double *v, const int32_t *t, int32_t nt);
/* AC_SOLID = not reachable from the border through free cells, without solid
 * pieces holding no point, closed with a ball of closing cells (0: none),
 * made well-composed (manifold boundary).  Returns solid cell count in *solid. */
cd_status ac_vox_solidify(cd_context *ctx, ac_vox *g, double closing_cells, int use_vote, size_t *solid);
/* Voxel volume of the model itself (no margin): cells inside by the vote or
 * enclosed by surface cells, surface cells counted half. */
double ac_vox_model_volume(cd_context *ctx, ac_vox *g);

/* Triangle mesh of the solid's boundary (vertices at grid nodes, outward). */
cd_status ac_vox_extract(cd_context *ctx, const ac_vox *g, double **verts, int32_t *nv, int32_t **tris, int32_t *nt);

/* ------------------------------------------------------------------ */
/* Point tree (autocage_points.c).                                      */

typedef struct ac_node {
    double lo[3], hi[3];
    double c[3], r;       /* bounding sphere */
    int32_t child;        /* children child, child + 1; -1 for a leaf */
    int32_t first, count; /* points of a leaf */
    double n[3], s0, s1;  /* leaves: slab s0 <= n.p <= s1 holding the points (n unit) */
} ac_node;

typedef struct ac_bvh {
    ac_node *node;
    int32_t nodes;
    double *p; /* points in tree order */
    int32_t n;
} ac_bvh;

cd_status ac_bvh_build(cd_context *ctx, ac_bvh *b, const double *pts, int32_t n);
void ac_bvh_free(ac_bvh *b);

#define AC_MAX_STAR 128
typedef struct ac_tri {
    double a[3], b[3], c[3];
    double lo[3], hi[3];
    double n[3], d; /* unit normal and offset: n.x + d is the plane distance (n = 0 if degenerate) */
} ac_tri;
void ac_tri_set(ac_tri *t, const double a[3], const double b[3], const double c[3]);

/* A local change of the cage: old faces replaced by new faces with the same
 * boundary loop. */
typedef struct ac_star {
    int nold, nnew;
    ac_tri old[AC_MAX_STAR], nw[AC_MAX_STAR];
    double lo[3], hi[3]; /* box of all old and new faces */
} ac_star;

enum { AC_OK = 0, AC_FAIL_CLEAR = 1, AC_FAIL_SWALLOW = 2, AC_FAIL_GEOM = 3, AC_FAIL_TOPO = 4, AC_FAIL_CROSS = 5 };
/* Checks that after the change every point is still at least margin from
 * the new faces and that no point changes side (winding).  Assumes both held
 * before.  On AC_FAIL_CLEAR, *deficit = margin - smallest distance. */
int ac_bvh_check_star(const ac_bvh *b, const ac_star *s, double margin, double *deficit);

/* Every point inside the cage (winding > 0.5) and at least margin from it?
 * Returns the number of points outside (or not at winding ~1) and of points
 * closer than margin, and the smallest clearance of the first `first_n`
 * points (the model vertices). */
typedef struct ac_validation {
    int64_t outside, multiple, too_close; /* winding < 0.5, winding > 1.5, closer than margin */
    double min_clearance;                 /* over all points (a lower bound where whole nodes were cleared) */
} ac_validation;
cd_status ac_bvh_validate(cd_context *ctx, const ac_bvh *b, const double *cv, const int32_t *ct, int32_t nt,
                          double margin, ac_validation *out);
/* Distance from q to the nearest point. */
double ac_bvh_nearest(const ac_bvh *b, const double q[3]);

/* ------------------------------------------------------------------ */
/* Decimation (autocage_decimate.c).                                    */

typedef struct ac_decimate_params {
    int32_t target;                  /* most triangles */
    double margin;                   /* clearance from the points */
    double h;                        /* voxel size (tolerances) */
    int tighten_sweeps;              /* passes of flips and inward moves once the budget is met (0: none) */
    double vol_weight;               /* cost of growing the cage (x voxel size x volume) added to the quadric error */
    double origin[3];                /* quadrics are relative to this point (precision far from 0,0,0) */
    double progress_lo, progress_hi; /* range of the progress fraction reported */
} ac_decimate_params;

/* Simplifies the closed manifold mesh in place (arrays reallocated) under the
 * clearance, winding, manifold and no-intersection constraints.  Returns
 * CD_OK even when the target is not reached (check *nt).  quadrics (may be
 * NULL): if *quadrics is set, the error quadrics of the vertices (10 each) to
 * start from (taken over); on return, those of the result (caller frees). */
cd_status ac_decimate(cd_context *ctx, const ac_bvh *b, const ac_decimate_params *prm, double **verts, int32_t *nv,
                      int32_t **tris, int32_t *nt, double **quadrics);

/* All-pairs self-intersection test of a closed mesh (grid accelerated):
 * number of offending triangle pairs (non-adjacent pairs closer than eps,
 * adjacent pairs overlapping). */
int64_t ac_self_intersections(const double *v, int32_t nv, const int32_t *t, int32_t nt, double eps);

#endif
