/* Handle-space bindings on the command line: `bind MODEL CAGE --handles
 * HANDLES.txt -o X.cgb` (the model's response to the handles, computed
 * streamed) and `apply X.cgb --handles TARGETS.txt -o OUT.obj`. */
#include "handle_cmds.h"
#include "handles.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

int cli_bind_handles(cd_context *ctx, const cli_options *o, const cd_cage *cage, const cd_mesh *model,
                     const char *model_path)
{
    if (o->solver.method != CD_METHOD_LAPLACIAN)
        return cli_usage_error("bind --handles: --method arap cannot make a handle-space binding: ARAP is not affine "
                               "in the handle targets (bind without --handles and deform per pose)");
    handle_set h;
    char err[1024];
    int rc = handles_read(o->handles_path, cd_cage_vertex_count(cage), &h, err, sizeof err);
    if (rc) {
        fprintf(stderr, "%s: %s\n", cli_program, err);
        return rc == 2 ? EXIT_RESOURCE : EXIT_INPUT;
    }
    int32_t n = cd_mesh_vertex_count(model);
    cli_note(o,
             "binding %d vertices to %d handles of a %d-vertex cage (handle space, streamed; the targets in %s "
             "are not used)\n",
             n, h.count, cd_cage_vertex_count(cage), o->handles_path);
    cd_handle_binding *hb = NULL;
    double t0 = cli_now();
    cd_status st = cd_bind_handles(ctx, cage, cd_mesh_vertices(model), n, h.index, h.count, &o->solver, &hb);
    double t1 = cli_now();
    if (st == CD_OK)
        st = cd_handle_binding_set_triangles(ctx, hb, cd_mesh_triangles(model), cd_mesh_triangle_count(model));
    int code = EXIT_OK;
    if (st != CD_OK) code = cli_report(ctx, st, "bind --handles");
    else {
        cli_note(o, "bind: %.3f s (%s responses: %d per vertex)\n", t1 - t0,
                 cd_handle_binding_separable(hb) ? "separable" : "general",
                 cd_handle_binding_separable(hb) ? h.count : 9 * h.count);
        cli_hold_signals();
        st = cd_handle_binding_save(ctx, hb, o->output);
        cli_release_signals();
        if (st != CD_OK) code = cli_report(ctx, st, NULL);
        else cli_note(o, "wrote %s (handle-space binding of %s)\n", o->output, model_path);
    }
    cd_handle_binding_destroy(hb);
    handles_free(&h);
    return code;
}

/* The model given with --model must be the bound one. */
static int check_model(const cd_handle_binding *hb, const cd_mesh *model, const char *model_path, const char *bind_path)
{
    int32_t n = cd_mesh_vertex_count(model);
    if (n != cd_handle_binding_point_count(hb)) {
        fprintf(stderr, "%s: %s has %d vertices but %s was bound with %lld: not the bound model\n", cli_program,
                model_path, n, bind_path, (long long)cd_handle_binding_point_count(hb));
        return EXIT_INPUT;
    }
    const double *mv = cd_mesh_vertices(model), *bv = cd_handle_binding_rest_points(hb);
    for (int32_t i = 0; i < 3 * n; i++)
        if (fabs(mv[i] - bv[i]) > 1e-6 * (fabs(bv[i]) + 1)) {
            fprintf(stderr, "%s: vertex %d of %s is not where it was when %s was bound: not the bound model\n",
                    cli_program, i / 3, model_path, bind_path);
            return EXIT_INPUT;
        }
    return EXIT_OK;
}

static int pose_and_write(cd_context *ctx, const cli_options *o, const cd_handle_binding *hb, const handle_set *h,
                          const cd_mesh *model)
{
    int64_t n = cd_handle_binding_point_count(hb);
    double *pos = malloc(sizeof(double) * 3 * (size_t)n);
    if (!pos) {
        fprintf(stderr, "%s: out of memory\n", cli_program);
        return EXIT_RESOURCE;
    }
    double t0 = cli_now();
    cd_status st = cd_handle_binding_pose(ctx, hb, h->index, h->target, h->count, pos, 3 * (size_t)n);
    double t1 = cli_now();
    if (st != CD_OK) {
        free(pos);
        char what[1200];
        snprintf(what, sizeof what, "%s", o->handles_path);
        return cli_report(ctx, st, what);
    }
    int64_t bad = cli_first_nonfinite(pos, 3 * (size_t)n);
    if (bad >= 0) {
        fprintf(stderr,
                "%s: %s: vertex %lld of the posed model is not finite (coordinate %c overflows): the targets "
                "are too far\n",
                cli_program, o->output, (long long)(bad / 3), "xyz"[bad % 3]);
        free(pos);
        return EXIT_INPUT;
    }
    cli_note(o, "pose from %d handle targets: %.2f ms\n", h->count, 1e3 * (t1 - t0));
    cli_hold_signals();
    if (model) st = cd_mesh_save_obj(ctx, model, pos, MESH_LEN(model), o->output);
    else {
        int64_t nt = 0;
        const int32_t *tris = cd_handle_binding_triangles(hb, &nt);
        st = cd_write_obj(ctx, o->output, pos, (int32_t)n, tris, (int32_t)nt);
    }
    cli_release_signals();
    free(pos);
    if (st != CD_OK) return cli_report(ctx, st, NULL);
    cli_note(o, "wrote %s\n", o->output);
    return EXIT_OK;
}

int cli_apply_handles(cd_context *ctx, const cli_options *o, const char *bind_path)
{
    cd_handle_binding *hb = NULL;
    cd_mesh *model = NULL;
    handle_set h = {0, NULL, NULL};
    char err[1024];
    int code = EXIT_OK;
    cd_status st = cd_handle_binding_load(ctx, bind_path, &hb);
    if (st != CD_OK) return cli_report(ctx, st, NULL);
    int rc = handles_read(o->handles_path, cd_handle_binding_cage_vertex_count(hb), &h, err, sizeof err);
    if (rc) {
        fprintf(stderr, "%s: %s\n", cli_program, err);
        code = rc == 2 ? EXIT_RESOURCE : EXIT_INPUT;
    }
    if (code == EXIT_OK && o->model_path) {
        st = cd_mesh_load_obj(ctx, o->model_path, &model);
        code = st != CD_OK ? cli_report(ctx, st, NULL) : check_model(hb, model, o->model_path, bind_path);
    }
    if (code == EXIT_OK) code = pose_and_write(ctx, o, hb, &h, model);
    cd_mesh_destroy(model);
    handles_free(&h);
    cd_handle_binding_destroy(hb);
    return code;
}

int cli_bind_kind(cd_context *ctx, const char *path, cd_bind_kind *kind)
{
    cd_status st = cd_bind_file_kind(ctx, path, kind);
    return st == CD_OK ? EXIT_OK : cli_report(ctx, st, NULL);
}
