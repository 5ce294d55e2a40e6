/* animate's outputs checked before anything is written (scene_outputs.c). */
#ifndef CD_CLI_SCENE_OUTPUTS_H
#define CD_CLI_SCENE_OUTPUTS_H
#include "scene.h"
#include <stddef.h>

/* Outputs of frames first..last under base (see scene_output_path).
 * Returns 0; 1 (the scene's outputs collide with each other or with an
 * input, or the first frame cannot start a PC2), or 2 (an output cannot be
 * written there: a directory, a dangling link; or out of memory), message
 * in err. */
int scene_check_outputs(const scene *sc, const char *scene_path, const char *base, int first, int last, char *err,
                        size_t err_size);
#endif
