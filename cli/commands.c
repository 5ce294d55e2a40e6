/* bind, apply, deform, cage, devices and check. */
#include "common.h"
#include "outputs.h"
#include "autocage_cmd.h"
#include "handle_cmds.h"
#include "handles.h"
#include "streamed.h"
#include "timings.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define NEED_POSITIONAL(n, usage)                                       \
    do {                                                                \
        if (npos != (n)) return cli_usage_error("expected: %s", usage); \
    } while (0)

static int finish(cd_context *ctx, int code)
{
    cd_context_destroy(ctx);
    return code;
}

int cmd_devices(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    int count = 0;
    size_t need = 0;
    cd_context *ctx = NULL;
    if (cd_context_create(NULL, &ctx, NULL, 0) != CD_OK) {
        fprintf(stderr, "%s: out of memory\n", cli_program);
        return EXIT_RESOURCE;
    }
    cd_status st = cd_list_devices(ctx, NULL, 0, &need, &count); /* the size first: any number of devices fits */
    char *buf = st == CD_OK ? malloc(need) : NULL;
    if (st == CD_OK && !buf) st = CD_ERR_MEMORY;
    if (st == CD_OK) st = cd_list_devices(ctx, buf, need, NULL, &count);
    if (st != CD_OK) {
        fprintf(stderr, "%s: listing OpenCL devices failed: %s\n", cli_program, cd_last_error(ctx));
        free(buf);
        cd_context_destroy(ctx);
        return EXIT_RESOURCE;
    }
    if (count == 0)
        printf("no OpenCL devices (install an ICD such as pocl-opencl-icd; --backend reference needs none)\n");
    else fputs(buf, stdout);
    free(buf);
    cd_context_destroy(ctx);
    return EXIT_OK;
}

/* Runs the cage solver for a handle file; out receives the deformed cage. */
static cd_status solve_cage(cd_context *ctx, const cli_options *o, const cd_cage *cage, const char *handles_path,
                            double *out, int *exit_code)
{
    handle_set h;
    char err[1024];
    int rc = handles_read(handles_path, cd_cage_vertex_count(cage), &h, err, sizeof err);
    if (rc) {
        fprintf(stderr, "%s: %s\n", cli_program, err);
        *exit_code = rc == 2 ? EXIT_RESOURCE : EXIT_INPUT;
        return rc == 2 ? CD_ERR_IO : CD_ERR_INPUT;
    }
    cd_solver *solver = NULL;
    double t0 = cli_now();
    cd_status st = cd_solver_create(ctx, cage, h.index, h.count, &o->solver, &solver);
    double t1 = cli_now();
    if (st == CD_OK)
        st = cd_solver_solve(ctx, solver, h.target, TARGETS_LEN(solver), out, 3 * (size_t)cd_cage_vertex_count(cage));
    double t2 = cli_now();
    if (st != CD_OK) *exit_code = cli_report(ctx, st, handles_path);
    else
        cli_note(o, "cage solve: %d handles, factorisation %.2f ms, solve %.2f ms%s\n", h.count, 1e3 * (t1 - t0),
                 1e3 * (t2 - t1), o->solver.method == CD_METHOD_ARAP ? " (ARAP)" : "");
    cd_solver_destroy(solver);
    handles_free(&h);
    return st;
}

int cmd_cage(int argc, char **argv)
{
    cli_options o;
    int npos;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    NEED_POSITIONAL(2, "cagedeform cage CAGE.obj HANDLES.txt -o DEFORMED_CAGE.obj");
    if (!o.output) return cli_usage_error("cage: -o DEFORMED_CAGE.obj is required");
    {
        const char *in[] = {"the cage", argv[0], "the handle file", argv[1], NULL}, *out[] = {"-o", o.output, NULL};
        int c = cli_check_command_files("cage", in, out);
        if (c) return c;
    }
    cd_context *ctx;
    if (cli_context(&o, &ctx) != CD_OK) return EXIT_USAGE;
    cli_mesh cm;
    cd_status st = cli_load_cage_mesh(ctx, argv[0], o.weld, NULL, &cm);
    if (st != CD_OK) return finish(ctx, cli_report(ctx, st, NULL));
    cd_cage *cage = NULL;
    st = cli_make_cage(ctx, &o, argv[0], &cm, &cage);
    int code = cli_exit_code(st);
    double *out = NULL;
    if (st == CD_OK) {
        out = malloc(sizeof(double) * 3 * (size_t)cd_cage_vertex_count(cage));
        if (!out) code = EXIT_RESOURCE;
        else if (solve_cage(ctx, &o, cage, argv[1], out, &code) == CD_OK) {
            cli_hold_signals();
            st = cd_write_obj(ctx, o.output, out, cd_cage_vertex_count(cage), cd_cage_triangles(cage),
                              cd_cage_triangle_count(cage));
            cli_release_signals();
            code = st == CD_OK ? EXIT_OK : cli_report(ctx, st, NULL);
            if (st == CD_OK) cli_note(&o, "wrote %s\n", o.output);
        }
    }
    free(out);
    cd_cage_destroy(cage);
    cli_mesh_free(&cm);
    return finish(ctx, code);
}

/* A failed bind's report, naming the model (the library's messages count
 * its points from 0). */
static int report_bind(cd_context *ctx, cd_status st, const char *model_path)
{
    char what[4200];
    snprintf(what, sizeof what, "bind %.4096s", model_path);
    return cli_report(ctx, st, what);
}

/* bind's weights, bound and written tile by tile (cd_bind_save_streamed):
 * the file of a dense bind and save, never the weight matrix in memory. */
static int bind_to_file(cd_context *ctx, cli_options *o, const cd_cage *cage, const cd_mesh *model,
                        const char *model_path, cli_timings *tm)
{
    const int64_t n = cd_mesh_vertex_count(model);
    cli_note(o, "binding %lld vertices to %lld cage vertices (%lld triangles): %.1f MiB of weights, written as bound\n",
             (long long)n, (long long)cd_cage_vertex_count(cage), (long long)cd_cage_triangle_count(cage),
             cd_binding_bytes(n, cd_cage_vertex_count(cage), o->ctx.precision) / 1048576.0);
    cd_bind_save_report rep = {.struct_size = sizeof rep};
    struct sigaction old[3];
    cli_catch_interrupts(o, old);
    cd_status st = cd_bind_save_streamed(ctx, cage, cd_mesh_vertices(model), n, cd_mesh_triangles(model),
                                         cd_mesh_triangle_count(model), o->output, &rep);
    cli_release_interrupts(old);
    o->interrupted = NULL;
    if (st == CD_ERR_CANCELLED) return cli_report(ctx, st, "interrupted, nothing written");
    if (st != CD_OK) return report_bind(ctx, st, model_path);
    tm->bind = rep.timings;
    tm->has_bind = 1;
    tm->points = n;
    tm->outside = rep.outside_seconds;
    tm->outside_count = rep.outside_count;
    tm->outside_winding = rep.winding_points;
    tm->write = rep.write_seconds;
    if (rep.outside_count > 0)
        fprintf(stderr,
                "%s: warning: %lld of %lld vertices of %s lie outside the cage; their coordinates are "
                "still defined (they follow the cage more loosely)\n",
                cli_program, (long long)rep.outside_count, (long long)n, model_path);
    cli_note(o, "wrote %s (%.1f MiB)\n", o->output, rep.file_bytes / 1048576.0);
    cli_timings_report(o, tm);
    return EXIT_OK;
}

int cmd_bind(int argc, char **argv)
{
    cli_options o;
    int npos;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    NEED_POSITIONAL(2, "cagedeform bind MODEL.obj CAGE.obj -o MODEL.cgb [--handles HANDLES.txt]");
    if (!o.output) return cli_usage_error("bind: -o MODEL.cgb is required");
    {
        const char *in[] = {"the model", argv[0], "the cage", argv[1], "the handle file", o.handles_path, NULL},
                   *out[] = {"-o", o.output, NULL};
        int c = cli_check_command_files("bind", in, out);
        if (c) return c;
    }
    cli_timings tm;
    cli_timings_start(&tm);
    double mark = tm.start;
    cd_context *ctx;
    if (cli_context(&o, &ctx) != CD_OK) return EXIT_USAGE;
    cd_mesh *model = NULL;
    cli_mesh cm = {0};
    cd_cage *cage = NULL;
    int code;
    cd_status st = cd_mesh_load_obj(ctx, argv[0], &model);
    if (st != CD_OK) {
        code = cli_report(ctx, st, NULL);
        goto out;
    }
    st = cli_load_cage_mesh(ctx, argv[1], o.weld, NULL, &cm);
    if (st != CD_OK) {
        code = cli_report(ctx, st, NULL);
        goto out;
    }
    tm.read = cli_lap(&mark);
    st = cli_make_cage(ctx, &o, argv[1], &cm, &cage);
    if (st != CD_OK) {
        code = cli_exit_code(st);
        goto out;
    }
    tm.checks = cli_lap(&mark);
    if (o.handles_path) {
        code = cli_bind_handles(ctx, &o, cage, model, argv[0]);
        goto out;
    }
    code = bind_to_file(ctx, &o, cage, model, argv[0], &tm);
out:
    cd_cage_destroy(cage);
    cli_mesh_free(&cm);
    cd_mesh_destroy(model);
    return finish(ctx, code);
}

/* Evaluates and writes: through the model mesh if given (keeps its
 * attributes), else the binding's own triangles. */
static int evaluate_and_write(cd_context *ctx, const cli_options *o, const cd_binding *b, const double *cage,
                              const cd_mesh *model, cli_timings *tm)
{
    int64_t n = cd_binding_point_count(b);
    double *pos = malloc(sizeof(double) * 3 * (size_t)n);
    if (!pos) {
        fprintf(stderr, "%s: out of memory\n", cli_program);
        return EXIT_RESOURCE;
    }
    double t0 = cli_now();
    cd_status st = cd_evaluate(ctx, b, cage, CAGE_LEN(b), pos, 3 * (size_t)n);
    double t1 = cli_now();
    if (st != CD_OK) {
        free(pos);
        return cli_report(ctx, st, "evaluate");
    }
    int64_t bad = cli_first_nonfinite(pos, 3 * (size_t)n);
    if (bad >= 0) {
        fprintf(stderr,
                "%s: %s: vertex %lld of the deformed model is not finite (coordinate %c overflows%s): the "
                "deformed cage is too large\n",
                cli_program, o->output, (long long)(bad / 3), "xyz"[bad % 3],
                o -> ctx.backend == CD_BACKEND_REFERENCE ? "" : " float, the OpenCL backend's precision");
        free(pos);
        return EXIT_INPUT;
    }
    tm->interpolation = t1 - t0;
    tm->has_interpolation = 1;
    cli_hold_signals();
    if (model) st = cd_mesh_save_obj(ctx, model, pos, MESH_LEN(model), o->output);
    else {
        int64_t nt = 0;
        const int32_t *tris = cd_binding_triangles(b, &nt);
        st = cd_write_obj(ctx, o->output, pos, (int32_t)n, tris, (int32_t)nt);
    }
    cli_release_signals();
    free(pos);
    if (st != CD_OK) return cli_report(ctx, st, NULL);
    tm->write = cli_now() - t1;
    cli_note(o, "wrote %s\n", o->output);
    cli_timings_report(o, tm);
    return EXIT_OK;
}

/* deform without the weight matrix: streamed positions, then the mesh. */
static int stream_and_write(cd_context *ctx, const cli_options *o, const cd_cage *cage, const cd_mesh *model,
                            const char *model_path, const double *deformed)
{
    int32_t n = cd_mesh_vertex_count(model);
    double *pos = malloc(sizeof(double) * 3 * (size_t)(n ? n : 1));
    if (!pos) {
        fprintf(stderr, "%s: out of memory\n", cli_program);
        return EXIT_RESOURCE;
    }
    cd_status st = cli_stream_deform(ctx, o, cage, model, model_path, deformed, pos);
    if (st != CD_OK) {
        free(pos);
        return cli_report(ctx, st, "streamed evaluation");
    }
    int64_t bad = cli_first_nonfinite(pos, 3 * (size_t)n);
    if (bad >= 0) {
        fprintf(stderr,
                "%s: %s: vertex %lld of the deformed model is not finite (coordinate %c overflows): the "
                "deformed cage is too large\n",
                cli_program, o->output, (long long)(bad / 3), "xyz"[bad % 3]);
        free(pos);
        return EXIT_INPUT;
    }
    double t1 = cli_now();
    cli_hold_signals();
    st = cd_mesh_save_obj(ctx, model, pos, MESH_LEN(model), o->output);
    cli_release_signals();
    free(pos);
    if (st != CD_OK) return cli_report(ctx, st, NULL);
    cli_note(o, "wrote %s (%.2f s to write)\n", o->output, cli_now() - t1);
    return EXIT_OK;
}

/* Loads a deformed cage and checks it against the binding's cage; returns
 * an exit code (messages printed). */
static int load_deformed(cd_context *ctx, const cli_options *o, const char *path, const cli_mesh *rest,
                         const cd_binding *b, cli_mesh *out)
{
    cd_status st = cli_load_cage_mesh(ctx, path, o->weld, rest, out);
    if (st != CD_OK) return cli_report(ctx, st, NULL);
    st = cd_binding_check_cage(ctx, b, out->vertices, out->vertex_count, out->triangles, out->triangle_count);
    if (st != CD_OK) {
        char msg[2300];
        snprintf(msg, sizeof msg, "deformed cage %s does not match the bound cage: %s", path, cd_last_error(ctx));
        fprintf(stderr, "%s: %s\n", cli_program, msg);
        cli_mesh_free(out);
        return cli_exit_code(st);
    }
    return EXIT_OK;
}

/* 1 if a cage solver option differs from its default (given on the command line). */
static int solver_options_given(const cli_options *o)
{
    cd_solver_options d;
    cd_solver_options_init(&d);
    return o->solver.method != d.method || o->solver.laplacian != d.laplacian || o->solver.weight != d.weight ||
           o->solver.exact != d.exact;
}

int cmd_apply(int argc, char **argv)
{
    cli_options o;
    int npos;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    const char *usage = "cagedeform apply MODEL.cgb DEFORMED_CAGE.obj -o OUT.obj [--model MODEL.obj]\n"
                        "      or: cagedeform apply HANDLES.cgb --handles TARGETS.txt -o OUT.obj [--model MODEL.obj]";
    NEED_POSITIONAL(o.handles_path ? 1 : 2, usage);
    if (!o.output) return cli_usage_error("apply: -o OUT.obj is required");
    if (o.handles_path && solver_options_given(&o))
        return cli_usage_error("apply --handles: the cage solver (--method, --laplacian, --weight, --exact) was fixed "
                               "when %s was bound",
                               argv[0]);
    {
        const char *in[] = {"the bind file",
                            argv[0],
                            o.handles_path ? "the targets" : "the deformed cage",
                            o.handles_path ? o.handles_path : argv[1],
                            "--model",
                            o.model_path,
                            NULL};
        const char *out[] = {"-o", o.output, NULL};
        int c = cli_check_command_files("apply", in, out);
        if (c) return c;
    }
    cli_timings tm;
    cli_timings_start(&tm);
    double mark = tm.start;
    cd_context *ctx;
    if (cli_context(&o, &ctx) != CD_OK) return EXIT_USAGE;
    cd_bind_kind kind;
    int kind_code = cli_bind_kind(ctx, argv[0], &kind);
    if (kind_code != EXIT_OK) return finish(ctx, kind_code);
    if (kind == CD_BIND_KIND_HANDLES && !o.handles_path) {
        fprintf(stderr,
                "%s: %s is a handle-space binding (bind --handles): pose it with --handles TARGETS.txt, "
                "not a deformed cage\n",
                cli_program, argv[0]);
        return finish(ctx, EXIT_USAGE);
    }
    if (kind == CD_BIND_KIND_WEIGHTS && o.handles_path) {
        fprintf(stderr,
                "%s: %s holds weights, not handle responses: give a deformed cage (or bind with --handles "
                "for posing from targets; deform --handles solves the cage from targets)\n",
                cli_program, argv[0]);
        return finish(ctx, EXIT_USAGE);
    }
    if (o.handles_path) return finish(ctx, cli_apply_handles(ctx, &o, argv[0]));
    cd_binding *b = NULL;
    cd_mesh *model = NULL;
    cli_mesh dm = {0};
    int code;
    cd_status st = cd_binding_load(ctx, argv[0], &b);
    if (st != CD_OK) {
        code = cli_report(ctx, st, NULL);
        goto out;
    }
    if (o.model_path) {
        st = cd_mesh_load_obj(ctx, o.model_path, &model);
        if (st != CD_OK) {
            code = cli_report(ctx, st, NULL);
            goto out;
        }
        int32_t n = cd_mesh_vertex_count(model);
        if (n != cd_binding_point_count(b)) {
            fprintf(stderr, "%s: %s has %d vertices but %s was bound with %lld: not the bound model\n", cli_program,
                    o.model_path, n, argv[0], (long long)cd_binding_point_count(b));
            code = EXIT_INPUT;
            goto out;
        }
        const double *mv = cd_mesh_vertices(model), *bv = cd_binding_rest_points(b);
        for (int32_t i = 0; i < 3 * n; i++)
            if (fabs(mv[i] - bv[i]) > 1e-6 * (fabs(bv[i]) + 1)) {
                fprintf(stderr, "%s: vertex %d of %s is not where it was when %s was bound: not the bound model\n",
                        cli_program, i / 3, o.model_path, argv[0]);
                code = EXIT_INPUT;
                goto out;
            }
    }
    code = load_deformed(ctx, &o, argv[1], NULL, b, &dm);
    if (code != EXIT_OK) goto out;
    tm.read = cli_lap(&mark); /* with the checks of the model and deformed cage against the binding */
    char device[1024];
    st = cd_device_name(ctx, device, sizeof device, NULL); /* sets the device up: timed apart from the interpolation */
    if (st != CD_OK) {
        code = cli_report(ctx, st, NULL);
        goto out;
    }
    tm.device = cli_lap(&mark);
    tm.interpolation_builds = o.ctx.backend == CD_BACKEND_OPENCL;
    code = evaluate_and_write(ctx, &o, b, dm.vertices, model, &tm);
out:
    cli_mesh_free(&dm);
    cd_mesh_destroy(model);
    cd_binding_destroy(b);
    return finish(ctx, code);
}

int cmd_deform(int argc, char **argv)
{
    cli_options o;
    int npos;
    cli_autocage_args ac; /* --autocage N: the cage is made from the model (autocage_cmd.c) */
    if (cli_autocage_take_options(&argc, argv, &ac, 1) < 0) return EXIT_USAGE;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    char *with_autocage[3] = {argv[0], "(autocage)", npos > 1 ? argv[1] : NULL};
    if (ac.autocage && npos >= 1 && npos <= 2) {
        argv = with_autocage;
        npos++;
    }
    if (o.handles_path ? npos != 2 : npos != 3)
        return cli_usage_error("expected: cagedeform deform MODEL.obj CAGE.obj DEFORMED_CAGE.obj -o OUT.obj\n"
                               "      or: cagedeform deform MODEL.obj CAGE.obj --handles HANDLES.txt -o OUT.obj\n"
                               "      (--autocage N [--autocage-output CAGE.obj] in place of CAGE.obj)");
    if (!o.output) return cli_usage_error("deform: -o OUT.obj is required");
    {
        const char *in[] = {"the model",
                            argv[0],
                            "the cage",
                            ac.autocage ? NULL : argv[1],
                            o.handles_path ? "the handle file" : "the deformed cage",
                            o.handles_path ? o.handles_path : argv[2],
                            NULL};
        const char *out[] = {"-o", o.output, "--autocage-output", ac.cage_output, NULL};
        int c = cli_check_command_files("deform", in, out);
        if (c) return c;
    }
    cli_timings tm;
    cli_timings_start(&tm);
    double mark = tm.start;
    cd_context *ctx;
    if (cli_context(&o, &ctx) != CD_OK) return EXIT_USAGE;
    cd_mesh *model = NULL;
    cli_mesh cm = {0}, dm = {0};
    cd_cage *cage = NULL;
    cd_binding *b = NULL;
    double *solved = NULL;
    int code;
    cd_status st = cd_mesh_load_obj(ctx, argv[0], &model);
    if (st != CD_OK) {
        code = cli_report(ctx, st, NULL);
        goto out;
    }
    tm.read = cli_lap(&mark);
    st = ac.autocage ? cli_autocage_make(ctx, &o, model, argv[0], &ac, &cm)
                     : cli_load_cage_mesh(ctx, argv[1], o.weld, NULL, &cm);
    if (st != CD_OK) {
        code = cli_report(ctx, st, NULL);
        goto out;
    }
    *(ac.autocage ? &tm.autocage : &tm.read) += cli_lap(&mark);
    st = cli_make_cage(ctx, &o, argv[1], &cm, &cage);
    if (st != CD_OK) {
        code = cli_exit_code(st);
        goto out;
    }
    tm.checks = cli_lap(&mark);
    const double *deformed;
    if (o.handles_path) {
        solved = malloc(sizeof(double) * 3 * (size_t)cd_cage_vertex_count(cage));
        if (!solved) {
            code = EXIT_RESOURCE;
            goto out;
        }
        if (solve_cage(ctx, &o, cage, o.handles_path, solved, &code) != CD_OK) goto out;
        tm.solve = cli_lap(&mark);
        deformed = solved;
    } else {
        /* check the deformed cage before the (long) bind */
        st = cli_load_cage_mesh(ctx, argv[2], o.weld, &cm, &dm);
        if (st != CD_OK) {
            code = cli_report(ctx, st, NULL);
            goto out;
        }
        if (dm.vertex_count != cm.vertex_count || dm.triangle_count != cm.triangle_count ||
            memcmp(dm.triangles, cm.triangles, sizeof(int32_t) * 3 * (size_t)cm.triangle_count)) {
            fprintf(stderr, "%s: deformed cage %s does not match cage %s: ", cli_program, argv[2], argv[1]);
            if (dm.vertex_count != cm.vertex_count)
                fprintf(stderr, "%d vertices instead of %d\n", dm.vertex_count, cm.vertex_count);
            else if (dm.triangle_count != cm.triangle_count)
                fprintf(stderr, "%d triangles instead of %d\n", dm.triangle_count, cm.triangle_count);
            else {
                int32_t t = 0;
                while (!memcmp(dm.triangles + 3 * t, cm.triangles + 3 * t, sizeof(int32_t) * 3)) t++;
                fprintf(stderr, "triangle %d differs\n", t + 1);
            }
            code = EXIT_INPUT;
            goto out;
        }
        deformed = dm.vertices;
        tm.read += cli_lap(&mark);
    }
    uint64_t dense = cd_binding_bytes(cd_mesh_vertex_count(model), cd_cage_vertex_count(cage), o.ctx.precision);
    if (cli_use_streaming(&o, ctx, "deform", dense)) {
        code = stream_and_write(ctx, &o, cage, model, argv[0], deformed);
        goto out;
    }
    st = cli_bind_model_timed(ctx, &o, cage, model, argv[0], &b, &tm);
    if (st != CD_OK) {
        code = report_bind(ctx, st, argv[0]);
        goto out;
    }
    code = evaluate_and_write(ctx, &o, b, deformed, model, &tm);
out:
    free(solved);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cli_mesh_free(&cm);
    cli_mesh_free(&dm);
    cd_mesh_destroy(model);
    return finish(ctx, code);
}

int cmd_check(int argc, char **argv)
{
    cli_options o;
    int npos;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    if (npos < 1 || npos > 2) return cli_usage_error("expected: cagedeform check CAGE.obj [MODEL.obj]");
    cd_context *ctx;
    if (cli_context(&o, &ctx) != CD_OK) return EXIT_USAGE;
    cli_mesh cm;
    cd_status st = cli_load_cage_mesh(ctx, argv[0], o.weld, NULL, &cm);
    if (st != CD_OK) return finish(ctx, cli_report(ctx, st, NULL));
    cd_cage *cage = NULL;
    cd_cage_report rep = {.struct_size = sizeof rep};
    st = cd_cage_create(ctx, cm.vertices, cm.vertex_count, cm.triangles, cm.triangle_count, &cage, &rep);
    int code = EXIT_OK;
    if (st != CD_OK) {
        fprintf(stderr, "%s: cage %s: %s%s\n", cli_program, argv[0], cd_last_error(ctx), cli_cage_hint(ctx, o.weld));
        code = cli_exit_code(st);
    } else {
        printf("%s: valid cage: %d vertices, %d triangles, volume %.6g, diagonal %.6g, shortest edge %.3g%s\n", argv[0],
               cm.vertex_count, cm.triangle_count, rep.volume, rep.diagonal, rep.min_edge,
               rep.flipped ? " (inward: will be flipped)" : "");
        if (npos == 2) {
            cd_mesh *model = NULL;
            st = cd_mesh_load_obj(ctx, argv[1], &model);
            if (st != CD_OK) code = cli_report(ctx, st, NULL);
            else {
                int64_t outside = 0;
                st = cd_cage_winding(ctx, cage, cd_mesh_vertices(model), cd_mesh_vertex_count(model), NULL, &outside);
                if (st != CD_OK) code = cli_report(ctx, st, NULL);
                else
                    printf("%s: %lld of %lld vertices outside the cage\n", argv[1], (long long)outside,
                           (long long)cd_mesh_vertex_count(model));
            }
            cd_mesh_destroy(model);
        }
    }
    cd_cage_destroy(cage);
    cli_mesh_free(&cm);
    return finish(ctx, code);
}
