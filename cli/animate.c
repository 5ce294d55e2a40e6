/* `cagedeform animate`, `render`, `pc2-merge`, `pc2-info`.
 *
 * Pipeline per frame: keyframes -> handle targets (scene.c) -> cage solve
 * (one cd_solver for the run: factored once) -> model positions -> writer
 * threads (PC2 samples with pwrite at their offset, OBJ files through
 * cd_mesh_save_obj, atomic).  Frames are computed in batches aligned to the
 * scene's frame numbers and handed to the writers through a bounded queue of
 * batch buffers, so writing overlaps computing.
 *
 * Model positions come either directly (cd_evaluate_batch: several frames
 * per pass over the weights) or through the affine shortcut: with the
 * linear (Laplacian) cage solve the deformed model is affine in the handle
 * targets, V*(u) = V*(u0) + sum_k M_k (u - u0)_k, where the response M_k is
 * the model moved by the cage's response to a unit change of handle
 * coordinate k (solved once at the start).  A frame then costs
 * points x handles instead of points x cage vertices.  When the responses
 * separate per coordinate (they do for the Laplacian solver: one matrix for
 * x, y and z), one scalar field per handle suffices.  Every frame's result
 * depends only on its own targets, never on the frames before it, so runs
 * over different frame ranges give the same bytes. */
#include "autocage_cmd.h"
#include "common.h"
#include "pc2.h"
#include "render.h"
#include "scene.h"
#include "scene_outputs.h"
#include "outputs.h"
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define BATCH 8     /* frames per batch (aligned to scene frame numbers) */
#define BLK 256     /* points per block of the affine kernel */

enum { EVAL_AUTO, EVAL_DIRECT, EVAL_AFFINE };
enum { MODE_DIRECT, MODE_AFFINE_SEPARABLE, MODE_AFFINE_GENERAL };

typedef struct anim_model {
    const scene_model *sm;
    cd_mesh *mesh;          /* NULL for a bind-file-only model */
    cd_binding *binding;
    int64_t n;
    size_t npad;            /* n rounded up to BLK */
    float *base;            /* affine: 3 planar arrays of npad (x, y, z) */
    float *resp;            /* separable: handles x npad; general: 3 handles x 3 x npad */
} anim_model;

typedef struct anim {
    scene *sc;
    cd_context *ctx;
    cli_options *o;
    cli_mesh cm;            /* the cage file (topology as in the file) */
    cd_cage *cage;
    int32_t m;              /* cage vertices */
    const double *rest;     /* rest cage */
    cd_solver *solver;
    double *rest_targets;   /* handles x 3 */
    anim_model *models;
    int nm;
    int mode;
} anim;

/* ------------------------------------------------------------------ */
/* Engine                                                               */

static void anim_close(anim *a)
{
    for (int i = 0; i < a->nm; i++) {
        cd_mesh_destroy(a->models[i].mesh);
        cd_binding_destroy(a->models[i].binding);
        free(a->models[i].base);
        free(a->models[i].resp);
    }
    free(a->models);
    cd_solver_destroy(a->solver);
    cd_cage_destroy(a->cage);
    cli_mesh_free(&a->cm);
    free(a->rest_targets);
    memset(a, 0, sizeof *a);
}

static int scene_error(const scene *sc, const char *path, cd_context *ctx, cd_status st)
{
    fprintf(stderr, "%s: %s: %s: %s\n", cli_program, sc->file, path, cd_last_error(ctx)[0] ? cd_last_error(ctx) : cd_status_name(st));
    return cli_exit_code(st);
}

/* The bound model must be the scene's cage and (if given) the model. */
static int check_loaded_binding(anim *a, int i)
{
    anim_model *am = &a->models[i];
    const scene *sc = a->sc;
    char path[64];
    snprintf(path, sizeof path, "models[%d].bind", i);
    cd_status st = cd_binding_check_cage(a->ctx, am->binding, a->cm.vertices, a->cm.vertex_count, a->cm.triangles,
                                         a->cm.triangle_count);
    if (st != CD_OK) {
        fprintf(stderr, "%s: %s: %s: %s was bound to another cage: %s\n", cli_program, sc->file, path,
                am->sm->bind, cd_last_error(a->ctx));
        return EXIT_INPUT;
    }
    const double *bc = cd_binding_rest_cage(am->binding);
    for (int32_t k = 0; k < 3 * a->m; k++)
        if (fabs(bc[k] - a->rest[k]) > 1e-9 * (fabs(a->rest[k]) + 1)) {
            fprintf(stderr, "%s: %s: %s: %s was bound to another cage (vertex %d is elsewhere)\n", cli_program, sc->file,
                    path, am->sm->bind, k / 3);
            return EXIT_INPUT;
        }
    if (am->mesh) {
        int32_t n = cd_mesh_vertex_count(am->mesh);
        const double *mv = cd_mesh_vertices(am->mesh), *bv = cd_binding_rest_points(am->binding);
        if (n != cd_binding_point_count(am->binding)) {
            fprintf(stderr, "%s: %s: %s: %s has %d vertices, %s was bound with %lld: not the bound model\n", cli_program,
                    sc->file, path, am->sm->path, n, am->sm->bind, (long long)cd_binding_point_count(am->binding));
            return EXIT_INPUT;
        }
        for (int64_t k = 0; k < 3 * (int64_t)n; k++)
            if (fabs(mv[k] - bv[k]) > 1e-6 * (fabs(bv[k]) + 1)) {
                fprintf(stderr, "%s: %s: %s: vertex %lld of %s is not where it was when %s was bound: not the bound model\n",
                        cli_program, sc->file, path, (long long)(k / 3 + 1), am->sm->path, am->sm->bind);
                return EXIT_INPUT;
            }
    }
    return EXIT_OK;
}

static int compute_affine(anim *a);

/* Loads the cage and the models, binds, builds the solver.  Nothing is
 * written.  Returns an exit code (message printed). */
static int anim_open(anim *a, scene *sc, cd_context *ctx, cli_options *o, int eval, const cli_autocage_args *ac)
{
    memset(a, 0, sizeof *a);
    a->sc = sc;
    a->ctx = ctx;
    a->o = o;
    char err[4096];
    if (scene_check_files(sc, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", cli_program, err);
        return EXIT_RESOURCE;
    }
    cd_status st;
    if (ac && ac->autocage) {
        /* --autocage N: the cage is made from the first model (deterministic,
         * so `cagedeform autocage --triangles N` shows the vertex numbers that
         * the scene's groups refer to) */
        if (!sc->models[0].path) {
            fprintf(stderr, "%s: %s: --autocage needs models[0].path (a mesh to make the cage from)\n", cli_program, sc->file);
            return EXIT_USAGE;
        }
        cd_mesh *first = NULL;
        st = cd_mesh_load_obj(ctx, sc->models[0].path, &first);
        if (st != CD_OK) return scene_error(sc, "models[0].path", ctx, st);
        st = cli_autocage_make(ctx, o, first, sc->models[0].path, ac, &a->cm);
        cd_mesh_destroy(first);
        if (st != CD_OK) return cli_report(ctx, st, "autocage");
        free(sc->cage);
        sc->cage = strdup("(autocage)");
    } else if (!sc->cage) {
        fprintf(stderr, "%s: %s: needs \"cage\" (an OBJ file), or run with --autocage N\n", cli_program, sc->file);
        return EXIT_INPUT;
    } else {
        st = cli_load_cage_mesh(ctx, sc->cage, 0, NULL, &a->cm);
        if (st != CD_OK) return scene_error(sc, "cage", ctx, st);
    }
    cd_cage_report rep = {.struct_size = sizeof rep};
    st = cd_cage_create(ctx, a->cm.vertices, a->cm.vertex_count, a->cm.triangles, a->cm.triangle_count, &a->cage, &rep);
    if (st != CD_OK) {
        fprintf(stderr, "%s: %s: cage: %s: %s\n", cli_program, sc->file, sc->cage, cd_last_error(ctx));
        return cli_exit_code(st);
    }
    if (rep.flipped) cli_note(o, "cage %s was oriented inward; flipped it\n", sc->cage);
    a->m = cd_cage_vertex_count(a->cage);
    a->rest = a->cm.vertices;
    if (scene_check_cage(sc, a->rest, a->m, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", cli_program, err);
        return EXIT_INPUT;
    }
    a->nm = sc->model_count;
    a->models = calloc((size_t)a->nm, sizeof *a->models);
    a->rest_targets = malloc(sizeof(double) * 3 * (size_t)sc->handle_count);
    if (!a->models || !a->rest_targets) { fprintf(stderr, "%s: out of memory\n", cli_program); return EXIT_RESOURCE; }
    for (int32_t h = 0; h < sc->handle_count; h++)
        memcpy(a->rest_targets + 3 * h, a->rest + 3 * (size_t)sc->handles[h], 3 * sizeof(double));
    /* the solver first: a bad handle set fails before the (long) binds */
    st = cd_solver_create(ctx, a->cage, sc->handles, sc->handle_count, &sc->solver, &a->solver);
    if (st != CD_OK) return scene_error(sc, "solver", ctx, st);
    for (int i = 0; i < a->nm; i++) {
        anim_model *am = &a->models[i];
        am->sm = &sc->models[i];
        char path[64];
        if (am->sm->path) {
            snprintf(path, sizeof path, "models[%d].path", i);
            st = cd_mesh_load_obj(ctx, am->sm->path, &am->mesh);
            if (st != CD_OK) return scene_error(sc, path, ctx, st);
        }
        if (am->sm->bind) {
            snprintf(path, sizeof path, "models[%d].bind", i);
            st = cd_binding_load(ctx, am->sm->bind, &am->binding);
            if (st != CD_OK) return scene_error(sc, path, ctx, st);
            int code = check_loaded_binding(a, i);
            if (code != EXIT_OK) return code;
        } else {
            snprintf(path, sizeof path, "models[%d]", i);
            st = cli_bind_model(ctx, o, a->cage, am->mesh, am->sm->path, &am->binding);
            if (st != CD_OK) return scene_error(sc, path, ctx, st);
        }
        am->n = cd_binding_point_count(am->binding);
        am->npad = ((size_t)am->n + BLK - 1) / BLK * BLK;
        if (am->npad == 0) am->npad = BLK;
    }
    a->mode = MODE_DIRECT;
    if (eval != EVAL_DIRECT) {
        if (sc->solver.method != CD_METHOD_LAPLACIAN) {
            if (eval == EVAL_AFFINE)
                return cli_usage_error("--evaluation affine needs the linear solver (\"method\": \"laplacian\"); ARAP is not affine in the targets");
        } else {
            int code = compute_affine(a);
            if (code != EXIT_OK) return code;
            if (a->mode != MODE_DIRECT && eval == EVAL_AUTO) {
                /* cost per point and frame: direct 3 m, separable 3 h, general 9 h */
                double h = sc->handle_count, direct = 3.0 * a->m;
                double affine = a->mode == MODE_AFFINE_SEPARABLE ? 3 * h : 9 * h;
                if (affine >= direct) {
                    a->mode = MODE_DIRECT;
                    for (int i = 0; i < a->nm; i++) {
                        free(a->models[i].base);
                        free(a->models[i].resp);
                        a->models[i].base = a->models[i].resp = NULL;
                    }
                }
            }
        }
    }
    return EXIT_OK;
}

/* Solver responses to unit handle coordinates, then the models' responses. */
static int compute_affine(anim *a)
{
    const scene *sc = a->sc;
    int32_t nh = sc->handle_count, m = a->m;
    size_t mv = 3 * (size_t)m;
    double *u = malloc(sizeof(double) * 3 * (size_t)nh);
    double *p0 = malloc(sizeof(double) * mv);
    double *R = malloc(sizeof(double) * mv * 3 * (size_t)nh); /* response of each handle coordinate */
    double *cage = malloc(sizeof(double) * mv);
    if (!u || !p0 || !R || !cage) {
        free(u); free(p0); free(R); free(cage);
        fprintf(stderr, "%s: out of memory\n", cli_program);
        return EXIT_RESOURCE;
    }
    double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    for (int32_t i = 0; i < m; i++)
        for (int k = 0; k < 3; k++) {
            lo[k] = fmin(lo[k], a->rest[3 * i + k]);
            hi[k] = fmax(hi[k], a->rest[3 * i + k]);
        }
    double step = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) + (hi[2] - lo[2]) * (hi[2] - lo[2]));
    int code = EXIT_OK;
    cd_status st = cd_solver_solve(a->ctx, a->solver, a->rest_targets, TARGETS_LEN(a->solver), p0, mv);
    for (int32_t k = 0; k < 3 * nh && st == CD_OK; k++) {
        memcpy(u, a->rest_targets, sizeof(double) * 3 * (size_t)nh);
        u[k] += step;
        double *r = R + (size_t)k * mv;
        st = cd_solver_solve(a->ctx, a->solver, u, TARGETS_LEN(a->solver), r, mv);
        for (size_t i = 0; i < mv && st == CD_OK; i++) r[i] = (r[i] - p0[i]) / step;
    }
    if (st != CD_OK) { code = scene_error(sc, "solver", a->ctx, st); goto out; }
    /* separable: handle h's x response moves x only, and its y and z responses are the same field */
    int separable = 1;
    for (int32_t h = 0; h < nh && separable; h++) {
        const double *rx = R + (size_t)(3 * h) * mv, *ry = rx + mv, *rz = ry + mv;
        double scale = 0;
        for (int32_t i = 0; i < m; i++) scale = fmax(scale, fabs(rx[3 * i]));
        double tol = 1e-9 * (scale + 1e-300);
        for (int32_t i = 0; i < m && separable; i++) {
            if (fabs(rx[3 * i + 1]) > tol || fabs(rx[3 * i + 2]) > tol || fabs(ry[3 * i]) > tol ||
                fabs(ry[3 * i + 2]) > tol || fabs(rz[3 * i]) > tol || fabs(rz[3 * i + 1]) > tol ||
                fabs(ry[3 * i + 1] - rx[3 * i]) > tol || fabs(rz[3 * i + 2] - rx[3 * i]) > tol)
                separable = 0;
        }
    }
    a->mode = separable ? MODE_AFFINE_SEPARABLE : MODE_AFFINE_GENERAL;
    int fields = separable ? nh : 9 * nh; /* planar float fields per model */
    for (int mi = 0; mi < a->nm && code == EXIT_OK; mi++) {
        anim_model *am = &a->models[mi];
        size_t n = (size_t)am->n, np = am->npad;
        double *out = malloc(sizeof(double) * 3 * (n ? n : 1));
        am->base = calloc(3 * np, sizeof(float));
        am->resp = calloc((size_t)fields * np, sizeof(float));
        if (!out || !am->base || !am->resp) {
            free(out);
            fprintf(stderr, "%s: out of memory for the affine responses (%.1f MiB)\n", cli_program,
                    (double)fields * np * 4 / 1048576.0);
            code = EXIT_RESOURCE;
            break;
        }
        const double *V = cd_binding_rest_points(am->binding);
        st = cd_evaluate(a->ctx, am->binding, p0, CAGE_LEN(am->binding), out, 3 * n);
        for (size_t p = 0; p < n && st == CD_OK; p++)
            for (int c = 0; c < 3; c++) am->base[(size_t)c * np + p] = (float)out[3 * p + c];
        for (int32_t k = 0; k < 3 * nh && st == CD_OK; k++) {
            if (separable && k % 3) continue;
            const double *r = R + (size_t)k * mv;
            for (size_t i = 0; i < mv; i++) cage[i] = a->rest[i] + step * r[i];
            st = cd_evaluate(a->ctx, am->binding, cage, CAGE_LEN(am->binding), out, 3 * n);
            if (st != CD_OK) break;
            if (separable) {
                float *f = am->resp + (size_t)(k / 3) * np;
                for (size_t p = 0; p < n; p++) f[p] = (float)((out[3 * p] - V[3 * p]) / step);
            } else {
                for (int c = 0; c < 3; c++) {
                    float *f = am->resp + ((size_t)k * 3 + (size_t)c) * np;
                    for (size_t p = 0; p < n; p++) f[p] = (float)((out[3 * p + c] - V[3 * p + c]) / step);
                }
            }
        }
        free(out);
        if (st != CD_OK) code = cli_report(a->ctx, st, "affine responses");
    }
out:
    free(u);
    free(p0);
    free(R);
    free(cage);
    return code;
}

/* Wider vectors where the machine has them.  The results are the same
 * bytes on every machine: each value is the same sequence of float
 * multiplies and adds (C99 mode does not contract them into FMAs). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define AFFINE_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define AFFINE_CLONES
#endif

/* Affine kernel: count frames of one model.  d: count x handles x 3
 * (target - rest target); out[f]: n x 3 interleaved.  The arithmetic of a
 * frame does not depend on the other frames of the batch. */
AFFINE_CLONES static void affine_frames(const anim *a, const anim_model *am, int count, const float *d, float *const *out)
{
    int32_t nh = a->sc->handle_count;
    size_t n = (size_t)am->n, np = am->npad;
    for (size_t p0 = 0; p0 < n; p0 += BLK) { /* the arrays are padded to np, a multiple of BLK */
        size_t len = n - p0 < BLK ? n - p0 : BLK;
        for (int f = 0; f < count; f++) {
            float x[BLK], y[BLK], z[BLK];
            memcpy(x, am->base + p0, sizeof x);
            memcpy(y, am->base + np + p0, sizeof y);
            memcpy(z, am->base + 2 * np + p0, sizeof z);
            const float *df = d + (size_t)f * 3 * (size_t)nh;
            if (a->mode == MODE_AFFINE_SEPARABLE) {
                for (int32_t h = 0; h < nh; h++) {
                    const float *r = am->resp + (size_t)h * np + p0;
                    const float dx = df[3 * h], dy = df[3 * h + 1], dz = df[3 * h + 2];
                    for (int i = 0; i < BLK; i++) {
                        x[i] += r[i] * dx;
                        y[i] += r[i] * dy;
                        z[i] += r[i] * dz;
                    }
                }
            } else {
                for (int32_t k = 0; k < 3 * nh; k++) {
                    const float dk = df[k];
                    const float *rx = am->resp + ((size_t)k * 3) * np + p0, *ry = rx + np, *rz = ry + np;
                    for (int i = 0; i < BLK; i++) {
                        x[i] += rx[i] * dk;
                        y[i] += ry[i] * dk;
                        z[i] += rz[i] * dk;
                    }
                }
            }
            float *o = out[f] + 3 * p0;
            for (size_t i = 0; i < len; i++) {
                o[3 * i] = x[i];
                o[3 * i + 1] = y[i];
                o[3 * i + 2] = z[i];
            }
        }
    }
}

/* The deformed cage of a frame into cage (m x 3); targets (handles x 3). */
static cd_status anim_cage(anim *a, int frame, double *targets, double *cage)
{
    scene_targets(a->sc, a->rest, frame, targets);
    return cd_solver_solve(a->ctx, a->solver, targets, TARGETS_LEN(a->solver), cage, 3 * (size_t)a->m);
}

/* count frames from `frame` on: cages (count x m x 3) and model positions
 * (per model count x n x 3 floats, contiguous).  *failed_frame is set on
 * failure. */
static cd_status anim_frames(anim *a, int frame, int count, double *cages, float **model_out, double *targets,
                             float *d, int *failed_frame)
{
    int32_t nh = a->sc->handle_count;
    for (int f = 0; f < count; f++) {
        double *t = targets + (size_t)f * 3 * (size_t)nh;
        cd_status st = anim_cage(a, frame + f, t, cages + (size_t)f * 3 * (size_t)a->m);
        if (st != CD_OK) { *failed_frame = frame + f; return st; }
        for (int32_t k = 0; k < 3 * nh; k++) d[(size_t)f * 3 * (size_t)nh + (size_t)k] = (float)(t[k] - a->rest_targets[k]);
    }
    for (int mi = 0; mi < a->nm; mi++) {
        anim_model *am = &a->models[mi];
        if (a->mode == MODE_DIRECT) {
            cd_status st = cd_evaluate_batch(a->ctx, am->binding, count, cages,
                                             (size_t)count * CAGE_LEN(am->binding), model_out[mi],
                                             (size_t)count * 3 * (size_t)am->n);
            if (st != CD_OK) { *failed_frame = frame; return st; }
        } else {
            float *outs[BATCH];
            for (int f = 0; f < count; f++) outs[f] = model_out[mi] + (size_t)f * 3 * (size_t)am->n;
            affine_frames(a, am, count, d, outs);
        }
    }
    return CD_OK;
}

static const char *mode_name(int mode)
{
    return mode == MODE_DIRECT ? "direct (cd_evaluate_batch)"
           : mode == MODE_AFFINE_SEPARABLE ? "affine (one response field per handle)"
                                           : "affine (one response per handle coordinate)";
}

/* ------------------------------------------------------------------ */
/* Writers                                                              */

/* The double nearest to the shortest decimal that reads back as f (so the
 * OBJ text carries the PC2's float values in few digits). */
static double float_decimal(float f)
{
    static const double p10[19] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8, 1e9,
                                   1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18};
    if (f == 0 || !isfinite(f)) return (double)f;
    double a = fabs((double)f);
    if (a < 1e-9 || a >= 1e15) return (double)f;
    int e10 = 0; /* floor(log10(a)), give or take one: the loop below covers either */
    if (a >= 1)
        while (e10 < 15 && a >= p10[e10 + 1]) e10++;
    else
        while (e10 > -9 && a * p10[-e10] < 1) e10--;
    float fa = fabsf(f);
    for (int digits = 6; digits <= 10; digits++) {
        int k = digits - 1 - e10;
        if (k < 0) continue;
        if (k > 18) break;
        double s = a * p10[k];
        if (s >= 1e15) break;
        double d = (double)(int64_t)(s + 0.5) / p10[k];
        if ((float)d == fa) return f < 0 ? -d : d;
    }
    return (double)f;
}

typedef struct batch_buf {
    int index;     /* run index of the first frame */
    int frame;     /* its frame number */
    int count;
    float **model; /* per model count x n x 3 */
    double *cage;  /* count x m x 3 */
} batch_buf;

typedef struct pipeline pipeline;

typedef struct writer {
    pipeline *pl;
    int id;
    pthread_t thread;
    int started;
    cd_context *ctx;
    cd_mesh **meshes;     /* per model: the mesh this writer saves through */
    int own_meshes;
    double *dbuf;         /* largest model x 3 */
    float *cbuf;          /* cage x 3 floats */
} writer;

struct pipeline {
    anim *a;
    const char *out_base;
    int first_index_frame; /* frame number of run index 0 */
    int total;             /* frames in the run */
    pthread_mutex_t mu;
    pthread_cond_t cv;     /* any change */
    batch_buf *bufs;
    int nbufs;
    int *work, work_head, work_count;
    int *free_list, free_count;
    int closing;
    int stop;              /* an error: stop everything */
    unsigned char *done;   /* per run index */
    int done_count;
    int err_frame;
    char err_msg[4096];
    cd_status err_st;
    pc2_writer *pc2;       /* per model (if outputs.pc2) */
    pc2_writer cage_pc2;
    int have_pc2, have_cage_pc2;
    int obj_dir_per_frame, cage_dir_per_frame;
    writer *writers;
    int nwriters;
};

static volatile sig_atomic_t interrupted;
static void on_signal(int sig)
{
    (void)sig;
    interrupted = 1;
}

static void pl_fail(pipeline *pl, int frame, cd_status st, const char *msg)
{
    pthread_mutex_lock(&pl->mu);
    if (!pl->stop || frame < pl->err_frame) {
        pl->err_frame = frame;
        pl->err_st = st;
        snprintf(pl->err_msg, sizeof pl->err_msg, "%s", msg);
    }
    pl->stop = 1;
    pthread_cond_broadcast(&pl->cv);
    pthread_mutex_unlock(&pl->mu);
}

/* mkdir -p of the directory part of path */
static int make_parent_dirs(const char *path, char *err, size_t n)
{
    char buf[4096];
    snprintf(buf, sizeof buf, "%s", path);
    char *slash = strrchr(buf, '/');
    if (!slash || slash == buf) return 0;
    *slash = 0;
    for (char *p = buf + 1; *p; p++) {
        if (*p != '/') continue;
        *p = 0;
        if (mkdir(buf, 0777) != 0 && errno != EEXIST) {
            snprintf(err, n, "cannot create directory %.3000s: %s", buf, strerror(errno));
            return 1;
        }
        *p = '/';
    }
    if (mkdir(buf, 0777) != 0 && errno != EEXIST) {
        snprintf(err, n, "cannot create directory %.3000s: %s", buf, strerror(errno));
        return 1;
    }
    return 0;
}

static int write_frame(writer *w, const batch_buf *b, int f)
{
    pipeline *pl = w->pl;
    anim *a = pl->a;
    const scene *sc = a->sc;
    int frame = b->frame + f, index = b->index + f;
    char path[4096], err[4096];
    const double *cage = b->cage + (size_t)f * 3 * (size_t)a->m;
    for (int mi = 0; mi < a->nm; mi++) {
        const anim_model *am = &a->models[mi];
        const float *pos = b->model[mi] + (size_t)f * 3 * (size_t)am->n;
        if (pl->have_pc2 && pc2_write_sample(&pl->pc2[mi], index, pos, err, sizeof err)) {
            pl_fail(pl, frame, CD_ERR_IO, err);
            return 1;
        }
        if (sc->out_obj) {
            scene_output_path(sc->out_obj, pl->out_base, am->sm->name, frame, path, sizeof path);
            if (pl->obj_dir_per_frame && make_parent_dirs(path, err, sizeof err)) {
                pl_fail(pl, frame, CD_ERR_IO, err);
                return 1;
            }
            for (size_t i = 0; i < 3 * (size_t)am->n; i++) w->dbuf[i] = float_decimal(pos[i]);
            cd_status st;
            if (w->meshes[mi])
                st = cd_mesh_save_obj(w->ctx, w->meshes[mi], w->dbuf, MESH_LEN(w->meshes[mi]), path);
            else {
                int64_t nt = 0;
                const int32_t *t = cd_binding_triangles(am->binding, &nt);
                st = cd_write_obj(w->ctx, path, w->dbuf, (int32_t)am->n, t, (int32_t)nt);
            }
            if (st != CD_OK) {
                pl_fail(pl, frame, st, cd_last_error(w->ctx));
                return 1;
            }
        }
    }
    if (sc->out_cage_obj) {
        scene_output_path(sc->out_cage_obj, pl->out_base, NULL, frame, path, sizeof path);
        if (pl->cage_dir_per_frame && make_parent_dirs(path, err, sizeof err)) {
            pl_fail(pl, frame, CD_ERR_IO, err);
            return 1;
        }
        cd_status st = cd_write_obj(w->ctx, path, cage, a->cm.vertex_count, a->cm.triangles, a->cm.triangle_count);
        if (st != CD_OK) {
            pl_fail(pl, frame, st, cd_last_error(w->ctx));
            return 1;
        }
    }
    if (pl->have_cage_pc2) {
        for (int32_t i = 0; i < 3 * a->m; i++) w->cbuf[i] = (float)cage[i];
        if (pc2_write_sample(&pl->cage_pc2, index, w->cbuf, err, sizeof err)) {
            pl_fail(pl, frame, CD_ERR_IO, err);
            return 1;
        }
    }
    pthread_mutex_lock(&pl->mu);
    pl->done[index] = 1;
    pl->done_count++;
    pthread_cond_broadcast(&pl->cv);
    pthread_mutex_unlock(&pl->mu);
    return 0;
}

static void *writer_main(void *arg)
{
    writer *w = arg;
    pipeline *pl = w->pl;
    anim *a = pl->a;
    if (w->own_meshes) {
        /* a writer of its own needs meshes of its own (one thread per object) */
        for (int mi = 0; mi < a->nm; mi++) {
            if (!a->models[mi].mesh) continue;
            if (cd_mesh_load_obj(w->ctx, a->models[mi].sm->path, &w->meshes[mi]) != CD_OK) {
                pl_fail(pl, pl->first_index_frame, CD_ERR_IO, cd_last_error(w->ctx));
                break;
            }
        }
    }
    for (;;) {
        pthread_mutex_lock(&pl->mu);
        while (!pl->work_count && !pl->closing && !pl->stop) pthread_cond_wait(&pl->cv, &pl->mu);
        if (pl->stop || !pl->work_count) { /* error, or closed and drained */
            pthread_mutex_unlock(&pl->mu);
            break;
        }
        int bi = pl->work[pl->work_head];
        pl->work_head = (pl->work_head + 1) % pl->nbufs;
        pl->work_count--;
        pthread_mutex_unlock(&pl->mu);
        batch_buf *b = &pl->bufs[bi];
        for (int f = 0; f < b->count; f++) {
            pthread_mutex_lock(&pl->mu);
            int stop = pl->stop;
            pthread_mutex_unlock(&pl->mu);
            if (interrupted || stop) break; /* stop after the current frame */
            if (write_frame(w, b, f)) break;
        }
        pthread_mutex_lock(&pl->mu);
        pl->free_list[pl->free_count++] = bi;
        pthread_cond_broadcast(&pl->cv);
        pthread_mutex_unlock(&pl->mu);
    }
    return NULL;
}

typedef struct progress_line {
    int on;
    double t0, last;
    int shown;
} progress_line;

static void show_progress_line(progress_line *p, int done, int total, int final)
{
    if (!p->on) return;
    double t = cli_now();
    if (!final && t - p->last < 0.2) return;
    if (!final && t - p->t0 < 0.5) return;
    p->last = t;
    double el = t - p->t0, fps = el > 0 ? done / el : 0;
    double left = fps > 0 ? (total - done) / fps : 0;
    fprintf(stderr, "\ranimate: %d/%d frames  %.1f frames/s  %.1f s left   ", done, total, fps, left);
    p->shown = 1;
    if (final) fprintf(stderr, "\n");
}

/* ------------------------------------------------------------------ */
/* Commands                                                             */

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
    static const char *const opts[] = {"--method", "--laplacian", "--weight", "--exact", "--iterations",
                                       "--tolerance", "--handles", "--model", "--weld", NULL};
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

/* A batch whose positions overflow float (a PC2 would hold inf): bad
 * input, with the frame in *frame and the vertex in msg. */
static int overflowed(const anim *a, const batch_buf *b, int *frame, char *msg, size_t n)
{
    for (int mi = 0; mi < a->nm; mi++) {
        size_t per = 3 * (size_t)a->models[mi].n;
        int64_t i = cli_first_nonfinite_float(b->model[mi], per * (size_t)b->count);
        if (i < 0) continue;
        *frame = b->frame + (int)(i / (int64_t)per);
        int64_t v = i % (int64_t)per;
        snprintf(msg, n, "vertex %lld of model %s is not finite (coordinate %d overflows float): the deformed cage "
                 "is too large", (long long)(v / 3 + 1), a->models[mi].sm->name, (int)(v % 3) + 1);
        return 1;
    }
    return 0;
}

static int run_pipeline(anim *a, cli_options *o, const char *out_base, int first, int last, int nwriters)
{
    scene *sc = a->sc;
    pipeline pl;
    memset(&pl, 0, sizeof pl);
    pl.a = a;
    pl.out_base = out_base;
    pl.first_index_frame = first;
    pl.total = last - first + 1;
    pl.err_frame = -1;
    pl.nwriters = nwriters;
    pl.nbufs = nwriters + 3;
    int code = EXIT_OK;
    char err[4096], path[4096];
    pthread_mutex_init(&pl.mu, NULL);
    pthread_cond_init(&pl.cv, NULL);
    pl.bufs = calloc((size_t)pl.nbufs, sizeof *pl.bufs);
    pl.work = calloc((size_t)pl.nbufs, sizeof(int));
    pl.free_list = calloc((size_t)pl.nbufs, sizeof(int));
    pl.done = calloc((size_t)pl.total, 1);
    pl.pc2 = calloc((size_t)a->nm, sizeof *pl.pc2);
    pl.writers = calloc((size_t)nwriters, sizeof *pl.writers);
    int ok = pl.bufs && pl.work && pl.free_list && pl.done && pl.pc2 && pl.writers;
    size_t maxn = 1;
    for (int mi = 0; mi < a->nm; mi++)
        if ((size_t)a->models[mi].n > maxn) maxn = (size_t)a->models[mi].n;
    for (int i = 0; i < pl.nbufs && ok; i++) {
        batch_buf *b = &pl.bufs[i];
        b->model = calloc((size_t)a->nm, sizeof(float *));
        b->cage = malloc(sizeof(double) * BATCH * 3 * (size_t)a->m);
        ok = b->model && b->cage;
        for (int mi = 0; mi < a->nm && ok; mi++) {
            b->model[mi] = malloc(sizeof(float) * BATCH * 3 * (size_t)(a->models[mi].n ? a->models[mi].n : 1));
            ok = b->model[mi] != NULL;
        }
        pl.free_list[pl.free_count++] = i;
    }
    double *targets = malloc(sizeof(double) * BATCH * 3 * (size_t)sc->handle_count);
    float *d = malloc(sizeof(float) * BATCH * 3 * (size_t)sc->handle_count);
    ok = ok && targets && d;
    if (!ok) {
        fprintf(stderr, "%s: out of memory for the frame buffers\n", cli_program);
        code = EXIT_RESOURCE;
        goto cleanup;
    }
    /* output directories and point caches: from here on files appear */
    const char *patterns[4] = {sc->out_pc2, sc->out_obj, sc->out_cage_obj, sc->out_cage_pc2};
    for (int k = 0; k < 4 && code == EXIT_OK; k++) {
        if (!patterns[k]) continue;
        for (int mi = 0; mi < (k <= 1 ? a->nm : 1) && code == EXIT_OK; mi++) {
            scene_output_path(patterns[k], out_base, a->models[mi].sm->name, first, path, sizeof path);
            if (make_parent_dirs(path, err, sizeof err)) {
                fprintf(stderr, "%s: %s\n", cli_program, err);
                code = EXIT_RESOURCE;
            }
        }
    }
    if (code != EXIT_OK) goto cleanup;
    if (sc->out_obj) {
        const char *s = strrchr(sc->out_obj, '/');
        pl.obj_dir_per_frame = s && memchr(sc->out_obj, '{', (size_t)(s - sc->out_obj)) != NULL;
    }
    if (sc->out_cage_obj) {
        const char *s = strrchr(sc->out_cage_obj, '/');
        pl.cage_dir_per_frame = s && memchr(sc->out_cage_obj, '{', (size_t)(s - sc->out_cage_obj)) != NULL;
    }
    if (sc->out_pc2) {
        for (int mi = 0; mi < a->nm; mi++) {
            scene_output_path(sc->out_pc2, out_base, a->models[mi].sm->name, first, path, sizeof path);
            if (pc2_create(&pl.pc2[mi], path, (int32_t)a->models[mi].n, (float)first, 1.0f, err, sizeof err)) {
                fprintf(stderr, "%s: %s\n", cli_program, err);
                for (int k = 0; k < mi; k++) pc2_abort(&pl.pc2[k]);
                code = EXIT_RESOURCE;
                goto cleanup;
            }
        }
        pl.have_pc2 = 1;
    }
    if (sc->out_cage_pc2) {
        scene_output_path(sc->out_cage_pc2, out_base, NULL, first, path, sizeof path);
        if (pc2_create(&pl.cage_pc2, path, a->m, (float)first, 1.0f, err, sizeof err)) {
            fprintf(stderr, "%s: %s\n", cli_program, err);
            if (pl.have_pc2)
                for (int k = 0; k < a->nm; k++) pc2_abort(&pl.pc2[k]);
            pl.have_pc2 = 0;
            code = EXIT_RESOURCE;
            goto cleanup;
        }
        pl.have_cage_pc2 = 1;
    }
    /* writers */
    for (int i = 0; i < nwriters && code == EXIT_OK; i++) {
        writer *w = &pl.writers[i];
        w->pl = &pl;
        w->id = i;
        cd_context_options co = o->ctx;
        co.progress = NULL;
        co.log = NULL;
        char cerr[512];
        w->meshes = calloc((size_t)a->nm, sizeof(cd_mesh *));
        w->dbuf = sc->out_obj ? malloc(sizeof(double) * 3 * maxn) : NULL;
        w->cbuf = malloc(sizeof(float) * 3 * (size_t)a->m);
        if (!w->meshes || !w->cbuf || (sc->out_obj && !w->dbuf) ||
            cd_context_create(&co, &w->ctx, cerr, sizeof cerr) != CD_OK) {
            fprintf(stderr, "%s: cannot start writer %d\n", cli_program, i);
            code = EXIT_RESOURCE;
            break;
        }
        w->own_meshes = i > 0 && sc->out_obj != NULL;
        if (!w->own_meshes)
            for (int mi = 0; mi < a->nm; mi++) w->meshes[mi] = a->models[mi].mesh;
        if (pthread_create(&w->thread, NULL, writer_main, w) != 0) {
            fprintf(stderr, "%s: cannot start writer thread %d\n", cli_program, i);
            code = EXIT_RESOURCE;
            break;
        }
        w->started = 1;
    }

    struct sigaction sa, old_int, old_term, old_hup;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sa.sa_flags = SA_RESTART | SA_RESETHAND; /* a second Ctrl-C ends the process at once */
    sigemptyset(&sa.sa_mask);
    interrupted = 0;
    sigaction(SIGINT, &sa, &old_int);
    sigaction(SIGTERM, &sa, &old_term);
    sigaction(SIGHUP, &sa, &old_hup); /* a closed terminal or session: like SIGTERM */

    progress_line prog = {!o->quiet && isatty(2), cli_now(), 0, 0};
    double t0 = cli_now();
    int next = first;
    while (code == EXIT_OK && next <= last) {
        /* batches aligned to the scene's frame numbers */
        int off = (next - sc->start) % BATCH;
        int count = BATCH - off;
        if (next + count - 1 > last) count = last - next + 1;
        pthread_mutex_lock(&pl.mu);
        while (!pl.free_count && !pl.stop && !interrupted) {
            struct timespec ts;
            clock_gettime(CLOCK_REALTIME, &ts);
            ts.tv_nsec += 200000000L;
            if (ts.tv_nsec >= 1000000000L) { ts.tv_sec++; ts.tv_nsec -= 1000000000L; }
            pthread_cond_timedwait(&pl.cv, &pl.mu, &ts);
            int dc = pl.done_count;
            pthread_mutex_unlock(&pl.mu);
            show_progress_line(&prog, dc, pl.total, 0);
            pthread_mutex_lock(&pl.mu);
        }
        if (pl.stop || interrupted) { pthread_mutex_unlock(&pl.mu); break; }
        int bi = pl.free_list[--pl.free_count];
        int dc = pl.done_count;
        pthread_mutex_unlock(&pl.mu);
        show_progress_line(&prog, dc, pl.total, 0);
        batch_buf *b = &pl.bufs[bi];
        b->index = next - first;
        b->frame = next;
        b->count = count;
        int failed = next;
        cd_status st = anim_frames(a, next, count, b->cage, b->model, targets, d, &failed);
        char omsg[512];
        int over = st == CD_OK && overflowed(a, b, &failed, omsg, sizeof omsg);
        if (over) st = CD_ERR_INPUT;
        pthread_mutex_lock(&pl.mu);
        if (st != CD_OK) {
            pl.free_list[pl.free_count++] = bi;
            pthread_mutex_unlock(&pl.mu);
            pl_fail(&pl, failed, st, over ? omsg : cd_last_error(a->ctx));
            break;
        }
        pl.work[(pl.work_head + pl.work_count) % pl.nbufs] = bi;
        pl.work_count++;
        pthread_cond_broadcast(&pl.cv);
        pthread_mutex_unlock(&pl.mu);
        next += count;
    }
    pthread_mutex_lock(&pl.mu);
    pl.closing = 1;
    pthread_cond_broadcast(&pl.cv);
    while (code == EXIT_OK && (pl.work_count || pl.free_count < pl.nbufs) && !pl.stop) {
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        ts.tv_nsec += 200000000L;
        if (ts.tv_nsec >= 1000000000L) { ts.tv_sec++; ts.tv_nsec -= 1000000000L; }
        pthread_cond_timedwait(&pl.cv, &pl.mu, &ts);
        int dc = pl.done_count;
        pthread_mutex_unlock(&pl.mu);
        show_progress_line(&prog, dc, pl.total, 0);
        pthread_mutex_lock(&pl.mu);
    }
    pthread_mutex_unlock(&pl.mu);
    for (int i = 0; i < nwriters; i++)
        if (pl.writers[i].started) pthread_join(pl.writers[i].thread, NULL);
    double t1 = cli_now();
    sigaction(SIGINT, &old_int, NULL);
    sigaction(SIGTERM, &old_term, NULL);
    sigaction(SIGHUP, &old_hup, NULL);
    if (prog.shown) show_progress_line(&prog, pl.done_count, pl.total, 1);

    int prefix = 0;
    while (prefix < pl.total && pl.done[prefix]) prefix++;
    int complete = prefix == pl.total && code == EXIT_OK && !pl.stop;
    /* point caches: whole, or (after an error or a signal) the finished frames from the first on */
    int wrote_pc2 = 0, pc2_failed = 0;
    if (pl.have_pc2)
        for (int mi = 0; mi < a->nm; mi++) {
            if (pc2_finish(&pl.pc2[mi], prefix, err, sizeof err)) {
                fprintf(stderr, "%s: %s\n", cli_program, err);
                if (code == EXIT_OK) code = EXIT_RESOURCE;
                complete = 0;
                pc2_failed = 1;
            } else if (prefix > 0)
                wrote_pc2 = 1;
        }
    if (pl.have_cage_pc2) {
        if (pc2_finish(&pl.cage_pc2, prefix, err, sizeof err)) {
            fprintf(stderr, "%s: %s\n", cli_program, err);
            if (code == EXIT_OK) code = EXIT_RESOURCE;
            complete = 0;
            pc2_failed = 1;
        } else if (prefix > 0)
            wrote_pc2 = 1;
    }
    pl.have_pc2 = pl.have_cage_pc2 = 0;
    if (pl.stop && pl.err_frame >= 0) {
        fprintf(stderr, "%s: animate: frame %d failed: %s\n", cli_program, pl.err_frame, pl.err_msg);
        if (code == EXIT_OK) code = cli_exit_code(pl.err_st);
    }
    if (code == EXIT_OK && interrupted && !complete) {
        fprintf(stderr, "%s: animate: interrupted after %d of %d frames\n", cli_program, pl.done_count, pl.total);
        code = EXIT_CANCELLED;
    }
    if (!complete && pc2_failed) {
        /* a point cache that could not be finished holds nothing: the
         * whole range must run again (OBJ frames written so far are whole) */
        fprintf(stderr, "%s: animate: %s; rerun with --frames %d:%d\n", cli_program,
                prefix > 0 ? "the point caches could not be written (the OBJ frames written are whole)"
                           : "no frame was completed; no point cache was written",
                first, last);
    } else if (!complete) {
        if (prefix > 0)
            fprintf(stderr, "%s: animate: frames %d to %d are complete%s; continue with --frames %d:%d%s\n", cli_program,
                    first, first + prefix - 1, wrote_pc2 ? " (the point caches hold exactly these)" : "",
                    first + prefix, last, wrote_pc2 ? " and join the caches with pc2-merge" : "");
        else
            fprintf(stderr, "%s: animate: no frame was completed%s\n", cli_program,
                    sc->out_pc2 || sc->out_cage_pc2 ? "; no point cache was written" : "");
    } else {
        double el = t1 - t0;
        cli_note(o, "animate: %d frames in %.3f s (%.1f frames/s), %d writer thread%s, evaluation %s\n", pl.total, el,
                 el > 0 ? pl.total / el : 0, nwriters, nwriters == 1 ? "" : "s", mode_name(a->mode));
    }
cleanup:
    if (pl.have_pc2)
        for (int k = 0; k < a->nm; k++) pc2_abort(&pl.pc2[k]);
    if (pl.have_cage_pc2) pc2_abort(&pl.cage_pc2);
    if (pl.writers)
        for (int i = 0; i < nwriters; i++) {
            writer *w = &pl.writers[i];
            if (w->own_meshes && w->meshes)
                for (int mi = 0; mi < a->nm; mi++) cd_mesh_destroy(w->meshes[mi]);
            free(w->meshes);
            free(w->dbuf);
            free(w->cbuf);
            cd_context_destroy(w->ctx);
        }
    if (pl.bufs)
        for (int i = 0; i < pl.nbufs; i++) {
            if (pl.bufs[i].model)
                for (int mi = 0; mi < a->nm; mi++) free(pl.bufs[i].model[mi]);
            free(pl.bufs[i].model);
            free(pl.bufs[i].cage);
        }
    free(pl.bufs);
    free(pl.work);
    free(pl.free_list);
    free(pl.done);
    free(pl.pc2);
    free(pl.writers);
    free(targets);
    free(d);
    pthread_mutex_destroy(&pl.mu);
    pthread_cond_destroy(&pl.cv);
    return code;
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
        if (*e || e == threads || t < 1 || t > 64) return cli_usage_error("--threads needs a number from 1 to 64, not '%s'", threads);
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
        if (fa > fb) { scene_free(&sc); return cli_usage_error("--frames %s: the first frame is after the last", frames); }
        if (fa < first || fb > last) {
            scene_free(&sc);
            return cli_usage_error("--frames %s: the scene has frames %d to %d", frames, first, last);
        }
        first = fa;
        last = fb;
    }
    if (!sc.out_pc2 && !sc.out_obj && !sc.out_cage_obj && !sc.out_cage_pc2) {
        fprintf(stderr, "%s: %s: outputs: nothing to write (give pc2, obj, cage_obj or cage_pc2)\n", cli_program, sc.file);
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
    if (cli_context(&o, &ctx) != CD_OK) { scene_free(&sc); return EXIT_USAGE; }
    anim a;
    double t0 = cli_now();
    code = anim_open(&a, &sc, ctx, &o, eval, &ac);
    if (code == EXIT_OK) {
        cli_note(&o, "animate: %d models, cage %d vertices, %d handles in %d groups, frames %d to %d; setup %.2f s; "
                     "evaluation %s\n",
                 a.nm, a.m, sc.handle_count, sc.group_count, first, last, cli_now() - t0, mode_name(a.mode));
        code = run_pipeline(&a, &o, o.output ? o.output : sc.dir, first, last, nwriters);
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

/* render SCENE.json: one frame of the scene (its models through their cage), optionally with the cage. */
static int render_scene_frame(const char *path, const char *frame_s, const char *cage_flag, cli_options *o,
                              cd_context *ctx, render_options *ro, unsigned char *rgb, char *err, size_t err_size)
{
    int code;
    render_mesh *rm = NULL;
    double **pos = NULL;
    int nrm = 0;
    scene sc;
    code = load_scene(path, &sc);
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
        if (c) { scene_free(&sc); return c; }
    }
    int frame = sc.start;
    if (frame_s) {
        int fa, fb;
        if (!parse_range(frame_s, &fa, &fb) || fa != fb) code = cli_usage_error("--frame needs a frame number, not '%s'", frame_s);
        else if (fa < sc.start || fa > sc.start + sc.frames - 1)
            code = cli_usage_error("--frame %d: the scene has frames %d to %d", fa, sc.start, sc.start + sc.frames - 1);
        frame = fa;
    }
    anim a;
    memset(&a, 0, sizeof a);
    if (code == EXIT_OK) code = anim_open(&a, &sc, ctx, o, EVAL_DIRECT, NULL);
    double *cage = NULL, *targets = NULL;
    unsigned char *mark = NULL;
    if (code == EXIT_OK) {
        cage = malloc(sizeof(double) * 3 * (size_t)a.m);
        targets = malloc(sizeof(double) * 3 * (size_t)sc.handle_count);
        mark = calloc((size_t)a.m, 1);
        rm = calloc((size_t)a.nm, sizeof *rm);
        pos = calloc((size_t)a.nm, sizeof *pos);
        if (!cage || !targets || !mark || !rm || !pos) { fprintf(stderr, "%s: out of memory\n", cli_program); code = EXIT_RESOURCE; }
    }
    if (code == EXIT_OK) {
        cd_status st = anim_cage(&a, frame, targets, cage);
        for (int mi = 0; mi < a.nm && st == CD_OK; mi++) {
            anim_model *am = &a.models[mi];
            pos[mi] = malloc(sizeof(double) * 3 * (size_t)(am->n ? am->n : 1));
            if (!pos[mi]) { st = CD_ERR_MEMORY; break; }
            st = cd_evaluate(ctx, am->binding, cage, CAGE_LEN(am->binding), pos[mi], 3 * (size_t)am->n);
            int64_t nt = 0;
            rm[mi].vertices = pos[mi];
            rm[mi].vertex_count = (int32_t)am->n;
            rm[mi].triangles = am->mesh ? cd_mesh_triangles(am->mesh) : cd_binding_triangles(am->binding, &nt);
            rm[mi].triangle_count = am->mesh ? cd_mesh_triangle_count(am->mesh) : (int32_t)nt;
            static const float palette[4][3] = {{0.80f, 0.74f, 0.62f}, {0.55f, 0.72f, 0.58f}, {0.62f, 0.66f, 0.82f}, {0.82f, 0.60f, 0.58f}};
            memcpy(rm[mi].color, palette[mi % 4], sizeof rm[mi].color);
            nrm++;
        }
        if (st != CD_OK) {
            fprintf(stderr, "%s: render: frame %d: %s\n", cli_program, frame, cd_last_error(ctx)[0] ? cd_last_error(ctx) : cd_status_name(st));
            code = cli_exit_code(st);
        } else {
            for (int32_t h = 0; h < sc.handle_count; h++) mark[sc.handles[h]] = 1;
            render_wire wire = {cage, a.m, a.cm.triangles, a.cm.triangle_count, mark};
            ro->fit_wire = cage_flag != NULL;
            if (render_draw(ro, rm, nrm, cage_flag ? &wire : NULL, rgb, err, err_size) ||
                render_write_png(o->output, rgb, ro->width, ro->height, err, err_size)) {
                fprintf(stderr, "%s: %s\n", cli_program, err);
                code = EXIT_RESOURCE;
            } else
                cli_note(o, "wrote %s (frame %d, %dx%d)\n", o->output, frame, ro->width, ro->height);
        }
    }
    for (int mi = 0; pos && mi < a.nm; mi++) free(pos[mi]);
    free(cage);
    free(targets);
    free(mark);
    anim_close(&a);
    scene_free(&sc);
    free(pos);
    free(rm);
    return code;
}

/* render MESH.obj [CAGE.obj]: the mesh, and the cage as a wireframe. */
static int render_obj_files(char **argv, int npos, const cli_options *o, cd_context *ctx, render_options *ro,
                            unsigned char *rgb, char *err, size_t err_size)
{
    int code = EXIT_OK;
    cd_mesh *mesh = NULL, *cm = NULL;
    cd_status st = cd_mesh_load_obj(ctx, argv[0], &mesh);
    if (st == CD_OK && npos == 2) st = cd_mesh_load_obj(ctx, argv[1], &cm);
    if (st != CD_OK) code = cli_report(ctx, st, NULL);
    else {
        render_mesh one = {cd_mesh_vertices(mesh), cd_mesh_vertex_count(mesh), cd_mesh_triangles(mesh),
                           cd_mesh_triangle_count(mesh), {0.80f, 0.74f, 0.62f}};
        render_wire wire = {cm ? cd_mesh_vertices(cm) : NULL, cm ? cd_mesh_vertex_count(cm) : 0,
                            cm ? cd_mesh_triangles(cm) : NULL, cm ? cd_mesh_triangle_count(cm) : 0, NULL};
        if (render_draw(ro, &one, 1, cm ? &wire : NULL, rgb, err, err_size) ||
            render_write_png(o->output, rgb, ro->width, ro->height, err, err_size)) {
            fprintf(stderr, "%s: %s\n", cli_program, err);
            code = EXIT_RESOURCE;
        } else
            cli_note(o, "wrote %s (%dx%d)\n", o->output, ro->width, ro->height);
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
        if (!parse_pair(size_s, 'x', &w, &h) || w != floor(w) || h != floor(h) || w < 8 || h < 8 || w > 8192 || h > 8192)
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
        return cli_usage_error("render: --frame and --cage belong to scenes; for OBJ files give the cage as the second file");
    cd_context *ctx;
    if (cli_context(&o, &ctx) != CD_OK) return EXIT_USAGE;
    unsigned char *rgb = malloc(3 * (size_t)ro.width * (size_t)ro.height);
    int code = EXIT_OK;
    char err[4096];
    if (!rgb) { fprintf(stderr, "%s: out of memory\n", cli_program); cd_context_destroy(ctx); return EXIT_RESOURCE; }
    if (is_scene) code = render_scene_frame(argv[0], frame_s, cage_flag, &o, ctx, &ro, rgb, err, sizeof err);
    else code = render_obj_files(argv, npos, &o, ctx, &ro, rgb, err, sizeof err);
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
            fprintf(stderr, "%s: pc2-merge: %s\n", cli_program, c == EXIT_RESOURCE && !perr[0] ? "out of memory" : perr);
            return c;
        }
    }
    char err[4096];
    int rc = pc2_merge(argv[0], (const char *const *)(argv + 1), npos - 1, err, sizeof err);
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
