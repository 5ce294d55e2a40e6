/* Scenes that name a handle-space bind file (bind --handles): the binding is
 * checked against the scene (cage, handle set in any order, solver) and its
 * responses become the model's affine fields, in the scene's handle order. */
#include "anim.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

static int same_solver(const cd_solver_options *a, const cd_solver_options *b)
{
    return a->method == b->method && a->laplacian == b->laplacian && a->exact == b->exact &&
           (a->exact || a->weight == b->weight);
}

/* The bound cage must be the scene's cage, the bound handles the scene's. */
static int check_handle_binding(anim *a, int i, const char *path)
{
    const anim_model *am = &a->models[i];
    const cd_handle_binding *hb = am->hb;
    const scene *sc = a->sc;
    const double *bc = cd_handle_binding_rest_cage(hb);
    if (cd_handle_binding_cage_vertex_count(hb) != a->m ||
        cd_handle_binding_cage_triangle_count(hb) != a->cm.triangle_count) {
        fprintf(stderr,
                "%s: %s: %s: %s was bound to a cage of %d vertices and %d triangles, the scene's has %d "
                "and %d\n",
                cli_program, sc->file, path, am->sm->bind, (int)cd_handle_binding_cage_vertex_count(hb),
                (int)cd_handle_binding_cage_triangle_count(hb), (int)a->m, a->cm.triangle_count);
        return EXIT_INPUT;
    }
    for (int32_t k = 0; k < 3 * a->m; k++)
        if (fabs(bc[k] - a->rest[k]) > 1e-9 * (fabs(a->rest[k]) + 1)) {
            fprintf(stderr, "%s: %s: %s: %s was bound to another cage (vertex %d is elsewhere)\n", cli_program,
                    sc->file, path, am->sm->bind, k / 3);
            return EXIT_INPUT;
        }
    int32_t nh = cd_handle_binding_handle_count(hb);
    const int32_t *bh = cd_handle_binding_handles(hb);
    for (int32_t s = 0; s < sc->handle_count; s++) {
        int found = 0;
        for (int32_t k = 0; k < nh && !found; k++) found = bh[k] == sc->handles[s];
        if (!found) {
            fprintf(stderr,
                    "%s: %s: %s: cage vertex %d is a handle of the scene (group \"%s\") but not of %s (%d "
                    "handles): bind again with the scene's handles\n",
                    cli_program, sc->file, path, sc->handles[s], sc->groups[sc->handle_group[s]].name, am->sm->bind,
                    nh);
            return EXIT_INPUT;
        }
    }
    if (nh != sc->handle_count) {
        fprintf(stderr, "%s: %s: %s: %s has %d handles, the scene %d: bind again with the scene's handles\n",
                cli_program, sc->file, path, am->sm->bind, nh, sc->handle_count);
        return EXIT_INPUT;
    }
    cd_solver_options bs;
    cd_handle_binding_solver(hb, &bs);
    if (!same_solver(&bs, &sc->solver)) {
        fprintf(stderr,
                "%s: %s: %s: %s was bound with another cage solver (%s Laplacian, %s): the scene's "
                "\"solver\" must match it\n",
                cli_program, sc->file, path, am->sm->bind, bs.laplacian == CD_LAPLACIAN_COTAN ? "cotan" : "uniform",
                bs.exact ? "exact" : "penalty");
        return EXIT_INPUT;
    }
    return EXIT_OK;
}

static int check_model(anim *a, int i, const char *path)
{
    const anim_model *am = &a->models[i];
    if (!am->mesh) return EXIT_OK;
    int32_t n = cd_mesh_vertex_count(am->mesh);
    const double *mv = cd_mesh_vertices(am->mesh), *bv = cd_handle_binding_rest_points(am->hb);
    if (n != cd_handle_binding_point_count(am->hb)) {
        fprintf(stderr, "%s: %s: %s: %s has %d vertices, %s was bound with %lld: not the bound model\n", cli_program,
                a->sc->file, path, am->sm->path, n, am->sm->bind, (long long)cd_handle_binding_point_count(am->hb));
        return EXIT_INPUT;
    }
    for (int64_t k = 0; k < 3 * (int64_t)n; k++)
        if (fabs(mv[k] - bv[k]) > 1e-6 * (fabs(bv[k]) + 1)) {
            fprintf(stderr,
                    "%s: %s: %s: vertex %lld of %s is not where it was when %s was bound: not the bound "
                    "model\n",
                    cli_program, a->sc->file, path, (long long)(k / 3), am->sm->path, am->sm->bind);
            return EXIT_INPUT;
        }
    return EXIT_OK;
}

int anim_load_handle_binding(anim *a, int i)
{
    anim_model *am = &a->models[i];
    char path[64];
    snprintf(path, sizeof path, "models[%d].bind", i);
    cd_status st = cd_handle_binding_load(a->ctx, am->sm->bind, &am->hb);
    if (st != CD_OK) {
        fprintf(stderr, "%s: %s: %s: %s\n", cli_program, a->sc->file, path, cd_last_error(a->ctx));
        return cli_exit_code(st);
    }
    int code = check_handle_binding(a, i, path);
    if (code == EXIT_OK) code = check_model(a, i, path);
    return code;
}

int anim_handle_fields(anim *a, anim_model *am, int separable)
{
    const cd_handle_binding *hb = am->hb;
    const scene *sc = a->sc;
    int32_t nh = sc->handle_count;
    const int32_t *bh = cd_handle_binding_handles(hb);
    int bsep = cd_handle_binding_separable(hb);
    if (separable && !bsep) return EXIT_INTERNAL; /* the caller asks for general fields then */
    int32_t bfields = bsep ? nh : 9 * nh;
    const double *base;
    const float *r = cd_handle_binding_responses(hb, &base);
    size_t n = (size_t)am->n, np = am->npad;
    int32_t *slot = malloc(sizeof(int32_t) * (size_t)nh); /* scene handle -> bound handle */
    if (!slot) return EXIT_RESOURCE;
    for (int32_t s = 0; s < nh; s++)
        for (int32_t k = 0; k < nh; k++)
            if (bh[k] == sc->handles[s]) slot[s] = k;
    for (size_t p = 0; p < n; p++) {
        const float *rp = r + p * (size_t)bfields;
        for (int c = 0; c < 3; c++) am->base[(size_t)c * np + p] = (float)base[3 * p + (size_t)c];
        for (int32_t s = 0; s < nh; s++) {
            int32_t k = slot[s];
            if (separable) {
                am->resp[(size_t)s * np + p] = rp[k];
                continue;
            }
            for (int j = 0; j < 3; j++) /* handle coordinate 3 s + j moves coordinate c */
                for (int c = 0; c < 3; c++)
                    am->resp[((size_t)(3 * s + j) * 3 + (size_t)c) * np + p] =
                        bsep ? (j == c ? rp[k] : 0.0f) : rp[(size_t)(3 * k + j) * 3 + (size_t)c];
        }
    }
    free(slot);
    return EXIT_OK;
}
