/* `cagedeform demo`: builds a detailed model and a cage (generated, no
 * files needed), binds once and writes a few cage poses as OBJ files. */
#include "common.h"
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define RINGS 9 /* cage cross-sections along x */
#define HALF_LENGTH 2.0

/* A closed, bumpy tube along x with rounded ends: about 2 * around * along triangles. */
static void make_model(int around, int along, double **vout, int32_t *nv, int32_t **tout, int32_t *nt)
{
    int n = around * (along + 1) + 2;
    double *v = malloc(sizeof(double) * 3 * (size_t)n);
    int32_t *t = malloc(sizeof(int32_t) * 3 * (size_t)(2 * around * along + 2 * around));
    int k = 0;
    for (int i = 0; i <= along; i++) {
        double s = (double)i / along, x = HALF_LENGTH * (2 * s - 1) * 0.98;
        double end = sqrt(fmax(0, 1 - pow(fabs(2 * s - 1), 8))); /* rounded caps */
        for (int j = 0; j < around; j++) {
            double a = 2 * CLI_PI * j / around;
            double r = 0.45 * end * (1 + 0.08 * sin(7 * a) * sin(11 * CLI_PI * s) + 0.05 * cos(23 * CLI_PI * s));
            v[3 * k] = x;
            v[3 * k + 1] = r * cos(a);
            v[3 * k + 2] = r * sin(a);
            k++;
        }
    }
    int left = k, right = k + 1;
    v[3 * left] = -HALF_LENGTH * 0.98;
    v[3 * left + 1] = 0;
    v[3 * left + 2] = 0;
    v[3 * right] = HALF_LENGTH * 0.98;
    v[3 * right + 1] = 0;
    v[3 * right + 2] = 0;
    int f = 0;
    for (int i = 0; i < along; i++)
        for (int j = 0; j < around; j++) {
            int32_t a = i * around + j, b = i * around + (j + 1) % around, c = a + around, d = b + around;
            t[3 * f] = a;
            t[3 * f + 1] = b;
            t[3 * f + 2] = d;
            f++;
            t[3 * f] = a;
            t[3 * f + 1] = d;
            t[3 * f + 2] = c;
            f++;
        }
    for (int j = 0; j < around; j++) {
        t[3 * f] = left;
        t[3 * f + 1] = (j + 1) % around;
        t[3 * f + 2] = j;
        f++;
        t[3 * f] = right;
        t[3 * f + 1] = along * around + j;
        t[3 * f + 2] = along * around + (j + 1) % around;
        f++;
    }
    *vout = v;
    *nv = n;
    *tout = t;
    *nt = f;
}

/* A box cage made of RINGS square cross-sections: 4 * RINGS vertices. */
static void make_cage(double *v, int32_t *t, int32_t *nt)
{
    for (int i = 0; i < RINGS; i++)
        for (int j = 0; j < 4; j++) {
            double x = -HALF_LENGTH * 1.06 + 2 * HALF_LENGTH * 1.06 * i / (RINGS - 1);
            v[3 * (4 * i + j)] = x;
            v[3 * (4 * i + j) + 1] = (j == 0 || j == 3) ? -0.62 : 0.62;
            v[3 * (4 * i + j) + 2] = (j < 2) ? -0.62 : 0.62;
        }
    int f = 0;
    for (int i = 0; i + 1 < RINGS; i++)
        for (int j = 0; j < 4; j++) {
            int32_t a = 4 * i + j, b = 4 * i + (j + 1) % 4, c = a + 4, d = b + 4;
            t[3 * f] = a;
            t[3 * f + 1] = b;
            t[3 * f + 2] = d;
            f++;
            t[3 * f] = a;
            t[3 * f + 1] = d;
            t[3 * f + 2] = c;
            f++;
        }
    int32_t l = 0, r = 4 * (RINGS - 1);
    int32_t caps[4][3] = {{l, l + 2, l + 1}, {l, l + 3, l + 2}, {r, r + 1, r + 2}, {r, r + 2, r + 3}};
    for (int k = 0; k < 4; k++) {
        memcpy(t + 3 * f, caps[k], sizeof caps[k]);
        f++;
    }
    *nt = f;
}

static void pose(const char *name, const double *rest, int32_t nv, double *out)
{
    for (int32_t i = 0; i < nv; i++) {
        double x = rest[3 * i], y = rest[3 * i + 1], z = rest[3 * i + 2];
        double s = (x + HALF_LENGTH * 1.06) / (2 * HALF_LENGTH * 1.06); /* 0..1 along */
        if (!strcmp(name, "bend")) {                                    /* arc of 90 degrees about z */
            double ang = (s - 0.5) * CLI_PI / 2, R = 2 * HALF_LENGTH / (CLI_PI / 2);
            out[3 * i] = (R - y) * sin(ang);
            out[3 * i + 1] = R - (R - y) * cos(ang);
            out[3 * i + 2] = z;
        } else if (!strcmp(name, "twist")) { /* 180 degrees end to end */
            double ang = (s - 0.5) * CLI_PI;
            out[3 * i] = x;
            out[3 * i + 1] = y * cos(ang) - z * sin(ang);
            out[3 * i + 2] = y * sin(ang) + z * cos(ang);
        } else { /* bulge: swell the middle */
            double g = 1 + 0.6 * exp(-pow((s - 0.5) / 0.18, 2));
            out[3 * i] = x;
            out[3 * i + 1] = y * g;
            out[3 * i + 2] = z * g;
        }
    }
}

static char *join(const char *dir, const char *name)
{
    size_t n = strlen(dir) + strlen(name) + 2;
    char *p = malloc(n);
    if (p) snprintf(p, n, "%s/%s", dir, name);
    return p;
}

/* Binds twice: the first bind of a process builds (or loads) the kernels,
 * the second shows the rate of the bind alone, as a benchmark measures it. */
static cd_status demo_bind(cd_context *ctx, const cd_cage *cage, const double *mv, int32_t nmv, int32_t nct,
                           cd_binding **out)
{
    cd_bind_timings first = {.struct_size = sizeof first}, second = {.struct_size = sizeof second};
    cd_binding *b = NULL;
    cd_status st = cd_bind(ctx, cage, mv, nmv, &b);
    if (st == CD_OK) st = cd_binding_timings(ctx, b, &first);
    if (st != CD_OK) {
        cd_binding_destroy(b);
        return st;
    }
    const char *how = first.kernel_cache == CD_KERNELS_BUILT    ? "built now: PoCL's kernel cache was cold; later runs "
                                                                  "load them from it"
                      : first.kernel_cache == CD_KERNELS_CACHED ? "loaded from PoCL's kernel cache"
                                                                : "built or loaded from the OpenCL cache";
    printf("first bind %.3f s: kernels %.3f s (%s), bind %.3f s\n", first.total - first.device, first.kernels, how,
           first.bind); /* the device was set up above */
    cd_binding_destroy(b);
    b = NULL;
    st = cd_bind(ctx, cage, mv, nmv, &b);
    if (st == CD_OK) st = cd_binding_timings(ctx, b, &second);
    if (st != CD_OK) {
        cd_binding_destroy(b);
        return st;
    }
    printf("bind %.3f s (%.1f M vertex-triangle pairs/s: %d vertices x %d cage triangles), a second bind: the "
           "kernels are built once per process\n",
           second.bind, (double)second.pairs / second.bind / 1e6, nmv, nct);
    *out = b;
    return CD_OK;
}

/* The three posed cages of pose(), each with the model through it. */
static cd_status demo_poses(cd_context *ctx, const cd_binding *b, const char *dir, const double *cv, const int32_t *ct,
                            int32_t nct, const int32_t *mt, int32_t nmt, double *out)
{
    const int32_t nmv = (int32_t)cd_binding_point_count(b);
    const char *poses[] = {"bend", "twist", "bulge"};
    double dc[3 * 4 * RINGS];
    char *path = NULL;
    cd_status st = CD_OK;
    for (int p = 0; p < 3 && st == CD_OK; p++) {
        pose(poses[p], cv, 4 * RINGS, dc);
        char name[64];
        snprintf(name, sizeof name, "cage_%s.obj", poses[p]);
        free(path);
        path = join(dir, name);
        if ((st = cd_write_obj(ctx, path, dc, 4 * RINGS, ct, nct)) != CD_OK) break;
        double t3 = cli_now();
        if ((st = cd_evaluate(ctx, b, dc, CAGE_LEN(b), out, 3 * (size_t)nmv)) != CD_OK) break;
        double t4 = cli_now();
        snprintf(name, sizeof name, "model_%s.obj", poses[p]);
        free(path);
        path = join(dir, name);
        if ((st = cd_write_obj(ctx, path, out, nmv, mt, nmt)) != CD_OK) break;
        printf("pose %-6s interpolation %.2f ms, wrote %s in %.2f s\n", poses[p], 1e3 * (t4 - t3), path,
               cli_now() - t4);
    }
    free(path);
    return st;
}

/* A pose from handles: hold the left ring, lift and turn the right one; the
 * cage solver (ARAP, factored once) moves the rest of the cage. */
static cd_status demo_lift(cd_context *ctx, const cd_cage *cage, const cd_binding *b, const char *dir, const double *cv,
                           const int32_t *ct, int32_t nct, const int32_t *mt, int32_t nmt, double *out)
{
    const int32_t nmv = (int32_t)cd_binding_point_count(b);
    int32_t handles[8];
    double targets[24], dc[3 * 4 * RINGS];
    for (int k = 0; k < 4; k++) {
        handles[k] = k;
        handles[4 + k] = 4 * (RINGS - 1) + k;
        memcpy(targets + 3 * k, cv + 3 * k, sizeof(double) * 3);
        const double *p = cv + 3 * (4 * (RINGS - 1) + k);
        double a = 0.6; /* radians about x, plus a lift */
        targets[3 * (4 + k)] = p[0] - 0.4;
        targets[3 * (4 + k) + 1] = p[1] * cos(a) - p[2] * sin(a) + 1.2;
        targets[3 * (4 + k) + 2] = p[1] * sin(a) + p[2] * cos(a);
    }
    cd_solver_options so;
    cd_solver_options_init(&so);
    so.method = CD_METHOD_ARAP;
    cd_solver *solver = NULL;
    double t3 = cli_now();
    cd_status st = cd_solver_create(ctx, cage, handles, 8, &so, &solver);
    if (st == CD_OK) st = cd_solver_solve(ctx, solver, targets, TARGETS_LEN(solver), dc, 3 * 4 * RINGS);
    int iterations = solver ? cd_solver_last_iterations(solver) : 0;
    cd_solver_destroy(solver);
    if (st != CD_OK) return st;
    double t4 = cli_now();
    if ((st = cd_evaluate(ctx, b, dc, CAGE_LEN(b), out, 3 * (size_t)nmv)) != CD_OK) return st;
    double t5 = cli_now();
    char *path = join(dir, "cage_lift.obj");
    st = cd_write_obj(ctx, path, dc, 4 * RINGS, ct, nct);
    free(path);
    if (st != CD_OK) return st;
    path = join(dir, "model_lift.obj");
    st = cd_write_obj(ctx, path, out, nmv, mt, nmt);
    if (st == CD_OK)
        printf("pose lift   8 handles, ARAP cage solve %.2f ms (%d iterations), interpolation %.2f ms, wrote %s\n",
               1e3 * (t4 - t3), iterations, 1e3 * (t5 - t4), path);
    free(path);
    return st;
}

int cmd_demo(int argc, char **argv)
{
    cli_options o;
    int npos;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    if (npos) return cli_usage_error("demo takes no file arguments (use -o DIR)");
    const char *dir = o.output ? o.output : "demo_out";
    if (mkdir(dir, 0777) != 0 && errno != EEXIST) {
        fprintf(stderr, "%s: cannot create %s: %s\n", cli_program, dir, strerror(errno));
        return EXIT_RESOURCE;
    }
    cd_context *ctx;
    if (cli_context(&o, &ctx) != CD_OK) return EXIT_USAGE;
    char dev[1024]; /* device descriptions are shorter; a longer one is refused with its size */
    double t0 = cli_now();
    cd_status st = cd_device_name(ctx, dev, sizeof dev, NULL);
    if (st != CD_OK) {
        int c = cli_report(ctx, st, NULL);
        cd_context_destroy(ctx);
        return c;
    }
    printf("device: %s (set up in %.3f s)\n", dev, cli_now() - t0);
    double *mv;
    int32_t nmv, nmt, *mt;
    double t_model = cli_now();
    make_model(400, 250, &mv, &nmv, &mt, &nmt);
    double cv[3 * 4 * RINGS];
    int32_t ct[3 * 8 * RINGS], nct;
    make_cage(cv, ct, &nct);
    printf("model: bumpy tube, %d vertices, %d triangles; cage: %d vertices, %d triangles (%.2f s to build)\n", nmv,
           nmt, 4 * RINGS, nct, cli_now() - t_model);
    int code = EXIT_OK;
    cd_cage *cage = NULL;
    cd_binding *b = NULL;
    double *out = malloc(sizeof(double) * 3 * (size_t)nmv), dc[3 * 4 * RINGS];
    char *path = join(dir, "model.obj");
    if ((st = cd_write_obj(ctx, path, mv, nmv, mt, nmt)) != CD_OK) goto fail;
    free(path);
    path = join(dir, "cage.obj");
    if ((st = cd_write_obj(ctx, path, cv, 4 * RINGS, ct, nct)) != CD_OK) goto fail;
    if ((st = cd_cage_create(ctx, cv, 4 * RINGS, ct, nct, &cage, NULL)) != CD_OK) goto fail;
    if ((st = demo_bind(ctx, cage, mv, nmv, nct, &b)) != CD_OK) goto fail;
    if ((st = cd_binding_set_triangles(ctx, b, mt, nmt)) != CD_OK) goto fail;
    /* linear precision: an affine map of the cage maps the model the same way */
    for (int i = 0; i < 3 * 4 * RINGS; i++) dc[i] = 2 * cv[i] + (i % 3 + 1);
    if ((st = cd_evaluate(ctx, b, dc, CAGE_LEN(b), out, 3 * (size_t)nmv)) != CD_OK) goto fail;
    double err = 0;
    for (int32_t i = 0; i < 3 * nmv; i++) err = fmax(err, fabs(out[i] - (2 * mv[i] + (i % 3 + 1))));
    printf("scaled and moved cage maps the model the same way to %.2g (bounding-box diagonal %.2f)\n", err,
           sqrt(4 * HALF_LENGTH * HALF_LENGTH + 2 * 0.9 * 0.9));
    if ((st = demo_poses(ctx, b, dir, cv, ct, nct, mt, nmt, out)) != CD_OK) goto fail;
    if ((st = demo_lift(ctx, cage, b, dir, cv, ct, nct, mt, nmt, out)) != CD_OK) goto fail;
    free(path);
    path = join(dir, "model.cgb");
    if ((st = cd_binding_save(ctx, b, path)) != CD_OK) goto fail;
    printf("bind file %s; try: cagedeform apply %s %s/cage_bend.obj -o bent.obj\n", path, path, dir);
    printf("total %.2f s\n", cli_now() - t0);
    goto done;
fail:
    code = cli_report(ctx, st, "demo");
done:
    free(path);
    free(out);
    free(mv);
    free(mt);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    return code;
}
