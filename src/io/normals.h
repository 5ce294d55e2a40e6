/* Area-weighted unit vertex normals (normals.c), shared by cd_mesh_normals,
 * cd_vertex_normals and the normals cd_mesh_save_obj writes. */
#ifndef CD_NORMALS_H
#define CD_NORMALS_H
#include <stdint.h>

/* normals (vertex_count x 3, overwritten): each polygon adds its vector area
 * (the sum of its fan's cross products) to each of its corners' vertices,
 * then every vertex normal is scaled to unit length; 0 0 0 for a vertex of
 * no polygon or of zero (or non-finite) total area.  Polygon f has the
 * corners face_start[f] .. face_start[f + 1] - 1 of corners; face_start NULL:
 * triangles, 3 corners each.  Indices must be in range. */
void cd_polygon_normals(const double *positions, int64_t vertex_count, int64_t face_count, const int64_t *face_start,
                        const int32_t *corners, double *normals);
#endif
