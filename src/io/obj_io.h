/* OBJ reading: the C interface of obj_io.cpp (the project's only C++ unit).
 *
 * The file is read whole, checked by a strict line scan (every refusal names
 * the file, the line and the element), then parsed by tinyobjloader for the
 * polygon structure; the two are cross-checked corner by corner.  Numbers
 * come from the scan (correctly rounded, like strtod in the C locale), since
 * tinyobjloader's own number parser is off by an ulp for about half of all
 * values.  Nothing of the .mtl file is needed or read. */
#ifndef CD_OBJ_IO_H
#define CD_OBJ_IO_H

#include "cagedeform.h"
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* A maximal run of consecutive polygons with the same object, group,
 * material and smoothing group.  Names are indices into cd_obj_data.names
 * (-1: no such statement before the run). */
typedef struct cd_obj_run {
    int64_t first_face; /* first polygon of the run */
    int32_t object;     /* text after 'o' */
    int32_t group;      /* text after 'g' (several names stay one text) */
    int32_t material;   /* text after 'usemtl' */
    uint32_t smoothing; /* smoothing group from tinyobjloader; 0 = off */
} cd_obj_run;

typedef struct cd_obj_data {
    int32_t vertex_count;
    double *positions; /* 3 per vertex, in file order */
    int32_t texcoord_count;
    int32_t texcoord_dims; /* most values on a vt line (1..3), 0 if none */
    double *texcoords;     /* 3 per vt line (missing values 0); NULL if none */
    int32_t normal_count;  /* vn lines of the file (their values are not kept) */

    int64_t face_count;  /* polygons, in file order */
    int64_t *face_start; /* face_count + 1 offsets into the corner arrays */
    int64_t corner_count;
    int32_t *corner_vertex;   /* 0-based position index of each corner */
    int32_t *corner_texcoord; /* 0-based vt index or -1; NULL if no corner has one */
    int32_t *corner_normal;   /* 0-based vn index or -1; NULL if no corner has one */

    int32_t triangle_count;
    int32_t *triangles; /* fan (p0, pk, pk+1) of every polygon, in order */

    int32_t run_count;
    cd_obj_run *runs; /* sorted by first_face; runs[0].first_face == 0 */
    int32_t name_count;
    char **names; /* NUL-terminated texts (all in one allocation) */
    int32_t mtllib_count;
    int32_t *mtllibs; /* names index of the text of each mtllib line */
} cd_obj_data;

/* Reads and validates an OBJ file.  On failure *out is NULL, a message
 * ("PATH: line N: ...") is written to err and the status is CD_ERR_IO
 * (cannot read), CD_ERR_INPUT (bad content), CD_ERR_MEMORY or
 * CD_ERR_INTERNAL.  Never throws. */
cd_status cd_obj_read(const char *path, cd_obj_data **out, char *err, size_t err_size);

/* Frees everything cd_obj_read made (NULL is accepted). */
void cd_obj_free(cd_obj_data *data);

#ifdef __cplusplus
}
#endif
#endif /* CD_OBJ_IO_H */
