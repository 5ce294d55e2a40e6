/* Handle-space bindings: the model's response to the handle targets of a
 * linear cage solver (handle_binding.c, handle_file.c). */
#ifndef CD_HANDLE_BINDING_H
#define CD_HANDLE_BINDING_H
#include "internal.h"

enum { CD_HANDLE_LAYOUT_SEPARABLE = 1, CD_HANDLE_LAYOUT_GENERAL = 2 };

struct cd_handle_binding {
    int64_t point_count;
    int32_t cage_vertex_count;
    int32_t cage_triangle_count;
    int32_t handle_count;
    int32_t layout;         /* separable: one field per handle; general: 3 x 3 per handle */
    int32_t field_count;    /* per point: handles (separable) or 9 x handles */
    cd_laplacian laplacian; /* the solver it was made with */
    int32_t exact;
    double weight;
    int32_t *handles;         /* handle_count cage vertex indices, in bind order */
    double *rest_targets;     /* handle_count x 3: the rest cage at the handles */
    double *rest_cage;        /* cage_vertex_count x 3 */
    int32_t *cage_triangles;  /* cage_triangle_count x 3 */
    double *rest_points;      /* point_count x 3 */
    double *base;             /* point_count x 3: the model for the rest targets */
    float *response;          /* point_count x field_count, point by point */
    int32_t *model_triangles; /* optional, model_triangle_count x 3 */
    int64_t model_triangle_count;
};

/* Allocates the arrays for the counts set in *hb (fields zeroed). */
cd_status cd_handle_binding_alloc_arrays(cd_context *ctx, cd_handle_binding *hb);
#endif
