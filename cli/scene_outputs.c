/* animate's outputs, checked before anything is written (outputs.h): every
 * model's point cache and every frame's OBJ over the whole frame range,
 * compared with each other and with the scene's inputs; the first frame
 * checked against PC2's float start frame. */
#include "scene_outputs.h"
#include "outputs.h"
#include "pc2.h"
#include <limits.h>
#include <stdio.h>
#include <string.h>

static int add_output(cli_paths *p, const char *label, const scene *sc, const char *pattern, const char *base,
                      const char *model, int frame, int fifo_ok, char *err, size_t n)
{
    char path[4096];
    if (scene_output_path(pattern, base, model, frame == INT_MIN ? 0 : frame, path, sizeof path)) {
        snprintf(err, n, "%s: %s: \"%.200s\" makes a path longer than %zu bytes", sc->file, label, pattern,
                 sizeof path - 1);
        return 1;
    }
    return cli_paths_output(p, label, path, frame, fifo_ok, err, n);
}

int scene_check_outputs(const scene *sc, const char *scene_path, const char *base, int first, int last, char *err,
                        size_t n)
{
    cli_paths p;
    cli_paths_init(&p);
    int rc = 0;
    if (cli_paths_input(&p, "the scene file", scene_path) || cli_paths_input(&p, "cage", sc->cage)) rc = 2;
    for (int i = 0; i < sc->model_count && !rc; i++)
        if (cli_paths_input(&p, "models[].path", sc->models[i].path) ||
            cli_paths_input(&p, "models[].bind", sc->models[i].bind))
            rc = 2;
    if (rc) snprintf(err, n, "out of memory");
    for (int i = 0; i < sc->model_count && !rc; i++) {
        const char *name = sc->models[i].name;
        if (sc->out_pc2 && add_output(&p, "outputs.pc2", sc, sc->out_pc2, base, name, INT_MIN, 0, err, n)) rc = 2;
        for (int f = first; sc->out_obj && f <= last && !rc; f++)
            if (add_output(&p, "outputs.obj", sc, sc->out_obj, base, name, f, 1, err, n)) rc = 2;
    }
    for (int f = first; sc->out_cage_obj && f <= last && !rc; f++)
        if (add_output(&p, "outputs.cage_obj", sc, sc->out_cage_obj, base, NULL, f, 1, err, n)) rc = 2;
    if (!rc && sc->out_cage_pc2 &&
        add_output(&p, "outputs.cage_pc2", sc, sc->out_cage_pc2, base, NULL, INT_MIN, 0, err, n))
        rc = 2;
    if (!rc && cli_paths_check(&p, err, n)) rc = 1;
    cli_paths_free(&p);
    if (!rc && (sc->out_pc2 || sc->out_cage_pc2) && pc2_start_frame_error(first, err, n)) rc = 1;
    return rc;
}
