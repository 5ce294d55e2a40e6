/* Benchmark of the automatic cage generator.
 *
 *   bench_autocage [quick]   the 871k-triangle Stanford dragon (../shared/data,
 *                            or $CD_BENCH_DATA) with a 200-triangle budget, else
 *                            a generated 871k-triangle stand-in; also 100 and 500
 *                            triangles.  Prints the time (target: < 10 s for 200)
 *                            and the report; exit 1 if a check fails.
 *   bench_autocage pairs     every published cage in pairs/ against a generated
 *                            cage with the same triangle count (margin 0.005):
 *                            a Markdown table (docs/autocage.md's).
 *
 * Checks here: cd_cage_create accepts the cage, every model vertex has
 * winding number > 0.5 (cd_cage_winding), the budget is met. */
#include "cagedeform.h"
#include "../tests/geometry.h"
#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static const char *data_dir(void)
{
    const char *env = getenv("CD_BENCH_DATA");
    if (env) return strcmp(env, "none") ? env : NULL;
    static const char *c[] = {"../shared/data", "../../shared/data", NULL};
    for (int i = 0; c[i]; i++)
        if (access(c[i], R_OK) == 0) return c[i];
    return NULL;
}

static cd_context *context(int opencl)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = opencl ? CD_BACKEND_OPENCL : CD_BACKEND_REFERENCE;
    cd_context *ctx = NULL;
    if (cd_context_create(&o, &ctx, NULL, 0) != CD_OK) {
        fprintf(stderr, "bench_autocage: no context\n");
        exit(2);
    }
    return ctx;
}

/* A generated stand-in: a bumpy twisted torus of 2 x 660 x 660 triangles. */
static void standin(double **v, int32_t *nv, int32_t **t, int32_t *nt)
{
    const int nu = 660, nw = 660;
    *nv = nu * nw;
    *nt = 2 * nu * nw;
    *v = malloc(sizeof(double) * 3 * (size_t)*nv);
    *t = malloc(sizeof(int32_t) * 3 * (size_t)*nt);
    if (!*v || !*t) exit(4);
    for (int j = 0; j < nw; j++)
        for (int i = 0; i < nu; i++) {
            double u = 2 * M_PI * i / nu, w = 2 * M_PI * j / nw;
            double r = 0.35 + 0.08 * sin(5 * u + 3 * w) + 0.02 * sin(40 * u) * sin(30 * w);
            double R = 1 + 0.2 * cos(3 * u);
            double *p = *v + 3 * (size_t)(j * nu + i);
            p[0] = (R + r * cos(w + u)) * cos(u);
            p[1] = (R + r * cos(w + u)) * sin(u);
            p[2] = r * sin(w + u) + 0.3 * sin(2 * u);
        }
    int32_t f = 0;
    for (int j = 0; j < nw; j++)
        for (int i = 0; i < nu; i++) {
            int32_t a = j * nu + i, b = j * nu + (i + 1) % nu, c = ((j + 1) % nw) * nu + (i + 1) % nu,
                    d = ((j + 1) % nw) * nu + i;
            int32_t *q = *t + 3 * (size_t)f;
            q[0] = a, q[1] = b, q[2] = c, q[3] = a, q[4] = c, q[5] = d;
            f += 2;
        }
}

/* cd_cage_create and winding checks; returns 1 if all pass. */
static int check(cd_context *ctx, const double *mv, int32_t mn, const double *cv, int32_t cnv, const int32_t *ct,
                 int32_t cnt, int32_t budget, int64_t *outside)
{
    cd_cage *cage = NULL;
    cd_cage_report rep = {.struct_size = sizeof rep};
    *outside = -1;
    if (cnt > budget || cd_cage_create(ctx, cv, cnv, ct, cnt, &cage, &rep) != CD_OK || rep.flipped) {
        cd_cage_destroy(cage);
        return 0;
    }
    cd_context *cl = context(1);
    int64_t out = -1;
    if (cd_cage_winding(cl, cage, mv, mn, NULL, &out) != CD_OK) cd_cage_winding(ctx, cage, mv, mn, NULL, &out);
    cd_context_destroy(cl);
    cd_cage_destroy(cage);
    *outside = out;
    return out == 0;
}

static int load(cd_context *ctx, const char *path, cd_mesh **m)
{
    if (cd_mesh_load_obj(ctx, path, m) == CD_OK) return 1;
    fprintf(stderr, "bench_autocage: %s\n", cd_last_error(ctx));
    return 0;
}

static int quick(void)
{
    const char *data = data_dir();
    cd_context *ctx = context(0);
    double *v = NULL;
    int32_t *t = NULL, nv = 0, nt = 0;
    cd_mesh *mesh = NULL;
    char name[256] = "generated stand-in (bumpy torus)";
    double t_read = 0;
    if (data) {
        char path[1024], tmp[] = "/tmp/bench_autocage_XXXXXX";
        snprintf(path, sizeof path, "%s/models/stanford_dragon_vrip.obj.gz", data);
        int fd = access(path, R_OK) == 0 ? mkstemp(tmp) : -1;
        if (fd >= 0) {
            close(fd);
            char cmd[2200];
            snprintf(cmd, sizeof cmd, "gzip -dc '%s' > '%s'", path, tmp);
            if (system(cmd) == 0) {
                double t0 = now();
                if (load(ctx, tmp, &mesh)) {
                    t_read = now() - t0;
                    snprintf(name, sizeof name, "Stanford dragon (stanford_dragon_vrip.obj.gz)");
                }
            }
            remove(tmp);
        }
    }
    if (!mesh) standin(&v, &nv, &t, &nt);
    const double *mv = mesh ? cd_mesh_vertices(mesh) : v;
    const int32_t *mt = mesh ? cd_mesh_triangles(mesh) : t;
    int32_t mn = mesh ? cd_mesh_vertex_count(mesh) : nv, mnt = mesh ? cd_mesh_triangle_count(mesh) : nt;
    printf("autocage benchmark: %s, %d vertices, %d triangles", name, mn, mnt);
    if (mesh) printf(" (OBJ read %.2f s)", t_read);
    printf("\n\n| budget | triangles | vertices | pieces | genus | time (s) | voxels / decimation / validation (s) | "
           "max dist | mean dist | volume / model | checks |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    int bad = 0;
    const int32_t budgets[3] = {200, 100, 500};
    double t200 = 0;
    for (int i = 0; i < 3; i++) {
        cd_autocage_options o;
        cd_autocage_options_init(&o);
        o.max_triangles = budgets[i];
        double *cv = NULL;
        int32_t *ct = NULL;
        int64_t cnv = 0, cnt = 0;
        cd_autocage_report r = {.struct_size = sizeof r};
        double t0 = now();
        cd_status st = cd_autocage(ctx, mv, mn, mt, mnt, &o, &cv, &cnv, &ct, &cnt, &r);
        double el = now() - t0;
        if (st != CD_OK) {
            printf("| %d | failed: %s |\n", budgets[i], cd_last_error(ctx));
            bad = 1;
            continue;
        }
        if (i == 0) t200 = el;
        int64_t outside;
        int ok = check(ctx, mv, mn, cv, cnv, ct, cnt, budgets[i], &outside);
        bad |= !ok;
        printf("| %d | %d | %d | %d | %d | %.2f | %.2f / %.2f / %.2f | %.4f | %.4f | %.2f%s | %s |\n", budgets[i],
               (int)cnt, (int)cnv, (int)r.components, (int)r.genus, el, r.seconds_voxels, r.seconds_decimation,
               r.seconds_validation, r.max_distance / r.diagonal, r.mean_distance / r.diagonal, r.volume_ratio,
               r.model_volume_voxel ? " (voxel)" : "", ok ? "pass" : "FAIL");
        cd_free(cv);
        cd_free(ct);
    }
    printf("\n200-triangle cage in %.2f s (target < 10 s): %s.  Distances relative to the bounding-box diagonal.\n",
           t200, t200 < 10 ? "met" : "NOT met");
    cd_mesh_destroy(mesh);
    free(v);
    free(t);
    cd_context_destroy(ctx);
    return bad;
}

/* Merges vertices with identical coordinates (some published cages are only
 * closed after that). */
static void weld(const double *v, int32_t nv, const int32_t *t, int32_t nt, double **ov, int32_t *onv, int32_t **ot)
{
    int32_t *map = malloc(sizeof(int32_t) * (size_t)nv);
    *ov = malloc(sizeof(double) * 3 * (size_t)nv);
    *ot = malloc(sizeof(int32_t) * 3 * (size_t)nt);
    int32_t n = 0;
    for (int32_t i = 0; i < nv; i++) {
        map[i] = -1;
        for (int32_t j = 0; j < n && map[i] < 0; j++)
            if (!memcmp(*ov + 3 * (size_t)j, v + 3 * (size_t)i, 3 * sizeof(double))) map[i] = j;
        if (map[i] < 0) {
            memcpy(*ov + 3 * (size_t)n, v + 3 * (size_t)i, 3 * sizeof(double));
            map[i] = n++;
        }
    }
    for (int32_t i = 0; i < 3 * nt; i++) (*ot)[i] = map[t[i]];
    *onv = n;
    free(map);
}

static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

static int pairs(void)
{
    const char *data = data_dir();
    if (!data) {
        printf("no ../shared/data: nothing to compare\n");
        return 0;
    }
    char dir[1024];
    snprintf(dir, sizeof dir, "%s/pairs", data);
    DIR *d = opendir(dir);
    if (!d) return 2;
    char *names[256];
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) && n < 256)
        if (e->d_name[0] != '.') names[n++] = strdup(e->d_name);
    closedir(d);
    qsort(names, (size_t)n, sizeof *names, cmp_str);
    const double margin = 0.005;
    printf(
        "| model (triangles) | published cage | triangles (published / generated) | volume / model: published | "
        "generated | max distance: published | generated | mean distance: published | generated | published: vertices "
        "outside | generated: time, checks |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    int bad = 0;
    double sum_ratio = 0;
    int rows = 0, tighter = 0, closer = 0;
    for (int i = 0; i < n; i++) {
        char mp[1400], pd[1300];
        snprintf(pd, sizeof pd, "%s/%s", dir, names[i]);
        snprintf(mp, sizeof mp, "%s/model.obj", pd);
        DIR *pdir = opendir(pd);
        if (!pdir) continue;
        char *cages[16];
        int nc = 0;
        while ((e = readdir(pdir)) && nc < 16) {
            size_t l = strlen(e->d_name);
            if (!strncmp(e->d_name, "cage", 4) && l > 4 && !strcmp(e->d_name + l - 4, ".obj") &&
                !strstr(e->d_name, "deformed"))
                cages[nc++] = strdup(e->d_name);
        }
        closedir(pdir);
        qsort(cages, (size_t)nc, sizeof *cages, cmp_str);
        cd_context *ctx = context(0);
        cd_mesh *m = NULL;
        if (nc && !load(ctx, mp, &m)) nc = 0;
        for (int c = 0; c < nc; c++) {
            char cp[1700];
            snprintf(cp, sizeof cp, "%s/%s", pd, cages[c]);
            cd_mesh *pc = NULL;
            if (!load(ctx, cp, &pc)) continue;
            double *wv;
            int32_t *wt, wn;
            weld(cd_mesh_vertices(pc), cd_mesh_vertex_count(pc), cd_mesh_triangles(pc), cd_mesh_triangle_count(pc), &wv,
                 &wn, &wt);
            int32_t budget = cd_mesh_triangle_count(pc);
            cd_autocage_report pr = {.struct_size = sizeof pr};
            int pub = cd_autocage_measure(ctx, cd_mesh_vertices(m), cd_mesh_vertex_count(m), cd_mesh_triangles(m),
                                          cd_mesh_triangle_count(m), wv, wn, wt, budget, &pr) == CD_OK;
            cd_autocage_options o;
            cd_autocage_options_init(&o);
            o.max_triangles = budget < 12 ? 12 : budget;
            o.margin = margin;
            double *cv = NULL;
            int32_t *ct = NULL;
            int64_t cnv = 0, cnt = 0;
            cd_autocage_report r = {.struct_size = sizeof r};
            double t0 = now();
            cd_status st = cd_autocage(ctx, cd_mesh_vertices(m), cd_mesh_vertex_count(m), cd_mesh_triangles(m),
                                       cd_mesh_triangle_count(m), &o, &cv, &cnv, &ct, &cnt, &r);
            double el = now() - t0;
            if (st != CD_OK || !pub) {
                printf("| %s (%d) | %s | %d | %s |\n", names[i], (int)cd_mesh_triangle_count(m), cages[c], budget,
                       st != CD_OK ? cd_last_error(ctx) : "published cage not measurable");
                bad |= st != CD_OK;
            } else {
                int64_t outside;
                int ok = check(ctx, cd_mesh_vertices(m), cd_mesh_vertex_count(m), cv, cnv, ct, cnt, o.max_triangles,
                               &outside);
                bad |= !ok;
                const char *star = pr.model_volume_voxel ? "*" : "";
                /* both ratios over the same model volume (cd_autocage_measure's) */
                double gen_ratio = pr.model_volume > 0 ? r.cage_volume / pr.model_volume : r.volume_ratio;
                printf("| %s (%d) | %s | %d / %d | %.2f%s | %.2f%s | %.3f | %.3f | %.3f | %.3f | %lld | %.2f s, %s |\n",
                       names[i], (int)cd_mesh_triangle_count(m), cages[c], budget, (int)cnt, pr.volume_ratio, star,
                       gen_ratio, star, pr.max_distance / pr.diagonal, r.max_distance / r.diagonal,
                       pr.mean_distance / pr.diagonal, r.mean_distance / r.diagonal, (long long)pr.outside_count, el,
                       ok ? "pass" : "FAIL");
                if (pub && pr.volume_ratio > 0) {
                    sum_ratio += r.cage_volume / pr.cage_volume;
                    rows++;
                    tighter += r.cage_volume < pr.cage_volume;
                    closer += r.mean_distance < pr.mean_distance;
                }
            }
            fflush(stdout);
            cd_free(cv);
            cd_free(ct);
            free(wv);
            free(wt);
            cd_mesh_destroy(pc);
        }
        for (int c = 0; c < nc; c++) free(cages[c]);
        cd_mesh_destroy(m);
        cd_context_destroy(ctx);
        free(names[i]);
    }
    if (rows)
        printf(
            "\n%d cages: generated volume / published volume %.2f on average; generated smaller in %d, mean distance "
            "smaller in %d.  * = voxel estimate of the model volume (open model).  Distances relative to the "
            "model's bounding-box diagonal; generated margin %.3f.\n",
            rows, sum_ratio / rows, tighter, closer, margin);
    return bad;
}

int main(int argc, char **argv)
{
    const char *mode = argc > 1 ? argv[1] : "quick";
    if (!strcmp(mode, "quick") || !strcmp(mode, "full")) return quick();
    if (!strcmp(mode, "pairs")) return pairs();
    fprintf(stderr, "usage: bench_autocage [quick|pairs]\n");
    return 2;
}
