/* `cagedeform animate`, `render`, `pc2-merge`, `pc2-info`: the commands.
 *
 * animate: keyframes -> handle targets (scene.c) -> cage solve (one
 * cd_solver for the run: factored once) -> model positions (anim_engine.c:
 * direct, affine, or streamed without the weight matrix) -> writers
 * (anim_writer.c: PC2 samples with pwrite at their offset, OBJ files through
 * cd_mesh_save_obj, atomic), run by the threaded pipeline (anim_pipeline.c)
 * or, for streamed direct evaluation, by the streamed run (anim_stream.c).
 * Every frame's result depends only on its own targets, never on the frames
 * before it, so runs over different frame ranges give the same bytes. */
#include "anim.h"
#include "outputs.h"
#include "render.h"
#include "scene_outputs.h"
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static int parse_range(const char *s, int *a, int *b)
{
    char *e;
    errno = 0;
    long x = strtol(s, &e, 10);
    if (e == s || errno) return 0;
    long y = x;
    if (*e == ':') {
        const char *t = e + 1;
        y = strtol(t, &e, 10);
        if (e == t || errno) return 0;
    }
    if (*e || x < 0 || y < 0 || x > 2000000000L || y > 2000000000L) return 0;
    *a = (int)x;
    *b = (int)y;
    return 1;
}

/* Takes one option (and its value) out of argv; returns the value, "" for
 * a flag, NULL if absent. */
static const char *take_option(int *argc, char **argv, const char *name, int has_value, int *bad)
{
    for (int i = 0; i < *argc; i++) {
        if (strcmp(argv[i], name)) continue;
        const char *v = "";
        int n = 1;
        if (has_value) {
            if (i + 1 >= *argc) {
                cli_usage_error("option %s needs a value", name);
                *bad = 1;
                return NULL;
            }
            v = argv[i + 1];
            n = 2;
        }
        memmove(argv + i, argv + i + n, sizeof(char *) * (size_t)(*argc - i - n));
        *argc -= n;
        return v;
    }
    return NULL;
}

static int refuse_solver_options(int argc, char **argv, const char *cmd)
{
    static const char *const opts[] = {"--method",    "--laplacian", "--weight", "--exact", "--iterations",
                                       "--tolerance", "--handles",   "--model",  "--weld",  NULL};
    for (int i = 0; i < argc; i++)
        for (int k = 0; opts[k]; k++)
            if (!strcmp(argv[i], opts[k]))
                return cli_usage_error("%s: %s does not apply here (the cage solver is set in the scene's \"solver\" "
                                       "object; models and handles come from the scene)",
                                       cmd, opts[k]);
    return 0;
}

static int load_scene(const char *path, scene *sc)
{
    char err[4096];
    int rc = scene_load(path, sc, err, sizeof err);
    if (rc) {
        fprintf(stderr, "%s: %s\n", cli_program, err);
        return rc == 2 ? EXIT_RESOURCE : EXIT_INPUT;
    }
    return EXIT_OK;
}

int cmd_animate(int argc, char **argv)
{
    int bad = 0;
    const char *frames = take_option(&argc, argv, "--frames", 1, &bad);
    const char *evals = bad ? NULL : take_option(&argc, argv, "--evaluation", 1, &bad);
    const char *threads = bad ? NULL : take_option(&argc, argv, "--threads", 1, &bad);
    if (bad) return EXIT_USAGE;
    cli_autocage_args ac;
    if (cli_autocage_take_options(&argc, argv, &ac, 1) < 0) return EXIT_USAGE;
    if (refuse_solver_options(argc, argv, "animate")) return EXIT_USAGE;
    cli_options o;
    int npos;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    if (npos != 1)
        return cli_usage_error("expected: cagedeform animate SCENE.json [--frames A:B] [-o DIR] "
                               "[--evaluation auto|direct|affine] [--threads N]");
    int eval = EVAL_AUTO;
    if (evals) {
        if (!strcmp(evals, "auto")) eval = EVAL_AUTO;
        else if (!strcmp(evals, "direct")) eval = EVAL_DIRECT;
        else if (!strcmp(evals, "affine")) eval = EVAL_AFFINE;
        else return cli_usage_error("--evaluation must be auto, direct or affine, not '%s'", evals);
    }
    int nwriters = 0;
    if (threads) {
        char *e;
        long t = strtol(threads, &e, 10);
        if (*e || e == threads || t < 1 || t > 64)
            return cli_usage_error("--threads needs a number from 1 to 64, not '%s'", threads);
        nwriters = (int)t;
    }
    int fa = 0, fb = 0;
    if (frames && !parse_range(frames, &fa, &fb))
        return cli_usage_error("--frames needs A:B (first and last frame, inclusive) or A, not '%s'", frames);
    scene sc;
    int code = load_scene(argv[0], &sc);
    if (code != EXIT_OK) return code;
    int first = sc.start, last = sc.start + sc.frames - 1;
    if (frames) {
        if (fa > fb) {
            scene_free(&sc);
            return cli_usage_error("--frames %s: the first frame is after the last", frames);
        }
        if (fa < first || fb > last) {
            scene_free(&sc);
            return cli_usage_error("--frames %s: the scene has frames %d to %d", frames, first, last);
        }
        first = fa;
        last = fb;
    }
    if (!sc.out_pc2 && !sc.out_obj && !sc.out_cage_obj && !sc.out_cage_pc2) {
        fprintf(stderr, "%s: %s: outputs: nothing to write (give pc2, obj, cage_obj or cage_pc2)\n", cli_program,
                sc.file);
        scene_free(&sc);
        return EXIT_INPUT;
    }
    {
        char err[8192];
        int rc = scene_check_outputs(&sc, argv[0], o.output ? o.output : sc.dir, first, last, err, sizeof err);
        if (rc) {
            fprintf(stderr, "%s: animate: %s\n", cli_program, err);
            scene_free(&sc);
            return rc == 2 ? EXIT_RESOURCE : EXIT_INPUT;
        }
    }
    if (!nwriters) {
        long cpus = sysconf(_SC_NPROCESSORS_ONLN);
        nwriters = sc.out_obj || sc.out_cage_obj ? (int)(cpus < 1 ? 1 : cpus > 8 ? 8 : cpus) : 1;
    }
    cd_context *ctx;
    if (cli_context(&o, &ctx) != CD_OK) {
        scene_free(&sc);
        return EXIT_USAGE;
    }
    anim a;
    double t0 = cli_now();
    code = anim_open(&a, &sc, ctx, &o, eval, &ac);
    if (code == EXIT_OK) {
        cli_note(&o,
                 "animate: %d models, cage %d vertices, %d handles in %d groups, frames %d to %d; setup %.2f s; "
                 "evaluation %s\n",
                 a.nm, a.m, sc.handle_count, sc.group_count, first, last, cli_now() - t0, anim_mode_name(&a));
        const char *base = o.output ? o.output : sc.dir;
        code = a.streamed && a.mode == MODE_DIRECT ? run_streamed(&a, &o, base, first, last)
                                                   : run_pipeline(&a, &o, base, first, last, nwriters);
    }
    anim_close(&a);
    scene_free(&sc);
    cd_context_destroy(ctx);
    return code;
}

static int parse_pair(const char *s, char sep, double *x, double *y)
{
    char *e;
    *x = strtod(s, &e);
    if (e == s || *e != sep) return 0;
    const char *t = e + 1;
    *y = strtod(t, &e);
    return e != t && !*e && isfinite(*x) && isfinite(*y);
}

/* Draws the models of one scene frame (and the cage with --cage) into rgb and writes the PNG. */
static int draw_scene_frame(anim *a, const cli_options *o, render_options *ro, int frame, int show_cage,
                            unsigned char *rgb)
{
    static const float palette[4][3] = {
        {0.80f, 0.74f, 0.62f}, {0.55f, 0.72f, 0.58f}, {0.62f, 0.66f, 0.82f}, {0.82f, 0.60f, 0.58f}};
    const scene *sc = a->sc;
    double *cage = malloc(sizeof(double) * 3 * (size_t)a->m);
    double *targets = malloc(sizeof(double) * 3 * (size_t)sc->handle_count);
    unsigned char *mark = calloc((size_t)a->m, 1);
    render_mesh *rm = calloc((size_t)a->nm, sizeof *rm);
    double **pos = calloc((size_t)a->nm, sizeof *pos);
    int code = EXIT_OK;
    cd_status st = cage && targets && mark && rm && pos ? anim_cage(a, frame, targets, cage) : CD_ERR_MEMORY;
    for (int mi = 0; mi < a->nm && st == CD_OK; mi++) {
        anim_model *am = &a->models[mi];
        pos[mi] = malloc(sizeof(double) * 3 * (size_t)(am->n ? am->n : 1));
        if (!pos[mi]) {
            st = CD_ERR_MEMORY;
            break;
        }
        st = anim_model_positions(a, am, cage, targets, pos[mi]);
        rm[mi].vertices = pos[mi];
        rm[mi].vertex_count = (int32_t)am->n;
        rm[mi].triangles = anim_model_triangles(am, &rm[mi].triangle_count);
        memcpy(rm[mi].color, palette[mi % 4], sizeof rm[mi].color);
    }
    char err[4096];
    if (st == CD_ERR_MEMORY && !cd_last_error(a->ctx)[0]) {
        fprintf(stderr, "%s: out of memory\n", cli_program);
        code = EXIT_RESOURCE;
    } else if (st != CD_OK) {
        const char *msg = cd_last_error(a->ctx)[0] ? cd_last_error(a->ctx) : cd_status_name(st);
        fprintf(stderr, "%s: render: frame %d: %s\n", cli_program, frame, msg);
        code = cli_exit_code(st);
    } else {
        for (int32_t h = 0; h < sc->handle_count; h++) mark[sc->handles[h]] = 1;
        render_wire wire = {cage, a->m, a->cm.triangles, a->cm.triangle_count, mark};
        ro->fit_wire = show_cage;
        if (render_draw(ro, rm, a->nm, show_cage ? &wire : NULL, rgb, err, sizeof err) ||
            render_write_png(o->output, rgb, ro->width, ro->height, err, sizeof err)) {
            fprintf(stderr, "%s: %s\n", cli_program, err);
            code = EXIT_RESOURCE;
        } else cli_note(o, "wrote %s (frame %d, %dx%d)\n", o->output, frame, ro->width, ro->height);
    }
    for (int mi = 0; pos && mi < a->nm; mi++) free(pos[mi]);
    free(pos);
    free(rm);
    free(cage);
    free(targets);
    free(mark);
    return code;
}

static int render_scene(cd_context *ctx, cli_options *o, render_options *ro, const char *path, const char *frame_s,
                        int show_cage, unsigned char *rgb)
{
    scene sc;
    int code = load_scene(path, &sc);
    if (code != EXIT_OK) return code;
    {
        /* the picture must not replace the scene's cage or a model */
        const char *in[2 * 3 + 1] = {"the scene's cage", sc.cage, NULL};
        const char *out[] = {"-o", o->output, NULL};
        int c = 0;
        for (int i = 0; i < sc.model_count && !c; i++) {
            in[2] = "a model of the scene";
            in[3] = sc.models[i].path;
            in[4] = NULL;
            c = cli_check_command_files("render", in, out);
        }
        if (!c && !sc.model_count) c = cli_check_command_files("render", in, out);
        if (c) {
            scene_free(&sc);
            return c;
        }
    }
    int frame = sc.start;
    if (frame_s) {
        int fa, fb;
        if (!parse_range(frame_s, &fa, &fb) || fa != fb)
            code = cli_usage_error("--frame needs a frame number, not '%s'", frame_s);
        else if (fa < sc.start || fa > sc.start + sc.frames - 1)
            code = cli_usage_error("--frame %d: the scene has frames %d to %d", fa, sc.start, sc.start + sc.frames - 1);
        frame = fa;
    }
    anim a;
    memset(&a, 0, sizeof a);
    if (code == EXIT_OK) code = anim_open(&a, &sc, ctx, o, EVAL_NONE, NULL);
    if (code == EXIT_OK) code = draw_scene_frame(&a, o, ro, frame, show_cage, rgb);
    anim_close(&a);
    scene_free(&sc);
    return code;
}

static int render_objs(cd_context *ctx, const cli_options *o, const render_options *ro, char **paths, int npos,
                       unsigned char *rgb)
{
    char err[4096];
    int code = EXIT_OK;
    cd_mesh *mesh = NULL, *cm = NULL;
    cd_status st = cd_mesh_load_obj(ctx, paths[0], &mesh);
    if (st == CD_OK && npos == 2) st = cd_mesh_load_obj(ctx, paths[1], &cm);
    if (st != CD_OK) code = cli_report(ctx, st, NULL);
    else {
        render_mesh one = {cd_mesh_vertices(mesh),
                           cd_mesh_vertex_count(mesh),
                           cd_mesh_triangles(mesh),
                           cd_mesh_triangle_count(mesh),
                           {0.80f, 0.74f, 0.62f}};
        render_wire wire = {cm ? cd_mesh_vertices(cm) : NULL, cm ? cd_mesh_vertex_count(cm) : 0,
                            cm ? cd_mesh_triangles(cm) : NULL, cm ? cd_mesh_triangle_count(cm) : 0, NULL};
        if (render_draw(ro, &one, 1, cm ? &wire : NULL, rgb, err, sizeof err) ||
            render_write_png(o->output, rgb, ro->width, ro->height, err, sizeof err)) {
            fprintf(stderr, "%s: %s\n", cli_program, err);
            code = EXIT_RESOURCE;
        } else cli_note(o, "wrote %s (%dx%d)\n", o->output, ro->width, ro->height);
    }
    cd_mesh_destroy(mesh);
    cd_mesh_destroy(cm);
    return code;
}

int cmd_render(int argc, char **argv)
{
    int bad = 0;
    const char *frame_s = take_option(&argc, argv, "--frame", 1, &bad);
    const char *size_s = bad ? NULL : take_option(&argc, argv, "--size", 1, &bad);
    const char *view_s = bad ? NULL : take_option(&argc, argv, "--view", 1, &bad);
    const char *cage_flag = bad ? NULL : take_option(&argc, argv, "--cage", 0, &bad);
    if (bad) return EXIT_USAGE;
    if (refuse_solver_options(argc, argv, "render")) return EXIT_USAGE;
    cli_options o;
    int npos;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    const char *usage = "cagedeform render SCENE.json --frame F [--cage] -o OUT.png, or "
                        "cagedeform render MESH.obj [CAGE.obj] -o OUT.png [--size WxH] [--view AZ,EL]";
    if (npos < 1 || npos > 2) return cli_usage_error("expected: %s", usage);
    if (!o.output) return cli_usage_error("render: -o OUT.png is required");
    {
        /* a scene's own inputs (cage, models) are compared once it is read */
        const char *in[] = {"the first input", argv[0], "the cage", npos > 1 ? argv[1] : NULL, NULL};
        const char *out[] = {"-o", o.output, NULL};
        int c = cli_check_command_files("render", in, out);
        if (c) return c;
    }
    render_options ro;
    render_options_init(&ro);
    if (size_s) {
        double w, h;
        if (!parse_pair(size_s, 'x', &w, &h) || w != floor(w) || h != floor(h) || w < 8 || h < 8 || w > 8192 ||
            h > 8192)
            return cli_usage_error("--size needs WIDTHxHEIGHT in pixels (8 to 8192), not '%s'", size_s);
        ro.width = (int)w;
        ro.height = (int)h;
    }
    if (view_s && !parse_pair(view_s, ',', &ro.azimuth, &ro.elevation))
        return cli_usage_error("--view needs AZIMUTH,ELEVATION in degrees, not '%s'", view_s);
    size_t len = strlen(argv[0]);
    int is_scene = len > 5 && !strcmp(argv[0] + len - 5, ".json");
    if (is_scene && npos != 1) return cli_usage_error("expected: %s", usage);
    if (!is_scene && (frame_s || cage_flag))
        return cli_usage_error("render: --frame and --cage belong to scenes; for OBJ files give the cage as the "
                               "second file");
    cd_context *ctx;
    if (cli_context(&o, &ctx) != CD_OK) return EXIT_USAGE;
    unsigned char *rgb = malloc(3 * (size_t)ro.width * (size_t)ro.height);
    int code;
    if (!rgb) {
        fprintf(stderr, "%s: out of memory\n", cli_program);
        code = EXIT_RESOURCE;
    } else if (is_scene) code = render_scene(ctx, &o, &ro, argv[0], frame_s, cage_flag != NULL, rgb);
    else code = render_objs(ctx, &o, &ro, argv, npos, rgb);
    free(rgb);
    cd_context_destroy(ctx);
    return code;
}

int cmd_pc2_merge(int argc, char **argv)
{
    cli_options o;
    int npos;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    if (npos < 2) return cli_usage_error("expected: cagedeform pc2-merge OUT.pc2 PART.pc2...");
    if (!argv[0][0]) return cli_usage_error("pc2-merge: the merged cache names no file (an empty path)");
    {
        cli_paths p;
        cli_paths_init(&p);
        char perr[8192] = "";
        int c = 0;
        for (int i = 1; i < npos && !c; i++)
            if (cli_paths_input(&p, "a part", argv[i])) c = EXIT_RESOURCE;
        if (!c && cli_paths_output(&p, "the merged cache", argv[0], INT_MIN, 0, perr, sizeof perr)) c = EXIT_RESOURCE;
        if (!c && cli_paths_check(&p, perr, sizeof perr)) c = EXIT_USAGE;
        cli_paths_free(&p);
        if (c) {
            fprintf(stderr, "%s: pc2-merge: %s\n", cli_program,
                    c == EXIT_RESOURCE && !perr[0] ? "out of memory" : perr);
            return c;
        }
    }
    char err[4096];
    cli_hold_signals(); /* the merged cache is written whole or not at all */
    int rc = pc2_merge(argv[0], (const char *const *)(argv + 1), npos - 1, err, sizeof err);
    cli_release_signals();
    if (rc) {
        fprintf(stderr, "%s: pc2-merge: %s\n", cli_program, err);
        return rc == 2 ? EXIT_RESOURCE : EXIT_INPUT;
    }
    pc2_header h;
    if (pc2_read_header(argv[0], &h, err, sizeof err) == 0)
        cli_note(&o, "wrote %s: %d points, frames %.10g to %.10g (%d samples)\n", argv[0], h.points, h.start,
                 h.start + (h.samples - 1) * (double)h.rate, h.samples);
    return EXIT_OK;
}

int cmd_pc2_info(int argc, char **argv)
{
    cli_options o;
    int npos;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    if (npos < 1) return cli_usage_error("expected: cagedeform pc2-info FILE.pc2...");
    int code = EXIT_OK;
    for (int i = 0; i < npos; i++) {
        pc2_header h;
        char err[4096];
        int rc = pc2_read_header(argv[i], &h, err, sizeof err);
        if (rc) {
            fprintf(stderr, "%s: %s\n", cli_program, err);
            code = rc == 2 ? EXIT_RESOURCE : EXIT_INPUT;
            continue;
        }
        printf("%s: %d points, %d samples, start frame %.10g, sample rate %g (frames %.10g to %.10g)\n", argv[i],
               h.points, h.samples, h.start, h.rate, h.start, h.start + (h.samples - 1) * (double)h.rate);
    }
    return code;
}
