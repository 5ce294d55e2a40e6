/* The animate engine: cage, models (bound, loaded from bind files, or
 * streamed), the cage solver, and the frame evaluation (direct through
 * cd_evaluate_batch, or the affine shortcut).
 *
 * With the linear (Laplacian) cage solve the deformed model is affine in the
 * handle targets, V*(u) = V*(u0) + sum_k M_k (u - u0)_k, where the response
 * M_k is the model moved by the cage's response to a unit change of handle
 * coordinate k (solved once at the start).  A frame then costs points x
 * handles instead of points x cage vertices.  When the responses separate
 * per coordinate (they do for the Laplacian solver: one matrix for x, y and
 * z), one scalar field per handle suffices.  The responses of a streamed
 * model are computed streamed (tile by tile, never the weight matrix). */
#include "anim.h"
#include "streamed.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ */
/* Engine                                                               */

void anim_close(anim *a)
{
    for (int i = 0; i < a->nm; i++) {
        cd_mesh_destroy(a->models[i].mesh);
        cd_binding_destroy(a->models[i].binding);
        cd_handle_binding_destroy(a->models[i].hb);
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
    const char *msg = cd_last_error(ctx)[0] ? cd_last_error(ctx) : cd_status_name(st);
    fprintf(stderr, "%s: %s: %s: %s\n", cli_program, sc->file, path, msg);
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
        fprintf(stderr, "%s: %s: %s: %s was bound to another cage: %s\n", cli_program, sc->file, path, am->sm->bind,
                cd_last_error(a->ctx));
        return EXIT_INPUT;
    }
    const double *bc = cd_binding_rest_cage(am->binding);
    for (int32_t k = 0; k < 3 * a->m; k++)
        if (fabs(bc[k] - a->rest[k]) > 1e-9 * (fabs(a->rest[k]) + 1)) {
            fprintf(stderr, "%s: %s: %s: %s was bound to another cage (vertex %d is elsewhere)\n", cli_program,
                    sc->file, path, am->sm->bind, k / 3);
            return EXIT_INPUT;
        }
    if (am->mesh) {
        int32_t n = cd_mesh_vertex_count(am->mesh);
        const double *mv = cd_mesh_vertices(am->mesh), *bv = cd_binding_rest_points(am->binding);
        if (n != cd_binding_point_count(am->binding)) {
            fprintf(stderr, "%s: %s: %s: %s has %d vertices, %s was bound with %lld: not the bound model\n",
                    cli_program, sc->file, path, am->sm->path, n, am->sm->bind,
                    (long long)cd_binding_point_count(am->binding));
            return EXIT_INPUT;
        }
        for (int64_t k = 0; k < 3 * (int64_t)n; k++)
            if (fabs(mv[k] - bv[k]) > 1e-6 * (fabs(bv[k]) + 1)) {
                fprintf(stderr,
                        "%s: %s: %s: vertex %lld of %s is not where it was when %s was bound: not the bound model\n",
                        cli_program, sc->file, path, (long long)(k / 3), am->sm->path, am->sm->bind);
                return EXIT_INPUT;
            }
    }
    return EXIT_OK;
}

static int compute_affine(anim *a);
static int load_models(anim *a);
static int bind_models(anim *a);
static int choose_evaluation(anim *a, int eval);

/* Loads the cage and the models, binds, builds the solver.  Nothing is
 * written.  Returns an exit code (message printed). */
int anim_open(anim *a, scene *sc, cd_context *ctx, cli_options *o, int eval, const cli_autocage_args *ac)
{
    memset(a, 0, sizeof *a);
    a->command = eval == EVAL_NONE ? "render" : "animate";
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
        if (sc->cage) { /* the scene's groups number the vertices of its own cage */
            fprintf(stderr, "%s: %s: the scene has its cage (%s): --autocage is for scenes without \"cage\"\n",
                    cli_program, sc->file, sc->cage);
            return EXIT_USAGE;
        }
        if (!sc->models[0].path) {
            fprintf(stderr, "%s: %s: --autocage needs models[0].path (a mesh to make the cage from)\n", cli_program,
                    sc->file);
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
    if (!a->models || !a->rest_targets) {
        fprintf(stderr, "%s: out of memory\n", cli_program);
        return EXIT_RESOURCE;
    }
    for (int32_t h = 0; h < sc->handle_count; h++)
        memcpy(a->rest_targets + 3 * h, a->rest + 3 * (size_t)sc->handles[h], 3 * sizeof(double));
    /* the solver first: a bad handle set fails before the (long) binds */
    st = cd_solver_create(ctx, a->cage, sc->handles, sc->handle_count, &sc->solver, &a->solver);
    if (st != CD_OK) return scene_error(sc, "solver", ctx, st);
    int code = load_models(a);
    if (code == EXIT_OK) code = bind_models(a);
    if (code == EXIT_OK) code = choose_evaluation(a, eval);
    return code;
}

/* Meshes and bind files of every model (no bind yet). */
static int load_models(anim *a)
{
    const scene *sc = a->sc;
    for (int i = 0; i < a->nm; i++) {
        anim_model *am = &a->models[i];
        am->sm = &sc->models[i];
        char path[64];
        cd_status st;
        if (am->sm->path) {
            snprintf(path, sizeof path, "models[%d].path", i);
            st = cd_mesh_load_obj(a->ctx, am->sm->path, &am->mesh);
            if (st != CD_OK) return scene_error(sc, path, a->ctx, st);
        }
        cd_bind_kind kind = CD_BIND_KIND_WEIGHTS;
        if (am->sm->bind && cd_bind_file_kind(a->ctx, am->sm->bind, &kind) == CD_OK && kind == CD_BIND_KIND_HANDLES) {
            int code = anim_load_handle_binding(a, i);
            if (code != EXIT_OK) return code;
        } else if (am->sm->bind) {
            snprintf(path, sizeof path, "models[%d].bind", i);
            st = cd_binding_load(a->ctx, am->sm->bind, &am->binding);
            if (st != CD_OK) return scene_error(sc, path, a->ctx, st);
            int code = check_loaded_binding(a, i);
            if (code != EXIT_OK) return code;
        }
        am->n = am->binding ? cd_binding_point_count(am->binding)
                : am->hb    ? cd_handle_binding_point_count(am->hb)
                            : cd_mesh_vertex_count(am->mesh);
        am->npad = ((size_t)am->n + BLK - 1) / BLK * BLK;
        if (am->npad == 0) am->npad = BLK;
    }
    return EXIT_OK;
}

/* Binds the models that have no bind file, or streams them all when their
 * weights together would exceed the memory limit (or with --streaming). */
static int bind_models(anim *a)
{
    uint64_t dense = 0;
    int unbound = 0;
    for (int i = 0; i < a->nm; i++)
        if (!a->models[i].binding && !a->models[i].hb) {
            dense += cd_binding_bytes(a->models[i].n, a->m, a->o->ctx.precision);
            unbound++;
        }
    if (!unbound) return EXIT_OK;
    a->streamed = cli_use_streaming(a->o, a->ctx, a->command, dense);
    for (int i = 0; i < a->nm; i++) {
        anim_model *am = &a->models[i];
        if (am->binding || am->hb) continue;
        if (a->streamed) {
            am->streamed = 1;
            continue;
        }
        char path[64];
        snprintf(path, sizeof path, "models[%d]", i);
        cd_status st = cli_bind_model(a->ctx, a->o, a->cage, am->mesh, am->sm->path, &am->binding);
        if (st != CD_OK) return scene_error(a->sc, path, a->ctx, st);
    }
    return EXIT_OK;
}

static void drop_affine(anim *a)
{
    a->mode = MODE_DIRECT;
    for (int i = 0; i < a->nm; i++) {
        free(a->models[i].base);
        free(a->models[i].resp);
        a->models[i].base = a->models[i].resp = NULL;
    }
}

static int choose_evaluation(anim *a, int eval)
{
    const scene *sc = a->sc;
    a->mode = MODE_DIRECT;
    int posed = 0; /* models from handle-space bind files: affine only */
    for (int i = 0; i < a->nm; i++) posed |= a->models[i].hb != NULL;
    if (eval == EVAL_NONE) return EXIT_OK;
    if (posed && eval == EVAL_DIRECT)
        return cli_usage_error("--evaluation direct: %s names a handle-space bind file (bind --handles), which holds "
                               "no weights: it is posed through the affine evaluation",
                               sc->file);
    if (eval == EVAL_DIRECT) return EXIT_OK;
    if (sc->solver.method != CD_METHOD_LAPLACIAN) {
        if (eval == EVAL_AFFINE)
            return cli_usage_error("--evaluation affine needs the linear solver (\"method\": \"laplacian\"); "
                                   "ARAP is not affine in the targets");
        return EXIT_OK;
    }
    /* cost per point and frame: direct 3 m, separable 3 h, general 9 h (at least 3 h) */
    double h = sc->handle_count, direct = 3.0 * a->m;
    if (eval == EVAL_AUTO && 3 * h >= direct && !posed) return EXIT_OK;
    int code = compute_affine(a);
    if (code != EXIT_OK) return code;
    if (a->mode != MODE_DIRECT && eval == EVAL_AUTO && !posed &&
        (a->mode == MODE_AFFINE_SEPARABLE ? 3 * h : 9 * h) >= direct)
        drop_affine(a);
    return EXIT_OK;
}

/* The cage's response to each handle coordinate: R (3 handles x m x 3),
 * p0 (the rest solve) and the step used. */
static cd_status solve_responses(anim *a, double *R, double *p0, double *step)
{
    int32_t nh = a->sc->handle_count, m = a->m;
    size_t mv = 3 * (size_t)m;
    double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    for (int32_t i = 0; i < m; i++)
        for (int k = 0; k < 3; k++) {
            lo[k] = fmin(lo[k], a->rest[3 * i + k]);
            hi[k] = fmax(hi[k], a->rest[3 * i + k]);
        }
    *step = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                 (hi[2] - lo[2]) * (hi[2] - lo[2]));
    double *u = malloc(sizeof(double) * 3 * (size_t)nh);
    if (!u) return CD_ERR_MEMORY;
    cd_status st = cd_solver_solve(a->ctx, a->solver, a->rest_targets, TARGETS_LEN(a->solver), p0, mv);
    for (int32_t k = 0; k < 3 * nh && st == CD_OK; k++) {
        memcpy(u, a->rest_targets, sizeof(double) * 3 * (size_t)nh);
        u[k] += *step;
        double *r = R + (size_t)k * mv;
        st = cd_solver_solve(a->ctx, a->solver, u, TARGETS_LEN(a->solver), r, mv);
        for (size_t i = 0; i < mv && st == CD_OK; i++) r[i] = (r[i] - p0[i]) / *step;
    }
    free(u);
    return st;
}

/* Separable: handle h's x response moves x only, and its y and z responses are the same field. */
static int responses_separable(const double *R, int32_t nh, int32_t m)
{
    size_t mv = 3 * (size_t)m;
    for (int32_t h = 0; h < nh; h++) {
        const double *rx = R + (size_t)(3 * h) * mv, *ry = rx + mv, *rz = ry + mv;
        double scale = 0;
        for (int32_t i = 0; i < m; i++) scale = fmax(scale, fabs(rx[3 * i]));
        double tol = 1e-9 * (scale + 1e-300);
        for (int32_t i = 0; i < m; i++)
            if (fabs(rx[3 * i + 1]) > tol || fabs(rx[3 * i + 2]) > tol || fabs(ry[3 * i]) > tol ||
                fabs(ry[3 * i + 2]) > tol || fabs(rz[3 * i]) > tol || fabs(rz[3 * i + 1]) > tol ||
                fabs(ry[3 * i + 1] - rx[3 * i]) > tol || fabs(rz[3 * i + 2] - rx[3 * i]) > tol)
                return 0;
    }
    return 1;
}

/* Response cages: frame 0 the rest solve, then rest + step r_k for each
 * coordinate k needed (only x of each handle when separable). */
typedef struct response_set {
    int separable;
    int32_t frames;
    int32_t *coordinate; /* per frame after the first: the handle coordinate k */
    double *cages;       /* frames x m x 3 */
    double step;
} response_set;

/* Positions of points [first, first + count) of frame j of the response set into the model's fields. */
static void store_response(const response_set *rs, anim_model *am, const double *V, int32_t j, int64_t first,
                           int64_t count, const double *pos)
{
    size_t np = am->npad;
    for (int64_t q = 0; q < count; q++) {
        size_t p = (size_t)(first + q);
        const double *x = pos + 3 * q, *v = V + 3 * p;
        if (j == 0) {
            for (int c = 0; c < 3; c++) am->base[(size_t)c * np + p] = (float)x[c];
        } else if (rs->separable) {
            am->resp[(size_t)(rs->coordinate[j] / 3) * np + p] = (float)((x[0] - v[0]) / rs->step);
        } else {
            for (int c = 0; c < 3; c++)
                am->resp[((size_t)rs->coordinate[j] * 3 + (size_t)c) * np + p] = (float)((x[c] - v[c]) / rs->step);
        }
    }
}

typedef struct response_sink {
    const response_set *rs;
    anim_model *am;
    const double *V;
} response_sink;

static int response_block(void *user, const cd_stream_block *b)
{
    response_sink *s = user;
    for (int32_t f = 0; f < b->frame_count; f++)
        store_response(s->rs, s->am, s->V, b->first_frame + f, b->first_point, b->point_count,
                       b->positions_d + (size_t)f * 3 * (size_t)b->point_count);
    return 0;
}

/* One model's base and response fields, dense (cd_evaluate per response) or streamed. */
static cd_status model_responses(anim *a, anim_model *am, const response_set *rs)
{
    size_t n = (size_t)am->n, mv = 3 * (size_t)a->m;
    const double *V = am->binding ? cd_binding_rest_points(am->binding) : cd_mesh_vertices(am->mesh);
    if (am->streamed) {
        response_sink sink = {rs, am, V};
        return cd_evaluate_streamed(a->ctx, a->cage, V, am->n, rs->frames, rs->cages, mv * (size_t)rs->frames, 1,
                                    response_block, &sink);
    }
    double *out = malloc(sizeof(double) * 3 * (n ? n : 1));
    if (!out) return CD_ERR_MEMORY;
    cd_status st = CD_OK;
    for (int32_t j = 0; j < rs->frames && st == CD_OK; j++) {
        st = cd_evaluate(a->ctx, am->binding, rs->cages + (size_t)j * mv, mv, out, 3 * n);
        if (st == CD_OK) store_response(rs, am, V, j, 0, am->n, out);
    }
    free(out);
    return st;
}

static int make_response_set(anim *a, const double *R, const double *p0, response_set *rs)
{
    int32_t nh = a->sc->handle_count;
    size_t mv = 3 * (size_t)a->m;
    rs->frames = 1 + (rs->separable ? nh : 3 * nh);
    rs->coordinate = malloc(sizeof(int32_t) * (size_t)rs->frames);
    rs->cages = malloc(sizeof(double) * mv * (size_t)rs->frames);
    if (!rs->coordinate || !rs->cages) return EXIT_RESOURCE;
    memcpy(rs->cages, p0, sizeof(double) * mv);
    int32_t j = 1;
    for (int32_t k = 0; k < 3 * nh; k++) {
        if (rs->separable && k % 3) continue;
        rs->coordinate[j] = k;
        double *c = rs->cages + (size_t)j * mv;
        for (size_t i = 0; i < mv; i++) c[i] = a->rest[i] + rs->step * R[(size_t)k * mv + i];
        j++;
    }
    return EXIT_OK;
}

/* Solver responses to unit handle coordinates, then the models' responses. */
static int compute_affine(anim *a)
{
    int32_t nh = a->sc->handle_count;
    size_t mv = 3 * (size_t)a->m;
    double *p0 = malloc(sizeof(double) * mv);
    double *R = malloc(sizeof(double) * mv * 3 * (size_t)nh); /* response of each handle coordinate */
    response_set rs;
    memset(&rs, 0, sizeof rs);
    int code = p0 && R ? EXIT_OK : EXIT_RESOURCE;
    cd_status st = code == EXIT_OK ? solve_responses(a, R, p0, &rs.step) : CD_ERR_MEMORY;
    if (code == EXIT_OK && st != CD_OK) code = scene_error(a->sc, "solver", a->ctx, st);
    if (code == EXIT_OK) {
        rs.separable = responses_separable(R, nh, a->m);
        for (int mi = 0; mi < a->nm; mi++) /* a bound general layout needs general fields for all */
            if (a->models[mi].hb && !cd_handle_binding_separable(a->models[mi].hb)) rs.separable = 0;
        code = make_response_set(a, R, p0, &rs);
    }
    a->mode = rs.separable ? MODE_AFFINE_SEPARABLE : MODE_AFFINE_GENERAL;
    int fields = rs.separable ? nh : 9 * nh; /* planar float fields per model */
    for (int mi = 0; mi < a->nm && code == EXIT_OK; mi++) {
        anim_model *am = &a->models[mi];
        am->base = calloc(3 * am->npad, sizeof(float));
        am->resp = calloc((size_t)fields * am->npad, sizeof(float));
        if (!am->base || !am->resp) {
            fprintf(stderr, "%s: out of memory for the affine responses (%.1f MiB)\n", cli_program,
                    (double)fields * am->npad * 4 / 1048576.0);
            code = EXIT_RESOURCE;
            break;
        }
        if (am->hb) {
            code = anim_handle_fields(a, am, rs.separable);
            continue;
        }
        st = model_responses(a, am, &rs);
        if (st != CD_OK) code = cli_report(a->ctx, st, "affine responses");
    }
    if (!p0 || !R || (rs.frames && (!rs.coordinate || !rs.cages)))
        fprintf(stderr, "%s: out of memory for the affine responses\n", cli_program);
    free(p0);
    free(R);
    free(rs.coordinate);
    free(rs.cages);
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
AFFINE_CLONES static void affine_frames(const anim *a, const anim_model *am, int count, const float *d,
                                        float *const *out)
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

cd_status anim_cage(anim *a, int frame, double *targets, double *cage)
{
    scene_targets(a->sc, a->rest, frame, targets);
    return cd_solver_solve(a->ctx, a->solver, targets, TARGETS_LEN(a->solver), cage, 3 * (size_t)a->m);
}

/* count frames from `frame` on: cages (count x m x 3) and model positions
 * (per model count x n x 3 floats, contiguous).  *failed_frame is set on
 * failure. */
cd_status anim_frames(anim *a, int frame, int count, double *cages, float **model_out, double *targets, float *d,
                      int *failed_frame)
{
    int32_t nh = a->sc->handle_count;
    for (int f = 0; f < count; f++) {
        double *t = targets + (size_t)f * 3 * (size_t)nh;
        cd_status st = anim_cage(a, frame + f, t, cages + (size_t)f * 3 * (size_t)a->m);
        if (st != CD_OK) {
            *failed_frame = frame + f;
            return st;
        }
        for (int32_t k = 0; k < 3 * nh; k++)
            d[(size_t)f * 3 * (size_t)nh + (size_t)k] = (float)(t[k] - a->rest_targets[k]);
    }
    for (int mi = 0; mi < a->nm; mi++) {
        anim_model *am = &a->models[mi];
        if (a->mode == MODE_DIRECT) {
            cd_status st = cd_evaluate_batch(a->ctx, am->binding, count, cages, (size_t)count * CAGE_LEN(am->binding),
                                             model_out[mi], (size_t)count * 3 * (size_t)am->n);
            if (st != CD_OK) {
                *failed_frame = frame;
                return st;
            }
        } else {
            float *outs[BATCH];
            for (int f = 0; f < count; f++) outs[f] = model_out[mi] + (size_t)f * 3 * (size_t)am->n;
            affine_frames(a, am, count, d, outs);
        }
    }
    return CD_OK;
}

const char *anim_mode_name(const anim *a)
{
    if (a->mode == MODE_DIRECT)
        return a->streamed ? "direct, streamed (cd_evaluate_streamed)" : "direct (cd_evaluate_batch)";
    if (a->mode == MODE_AFFINE_SEPARABLE)
        return a->streamed ? "affine (one response field per handle, computed streamed)"
                           : "affine (one response field per handle)";
    return a->streamed ? "affine (one response per handle coordinate, computed streamed)"
                       : "affine (one response per handle coordinate)";
}

typedef struct positions_sink {
    double *pos;
} positions_sink;

static int positions_block(void *user, const cd_stream_block *b)
{
    positions_sink *s = user;
    memcpy(s->pos + 3 * b->first_point, b->positions_d, sizeof(double) * 3 * (size_t)b->point_count);
    return 0;
}

cd_status anim_model_positions(anim *a, const anim_model *am, const double *cage, const double *targets, double *pos)
{
    if (am->hb)
        return cd_handle_binding_pose(a->ctx, am->hb, a->sc->handles, targets, a->sc->handle_count, pos,
                                      3 * (size_t)am->n);
    if (!am->streamed) return cd_evaluate(a->ctx, am->binding, cage, CAGE_LEN(am->binding), pos, 3 * (size_t)am->n);
    positions_sink sink = {pos};
    return cd_evaluate_streamed(a->ctx, a->cage, cd_mesh_vertices(am->mesh), am->n, 1, cage, 3 * (size_t)a->m, 1,
                                positions_block, &sink);
}

const int32_t *anim_model_triangles(const anim_model *am, int32_t *count)
{
    int64_t nt = 0;
    const int32_t *t = NULL;
    if (am->mesh) {
        *count = cd_mesh_triangle_count(am->mesh);
        return cd_mesh_triangles(am->mesh);
    }
    t = am->binding ? cd_binding_triangles(am->binding, &nt) : cd_handle_binding_triangles(am->hb, &nt);
    *count = (int32_t)nt;
    return t;
}
