/* Scene files for `cagedeform animate` / `render`: JSON (cJSON) parsing,
 * validation with JSON paths in every message, and keyframe evaluation.
 * Schema: docs/formats.md "Scene files".  This file depends on nothing but cJSON and
 * libc (the unit tests include scene.c directly). */
#ifndef CD_CLI_SCENE_H
#define CD_CLI_SCENE_H
#include "cagedeform.h"
#include <stddef.h>
#include <stdint.h>

enum { SCENE_LINEAR = 0, SCENE_SMOOTH = 1, SCENE_STEP = 2 };
enum { SCENE_ROT_NONE = 0, SCENE_ROT_AXIS = 1, SCENE_ROT_EULER = 2 };

typedef struct scene_key {
    double frame;
    int has_translate, has_rotate, has_scale;
    double translate[3];
    double axis[3], angle; /* SCENE_ROT_AXIS: unit axis, angle in degrees */
    double euler[3];       /* SCENE_ROT_EULER: degrees about x, y, z */
    double scale[3];
} scene_key;

typedef struct scene_group {
    char *name;
    int32_t *vertices;
    int32_t vertex_count;
    int has_pivot;
    double pivot[3];     /* given, or the rest centroid after scene_check_cage */
    int interpolation;   /* SCENE_LINEAR, SCENE_SMOOTH, SCENE_STEP */
    int rotate_form;     /* SCENE_ROT_* used by the keys of this group */
    char euler_order[4]; /* "xyz" ...: applied first to last, about the world axes */
    scene_key *keys;
    int key_count;
    /* keys that give each channel (indices into keys, in frame order) */
    int *translate_keys, *rotate_keys, *scale_keys;
    int translate_count, rotate_count, scale_count;
} scene_group;

typedef struct scene_model {
    char *name;
    char *path; /* resolved against the scene's directory; NULL if only a bind file */
    char *bind; /* resolved; NULL: bind when the scene runs */
} scene_model;

typedef struct scene {
    char *file; /* the scene file name as given (messages) */
    char *dir;  /* its directory ("." if none) */
    double fps;
    int start, frames; /* frames start .. start + frames - 1 */
    char *cage;
    scene_model *models;
    int model_count;
    cd_solver_options solver;
    scene_group *groups;
    int group_count;
    /* output patterns as written in the file (resolved by scene_output_path) */
    char *out_pc2, *out_obj, *out_cage_obj, *out_cage_pc2;
    /* all handle vertices, group by group in the listed order */
    int32_t *handles;
    int32_t handle_count;
    int32_t *handle_group; /* group of each handle */
} scene;

/* Reads and validates a scene file: syntax (line:column), unknown keys,
 * types and ranges.  Messages: "FILE: JSON.PATH: what".  Returns 0 or
 * 1 (bad scene) / 2 (the file cannot be read), message in err. */
int scene_load(const char *path, scene *out, char *err, size_t err_size);
/* Same from text; dir is where relative paths start. */
int scene_parse(const char *name, const char *dir, const char *text, size_t len, scene *out, char *err,
                size_t err_size);
/* Checks the group vertices against the cage (range, repeats) and fills
 * default pivots (rest centroids).  Returns 0 or 1 with a message. */
int scene_check_cage(scene *sc, const double *rest_cage, int32_t cage_vertex_count, char *err, size_t err_size);
/* Checks that every input file of the scene can be read.  Returns 0 or 1. */
int scene_check_files(const scene *sc, char *err, size_t err_size);
void scene_free(scene *sc);

/* The handle targets (handle_count x 3) at a frame (any real number):
 * per group, target = pivot + T + R (S * (rest - pivot)). */
void scene_targets(const scene *sc, const double *rest_cage, double frame, double *targets);
/* The transform of a group at a frame: translate t, rotation matrix R (row
 * major), scale s. */
void scene_group_transform(const scene_group *g, double frame, double t[3], double R[9], double s[3]);

/* Expands an output pattern: "{model}" the model name, "{frame}" the frame
 * number zero-padded to 4 digits, "{frame:N}" to N digits; relative
 * results are put under base (the scene's directory or -o DIR).  Returns
 * 0, or 1 if the result does not fit. */
int scene_output_path(const char *pattern, const char *base, const char *model, int frame, char *buf, size_t buf_size);

/* Commands (animate.c) */
int cmd_animate(int argc, char **argv);
int cmd_render(int argc, char **argv);
int cmd_pc2_merge(int argc, char **argv);
int cmd_pc2_info(int argc, char **argv);
/* Rotation matrices (row-major 3x3) of the scene's two rotation forms. */
void scene_axis_angle_matrix(const double axis[3], double degrees, double R[9]);
void scene_euler_matrix(const double e[3], const char *order, double R[9]);
#endif
