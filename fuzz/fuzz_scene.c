/* libFuzzer harness for scene files (src/cli/scene.c): scene_parse on the
 * buffer, then, for an accepted scene, scene_check_cage against a rest cage
 * of 64 vertices, the handle targets at frames in and outside the scene's
 * range, the group transforms and the output paths of every pattern.
 *
 * Findings besides sanitizer reports and crashes (abort()):
 *  - a refusal without a message or whose message does not start with the
 *    file name;
 *  - an accepted scene with inconsistent counts (no frames, no models, no
 *    groups, a group without vertices, handle list not matching the groups,
 *    keys not in increasing frame order);
 *  - an output path that is not NUL-terminated within its buffer. */
#include "cli/scene.h"
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CAGE_VERTICES 64

static void finding(const char *what, const char *detail)
{
    fprintf(stderr, "fuzz_scene: FINDING: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    abort();
}

static void check_scene(scene *sc)
{
    /* "cage" is optional (animate --autocage N makes one) */
    if (sc->frames < 1 || sc->model_count < 1 || sc->group_count < 1 || !sc->models)
        finding("accepted scene with missing parts", NULL);
    int32_t total = 0;
    for (int g = 0; g < sc->group_count; g++) {
        const scene_group *G = &sc->groups[g];
        if (G->vertex_count < 1 || !G->vertices) finding("accepted group without vertices", NULL);
        total += G->vertex_count;
        for (int k = 1; k < G->key_count; k++)
            if (!(G->keys[k].frame > G->keys[k - 1].frame)) finding("accepted keys out of frame order", NULL);
        for (int k = 0; k < G->key_count; k++)
            if (!isfinite(G->keys[k].frame)) finding("accepted non-finite key frame", NULL);
    }
    if (total != sc->handle_count) finding("handle list does not match the groups", NULL);
    for (int i = 0; i < sc->model_count; i++)
        if (!sc->models[i].name || (!sc->models[i].path && !sc->models[i].bind))
            finding("accepted model without name or file", NULL);

    /* output patterns */
    const char *pats[4] = {sc->out_pc2, sc->out_obj, sc->out_cage_obj, sc->out_cage_pc2};
    char buf[256];
    for (int i = 0; i < 4; i++) {
        if (!pats[i]) continue;
        for (int mi = 0; mi < sc->model_count && mi < 4; mi++) {
            static const int frames[] = {0, 1, 9999, 123456789, 999999999};
            for (size_t f = 0; f < sizeof frames / sizeof *frames; f++) {
                memset(buf, 'x', sizeof buf);
                int rc = scene_output_path(pats[i], "base/dir", sc->models[mi].name, frames[f], buf, sizeof buf);
                if (!memchr(buf, 0, sizeof buf) && rc == 0) finding("output path not terminated", pats[i]);
                char small[8];
                (void)scene_output_path(pats[i], "", sc->models[mi].name, frames[f], small, sizeof small);
            }
        }
    }

    /* against a cage: range and repeats, pivots, then targets at frames */
    double rest[3 * CAGE_VERTICES];
    for (int i = 0; i < CAGE_VERTICES; i++) {
        rest[3 * i] = cos(i * 0.7) * (1 + i % 3);
        rest[3 * i + 1] = sin(i * 1.3);
        rest[3 * i + 2] = (i % 5) * 0.25 - 0.5;
    }
    char err[1024];
    err[0] = 0;
    if (scene_check_cage(sc, rest, CAGE_VERTICES, err, sizeof err)) {
        if (!err[0]) finding("scene_check_cage refused without a message", NULL);
        return;
    }
    double *targets = malloc(sizeof(double) * 3 * (size_t)(sc->handle_count ? sc->handle_count : 1));
    if (!targets) abort();
    double frames[] = {sc->start,       sc->start + 0.5 * sc->frames, sc->start + sc->frames - 1.0, -1e9, 1e12,
                       sc->start - 0.25};
    for (size_t f = 0; f < sizeof frames / sizeof *frames; f++) scene_targets(sc, rest, frames[f], targets);
    for (int g = 0; g < sc->group_count; g++) {
        double t[3], R[9], s[3];
        scene_group_transform(&sc->groups[g], sc->start + 0.3, t, R, s);
    }
    free(targets);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const char name[] = "fuzz.json";
    scene sc;
    char err[2048];
    err[0] = 0;
    /* libFuzzer's buffer is exactly size bytes: ASan reports a read past it */
    int rc = scene_parse(name, "fuzzdir", (const char *)data, size, &sc, err, sizeof err);
    if (rc) {
        if (!err[0]) finding("refusal without a message", NULL);
        if (strncmp(err, name, sizeof name - 1) != 0) finding("refusal that does not name the file", err);
        return 0;
    }
    check_scene(&sc);
    scene_free(&sc);
    return 0;
}
