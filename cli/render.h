/* Preview pictures: a small software rasterizer (perspective camera fitted
 * to the bounding box, z-buffer, Lambert + ambient, 2x2 supersampling) and
 * a PNG writer (libpng, temporary + rename).  Depends on libc and libpng. */
#ifndef CD_CLI_RENDER_H
#define CD_CLI_RENDER_H
#include <stddef.h>
#include <stdint.h>

typedef struct render_mesh {
    const double *vertices; /* nv x 3 */
    int32_t vertex_count;
    const int32_t *triangles;
    int32_t triangle_count;
    float color[3]; /* 0..1 */
} render_mesh;

/* A wireframe (the cage): every triangle edge once; vertices with mark[i]
 * set are drawn as dots (the handles).  Hidden edges are drawn faint. */
typedef struct render_wire {
    const double *vertices;
    int32_t vertex_count;
    const int32_t *triangles;
    int32_t triangle_count;
    const unsigned char *mark; /* may be NULL */
} render_wire;

typedef struct render_options {
    int width, height;         /* pixels */
    double azimuth, elevation; /* degrees: 0, 0 looks along -z with y up */
    int fit_wire;              /* include the wireframe in the fitted box */
} render_options;

void render_options_init(render_options *o); /* 480 x 360, azimuth 30, elevation 20 */

/* Draws into rgb (width x height x 3 bytes, row 0 at the top).  Returns 0,
 * or 1 with a message (nothing to draw, out of memory). */
int render_draw(const render_options *o, const render_mesh *meshes, int mesh_count, const render_wire *wire,
                unsigned char *rgb, char *err, size_t err_size);
/* Writes an 8-bit RGB PNG atomically.  Returns 0 or 1 with a message. */
int render_write_png(const char *path, const unsigned char *rgb, int width, int height, char *err, size_t err_size);
#endif
