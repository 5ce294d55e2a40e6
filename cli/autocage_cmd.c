/* `cagedeform autocage MODEL.obj -o CAGE.obj [--triangles N] [--margin M]
 * [--resolution R] [--closing C]` and the --autocage option of `deform`. */
#include "autocage_cmd.h"
#include "input.h"
#include "outputs.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int parse_count(const char *s, long lo, long hi, long *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (end == s || *end || errno || v < lo || v > hi) return 0;
    *out = v;
    return 1;
}

static int parse_real(const char *s, double lo, double hi, double *out)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end || !isfinite(v) || v < lo || v > hi) return 0;
    *out = v;
    return 1;
}

int cli_autocage_take_options(int *argc, char **argv, cli_autocage_args *a, int allow_autocage)
{
    memset(a, 0, sizeof *a);
    cd_autocage_options_init(&a->options);
    int n = 0;
    for (int i = 0; i < *argc; i++) {
        const char *s = argv[i], *val = i + 1 < *argc ? argv[i + 1] : NULL;
        int is_tri = !strcmp(s, "--triangles"), is_auto = allow_autocage && !strcmp(s, "--autocage");
        if (is_tri || is_auto || !strcmp(s, "--margin") || !strcmp(s, "--resolution") || !strcmp(s, "--closing") ||
            (allow_autocage && !strcmp(s, "--autocage-output"))) {
            if (!val) {
                cli_usage_error("option %s needs a value", s);
                return -1;
            }
            long l;
            if (is_tri || is_auto) {
                if (!parse_count(val, 12, 10000000, &l)) {
                    cli_usage_error("%s needs a triangle count from 12 to 10000000, not '%s'", s, val);
                    return -1;
                }
                a->options.max_triangles = (int32_t)l;
                if (is_auto) a->autocage = 1;
            } else if (!strcmp(s, "--margin")) {
                if (!parse_real(val, 0, 1, &a->options.margin)) {
                    cli_usage_error(
                        "--margin needs a number in [0, 1] (relative to the bounding-box diagonal), not '%s'", val);
                    return -1;
                }
            } else if (!strcmp(s, "--resolution")) {
                if (!parse_count(val, 8, 1024, &l)) {
                    cli_usage_error("--resolution needs a voxel count from 8 to 1024, not '%s'", val);
                    return -1;
                }
                a->options.resolution = (int)l;
            } else if (!strcmp(s, "--closing")) {
                if (!parse_real(val, 0, 1, &a->options.closing)) {
                    cli_usage_error("--closing needs a number in [0, 1] (relative to the diagonal), not '%s'", val);
                    return -1;
                }
            } else a->cage_output = val;
            i++;
            continue;
        }
        argv[n++] = argv[i];
    }
    *argc = n;
    return 0;
}

static void summary(FILE *f, const char *what, const cd_autocage_report *r)
{
    double d = r->diagonal > 0 ? r->diagonal : 1;
    fprintf(f,
            "%s: %lld triangles, %lld vertices, %lld piece%s, genus %lld; clearance >= %.4g (margin %.4g); "
            "distance to the model "
            "max %.4g, mean %.4g (%.4f, %.4f of the diagonal); volume %.4g = %.3f x the model's%s; %.2f s%s\n",
            what, (long long)r->triangle_count, (long long)r->vertex_count, (long long)r->components,
            r->components == 1 ? "" : "s", (long long)r->genus, r->min_clearance, r->margin, r->max_distance,
            r->mean_distance, r->max_distance / d, r->mean_distance / d, r->cage_volume, r->volume_ratio,
            r->model_volume_voxel ? " (voxel estimate)" : "", r->seconds,
            r->fallback_box ? "; bounding box (budget too small for a tight cage)" : "");
}

cd_status cli_autocage_make(cd_context *ctx, const cli_options *o, const cd_mesh *model, const char *model_path,
                            const cli_autocage_args *a, cli_mesh *out)
{
    memset(out, 0, sizeof *out);
    double *v = NULL;
    int32_t *t = NULL;
    int64_t nv = 0, nt = 0;
    cd_autocage_report rep = {.struct_size = sizeof rep};
    cd_status st = cd_autocage(ctx, cd_mesh_vertices(model), cd_mesh_vertex_count(model), cd_mesh_triangles(model),
                               cd_mesh_triangle_count(model), &a->options, &v, &nv, &t, &nt, &rep);
    if (st != CD_OK) return st;
    char what[1024];
    snprintf(what, sizeof what, "autocage %s", model_path);
    if (!o->quiet) summary(stderr, what, &rep);
    if (a->cage_output) {
        cli_hold_signals();
        st = cd_write_obj(ctx, a->cage_output, v, nv, t, nt);
        cli_release_signals();
        if (st != CD_OK) {
            cd_free(v);
            cd_free(t);
            return st;
        }
    }
    out->vertices = malloc(sizeof(double) * 3 * (size_t)nv);
    out->triangles = malloc(sizeof(int32_t) * 3 * (size_t)nt);
    if (!out->vertices || !out->triangles) {
        cd_free(v);
        cd_free(t);
        cli_mesh_free(out);
        return CD_ERR_MEMORY;
    }
    memcpy(out->vertices, v, sizeof(double) * 3 * (size_t)nv);
    memcpy(out->triangles, t, sizeof(int32_t) * 3 * (size_t)nt);
    out->vertex_count = out->original_vertex_count = nv;
    out->triangle_count = nt;
    cd_free(v);
    cd_free(t);
    return CD_OK;
}

/* The `v` lines of an OBJ that the library's reader has already checked
 * (it refused the file only for having no faces): a bare point cloud, which
 * autocage takes as the README says. */
static cd_status read_point_cloud(cd_context *ctx, const char *path, double **out, int32_t *count)
{
    *out = NULL;
    *count = 0;
    char why[1024];
    int code = 0;
    FILE *f = cli_open_input(path, &code, why, sizeof why);
    if (!f) return code == 1 ? CD_ERR_INPUT : CD_ERR_IO;
    size_t cap = 0, n = 0;
    double *v = NULL;
    char line[4096];
    cd_status st = CD_OK;
    while (st == CD_OK && fgets(line, sizeof line, f)) {
        const char *p = line;
        if (n == 0 && !memcmp(p, "\xEF\xBB\xBF", 3)) p += 3;
        while (*p == ' ' || *p == '\t') p++;
        if (p[0] != 'v' || (p[1] != ' ' && p[1] != '\t')) continue;
        if (n == cap) {
            cap = cap ? 2 * cap : 1024;
            double *g = cap < ((size_t)INT32_MAX) ? realloc(v, sizeof(double) * 3 * cap) : NULL;
            if (!g) {
                st = CD_ERR_MEMORY;
                break;
            }
            v = g;
        }
        char *e;
        p++;
        for (int j = 0; j < 3; j++, p = e) v[3 * n + j] = strtod(p, &e);
        n++;
    }
    int bad = ferror(f);
    fclose(f);
    if (st == CD_OK && (bad || n == 0)) st = CD_ERR_IO;
    if (st != CD_OK) {
        free(v);
        return st;
    }
    (void)ctx;
    *out = v;
    *count = (int32_t)n;
    return CD_OK;
}

int cmd_autocage(int argc, char **argv)
{
    cli_autocage_args a;
    if (cli_autocage_take_options(&argc, argv, &a, 0) < 0) return EXIT_USAGE;
    cli_options o;
    int npos;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    if (npos != 1)
        return cli_usage_error("expected: cagedeform autocage MODEL.obj -o CAGE.obj [--triangles N] [--margin M] "
                               "[--resolution R] [--closing C]");
    if (!o.output) return cli_usage_error("autocage: -o CAGE.obj is required");
    {
        const char *in[] = {"the model", argv[0], NULL}, *out[] = {"-o", o.output, NULL};
        int c = cli_check_command_files("autocage", in, out);
        if (c) return c;
    }
    cd_context *ctx;
    if (cli_context(&o, &ctx) != CD_OK) return EXIT_USAGE;
    double t0 = cli_now();
    cd_mesh *model = NULL;
    double *cloud = NULL;
    int32_t cloud_count = 0;
    cd_status st = cd_mesh_load_obj(ctx, argv[0], &model);
    int code = EXIT_OK;
    /* the reader's one complaint about a point cloud (src/io/obj_io.cpp) */
    if (st == CD_ERR_INPUT && strstr(cd_last_error(ctx), "no faces (no 'f' line in the file)")) {
        st = read_point_cloud(ctx, argv[0], &cloud, &cloud_count);
        if (st != CD_OK) {
            fprintf(stderr, "%s: cannot read the points of %s\n", cli_program, argv[0]);
            code = cli_exit_code(st);
            goto out;
        }
    }
    if (st != CD_OK) {
        code = cli_report(ctx, st, NULL);
        goto out;
    }
    double t1 = cli_now();
    double *v = NULL;
    int32_t *t = NULL;
    int64_t nv = 0, nt = 0;
    cd_autocage_report rep = {.struct_size = sizeof rep};
    if (cloud) st = cd_autocage(ctx, cloud, cloud_count, NULL, 0, &a.options, &v, &nv, &t, &nt, &rep);
    else
        st = cd_autocage(ctx, cd_mesh_vertices(model), cd_mesh_vertex_count(model), cd_mesh_triangles(model),
                         cd_mesh_triangle_count(model), &a.options, &v, &nv, &t, &nt, &rep);
    if (st != CD_OK) {
        code = cli_report(ctx, st, "autocage");
        goto out;
    }
    cli_hold_signals();
    st = cd_write_obj(ctx, o.output, v, nv, t, nt);
    cli_release_signals();
    cd_free(v);
    cd_free(t);
    if (st != CD_OK) {
        code = cli_report(ctx, st, NULL);
        goto out;
    }
    summary(stdout, o.output, &rep);
    cli_note(&o,
             "autocage: read %.2f s, cage %.2f s (voxels %.2f, decimation %.2f, validation %.2f), %d voxels on the "
             "longest axis\n",
             t1 - t0, rep.seconds, rep.seconds_voxels, rep.seconds_decimation, rep.seconds_validation, rep.resolution);
out:
    free(cloud);
    cd_mesh_destroy(model);
    cd_context_destroy(ctx);
    return code;
}
