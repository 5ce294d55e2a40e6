/* The paper's Table 1 at the paper's sizes (bench/run.sh, step "paper"):
 *
 *   bench_paper quick|full OUT.json
 *
 * Yoo's Table 1 (../shared/PAPER.md) gives seconds per frame for three
 * models on a Pentium IV: the dragon (254,392 triangles, 44-triangle cage),
 * a male body (610,848; cages of 20 and 88 triangles) and Igea (426,846;
 * 11,264).  The public models are of other sizes, so each row runs on a
 * stand-in of the paper's size: the public model's vertices, evenly thinned
 * or topped up with points on its triangles, to the paper's vertex count (a
 * closed mesh of F triangles has F / 2 + 2 vertices), in a generated prism
 * of the paper's cage triangle count fitted around it.  The cost of a frame
 * depends on the counts, not on where the points are.  Without the data
 * directory: the same counts of generated points inside the prism.
 *
 * Measured per row, medians: cage deformation per frame (a CHOLMOD solve,
 * factored once, 12 spread handles), model deformation per frame (one
 * cd_evaluate, the weights held), the bind (after a first one into fresh
 * memory, timed apart); the bind plus a frame is a frame whose weights are
 * computed again, as the paper's 512 MB forced for Igea (4.8 GB of float
 * weights).  Checked: an affine map of the cage
 * moves the points by the same map (linear precision).  Times never fail anything. */
#include "bench/bench_common.h"

typedef struct {
    const char *name, *label, *model; /* model: under the data directory */
    int64_t paper_triangles;
    int sides, levels; /* the cage: a prism of `sides` sides subdivided `levels` times */
    int paper_cage_triangles;
    double paper_cage_s, paper_model_s; /* Table 1, seconds per frame */
} paper_row;

static const paper_row rows[] = {
    {"dragon", "Dragon", "models/stanford_dragon_vrip.obj.gz", 254392, 11, 0, 44, 0.1, 2},
    {"body-20", "Male body", "models/smpl_human_man.obj", 610848, 5, 0, 20, 0.5, 8},
    {"body-88", "Male body", "models/smpl_human_man.obj", 610848, 22, 0, 88, 0.5, 8},
    {"igea", "Igea", "models/igea.obj", 426846, 11, 4, 11264, 12.5, 40},
};
enum { ROW_COUNT = sizeof rows / sizeof rows[0], HANDLES = 12, FRAMES = 20 };

/* n points from the model's vertices: evenly thinned, or all of them and
 * the rest on its triangles (spread over them, deterministic). */
static double *stand_in_points(const cd_mesh *mesh, int64_t n, char *desc, size_t desc_size)
{
    const int64_t nv = cd_mesh_vertex_count(mesh), nt = cd_mesh_triangle_count(mesh);
    const double *v = cd_mesh_vertices(mesh);
    const int32_t *t = cd_mesh_triangles(mesh);
    double *p = bench_alloc(sizeof(double) * 3 * (size_t)n);
    if (nv >= n || nt == 0) {
        int64_t *idx = bench_sample(nv, n);
        const int64_t k = nv < n ? nv : n;
        for (int64_t i = 0; i < k; i++) memcpy(p + 3 * i, v + 3 * idx[i], sizeof(double) * 3);
        free(idx);
        snprintf(desc, desc_size, "%lld of its %lld vertices, evenly spread", (long long)k, (long long)nv);
        return p;
    }
    memcpy(p, v, sizeof(double) * 3 * (size_t)nv);
    unsigned seed = 12345u;
    const int64_t extra = n - nv;
    for (int64_t j = 0; j < extra; j++) {
        const int32_t *tri = t + 3 * (int64_t)((double)j * (double)nt / (double)extra);
        double a = geom_random(&seed, 0, 1), b = geom_random(&seed, 0, 1);
        if (a + b > 1) a = 1 - a, b = 1 - b;
        for (int k = 0; k < 3; k++) {
            const double o = v[3 * tri[0] + k];
            p[3 * (nv + j) + k] = o + a * (v[3 * tri[1] + k] - o) + b * (v[3 * tri[2] + k] - o);
        }
    }
    snprintf(desc, desc_size, "its %lld vertices and %lld points on its triangles", (long long)nv, (long long)extra);
    return p;
}

/* A fixed affine map (linear part well conditioned, a translation of the
 * order of the diagonal d): MVC reproduce it exactly (linear precision). */
static void affine(const double p[3], double d, double out[3])
{
    out[0] = 1.1 * p[0] + 0.2 * p[1] + 0.3 * d;
    out[1] = -0.1 * p[0] + 0.9 * p[1] + 0.3 * p[2] - 0.2 * d;
    out[2] = 0.05 * p[0] + 1.2 * p[2] + 0.1 * d;
}

static bstats time_solves(cd_context *ref, cd_solver *s, const double *cv, const int32_t *handles, double diag,
                          int32_t m, double *cages)
{
    double t[FRAMES], targets[3 * HANDLES];
    for (int f = 0; f < FRAMES; f++) {
        bench_frame_targets(cv, handles, HANDLES, f + 1, diag, targets);
        const double t0 = bench_now();
        if (cd_solver_solve(ref, s, targets, 3 * HANDLES, cages, 3 * (size_t)m) != CD_OK)
            bench_die(ref, "cd_solver_solve");
        t[f] = bench_now() - t0;
    }
    return bench_stats(t, FRAMES);
}

static void run_row(const paper_row *row, int full, cd_context *ocl, cd_context *ref, FILE *js)
{
    const int64_t n = row->paper_triangles / 2 + 2;
    char desc[256];
    /* the points and the cage */
    test_mesh base = geom_prism_cage(row->sides, 1.0, 1.0);
    test_mesh cage_mesh = geom_subdivide(base, row->levels);
    geom_free(&base);
    const char *data = bench_data_dir();
    char path[1200];
    snprintf(path, sizeof path, "%s/%s", data ? data : "", row->model);
    double *points;
    if (data && bench_file_exists(path)) {
        cd_mesh *mesh = bench_load_obj(ref, path);
        char how[200];
        points = stand_in_points(mesh, n, how, sizeof how);
        snprintf(desc, sizeof desc, "%s: %s", row->model, how);
        cd_mesh_destroy(mesh);
        double lo[3], hi[3];
        bench_bbox(points, n, lo, hi);
        bench_fit_prism(&cage_mesh, row->sides, lo, hi);
    } else {
        points = bench_points_in_prism(row->sides, n, 777u);
        snprintf(desc, sizeof desc, "generated: %lld points inside the prism (no data directory)", (long long)n);
    }
    const int32_t m = cage_mesh.nv;
    printf("== %s (%s, %lld triangles = %lld vertices, %d-triangle cage)\n   points: %s\n   cage: %d-sided prism, "
           "%d triangles, %d vertices\n",
           row->name, row->label, (long long)row->paper_triangles, (long long)n, row->paper_cage_triangles, desc,
           row->sides, cage_mesh.nt, m);
    cd_cage *cage = NULL;
    if (cd_cage_create(ref, cage_mesh.v, m, cage_mesh.t, cage_mesh.nt, &cage, NULL) != CD_OK)
        bench_die(ref, "cd_cage_create");
    const double diag = bench_diagonal(cage_mesh.v, m);

    /* cage deformation: factored once, a solve per frame */
    int32_t handles[HANDLES];
    bench_spread_handles(cage_mesh.v, m, HANDLES, handles);
    cd_solver *s = NULL;
    double t0 = bench_now();
    if (cd_solver_create(ref, cage, handles, HANDLES, NULL, &s) != CD_OK) bench_die(ref, "cd_solver_create");
    const double factor_s = bench_now() - t0;
    double *deformed = bench_alloc(sizeof(double) * 3 * (size_t)m);
    const bstats solve = time_solves(ref, s, cage_mesh.v, handles, diag, m, deformed);

    /* the bind: the first into fresh memory, then again into the memory the
     * destroyed binding leaves its context (as weights computed for every
     * frame would be); one binding at a time (the largest weights are GB) */
    const int binds = full && (double)n * m < 1e9 ? 3 : 1;
    double tb[3];
    cd_binding *b = NULL;
    t0 = bench_now();
    if (cd_bind(ocl, cage, points, n, &b) != CD_OK) bench_die(ocl, "cd_bind");
    const double first_bind_s = bench_now() - t0;
    for (int r = 0; r < binds; r++) {
        cd_binding_destroy(b);
        b = NULL;
        t0 = bench_now();
        if (cd_bind(ocl, cage, points, n, &b) != CD_OK) bench_die(ocl, "cd_bind");
        tb[r] = bench_now() - t0;
    }
    const bstats bind = bench_stats(tb, binds);

    /* model deformation: one frame, the weights held; first checked: an
     * affine map of the cage moves the points by the same map */
    double *out = bench_alloc(sizeof(double) * 3 * (size_t)n), *mapped = bench_alloc(sizeof(double) * 3 * (size_t)m);
    for (int32_t i = 0; i < m; i++) affine(cage_mesh.v + 3 * i, diag, mapped + 3 * i);
    if (cd_evaluate(ocl, b, mapped, 3 * (size_t)m, out, 3 * (size_t)n) != CD_OK) bench_die(ocl, "cd_evaluate");
    double err = 0;
    for (int64_t i = 0; i < n; i++) {
        double want[3];
        affine(points + 3 * i, diag, want);
        for (int k = 0; k < 3; k++) err = fmax(err, fabs(out[3 * i + k] - want[k]));
    }
    bench_check(err <= 1e-4 * diag, row->name, "affine map of the cage moves the points by it (max error / diagonal)",
                err / diag, 1e-4);
    free(mapped);
    bench_warm_frames(ocl, b, deformed, out);
    const int reps = full ? 15 : 5;
    double tf[15];
    for (int r = 0; r < reps; r++) {
        t0 = bench_now();
        if (cd_evaluate(ocl, b, deformed, 3 * (size_t)m, out, 3 * (size_t)n) != CD_OK) bench_die(ocl, "cd_evaluate");
        tf[r] = bench_now() - t0;
    }
    const bstats frame = bench_stats(tf, reps);
    const double weights_mb = (double)cd_binding_bytes(n, m, CD_PRECISION_SINGLE) / 1e6;
    printf("   cage deformation %.3f ms/frame (factored once: %.1f ms; paper %.1f s); model deformation %.3f ms/frame "
           "(%.0f MB of weights; paper %.0f s); bind %.2f s (the first, into fresh memory, %.2f s); affine map "
           "reproduced to %.2g of the diagonal\n",
           1e3 * solve.median, 1e3 * factor_s, row->paper_cage_s, 1e3 * frame.median, weights_mb, row->paper_model_s,
           bind.median, first_bind_s, err / diag);

    fprintf(js, "{\"row\": \"%s\", ", row->name);
    bench_json_str(js, "model", row->label);
    fprintf(js, ", ");
    bench_json_str(js, "points_from", desc);
    fprintf(js,
            ", \"paper_triangles\": %lld, \"points\": %lld, \"cage_triangles\": %d, \"cage_vertices\": %d, "
            "\"weights_mb\": %.1f, \"paper\": {\"cage_s_per_frame\": %g, \"model_s_per_frame\": %g}, "
            "\"factor_ms\": %.3f, ",
            (long long)row->paper_triangles, (long long)n, cage_mesh.nt, m, weights_mb, row->paper_cage_s,
            row->paper_model_s, 1e3 * factor_s);
    bench_json_stats(js, "solve_ms", solve, 1e3);
    fprintf(js, ", ");
    bench_json_stats(js, "frame_ms", frame, 1e3);
    fprintf(js, ", ");
    bench_json_stats(js, "bind_s", bind, 1);
    fprintf(js, ", \"first_bind_s\": %.4f, \"affine_error_over_diagonal\": %.3g}", first_bind_s, err / diag);

    free(out);
    free(deformed);
    free(points);
    cd_binding_destroy(b);
    cd_solver_destroy(s);
    cd_cage_destroy(cage);
    geom_free(&cage_mesh);
}

int main(int argc, char **argv)
{
    if (argc != 3 || (strcmp(argv[1], "quick") && strcmp(argv[1], "full"))) {
        fprintf(stderr, "usage: bench_paper quick|full OUT.json\n");
        return 2;
    }
    const int full = !strcmp(argv[1], "full");
    cd_context *ocl = bench_context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE);
    cd_context *ref = bench_context(CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE);
    FILE *js = fopen(argv[2], "w");
    if (!js) {
        perror(argv[2]);
        return 4;
    }
    printf("The paper's Table 1 at its sizes (Pentium IV 3 GHz, 512 MB); data: %s\n\n",
           bench_data_dir() ? bench_data_dir() : "none (generated points)");
    fprintf(js, "{\"paper\": \"Yoo, Shape Deformation of Triangular Net (2007), Table 1\", \"rows\": [\n");
    for (int i = 0; i < ROW_COUNT; i++) {
        if (i) fprintf(js, ",\n");
        run_row(&rows[i], full, ocl, ref, js);
        fflush(stdout);
    }
    fprintf(js, "\n], \"wrong_results\": %d}\n", bench_failures);
    fclose(js);
    cd_context_destroy(ocl);
    cd_context_destroy(ref);
    printf("\n%s\n", bench_failures ? "SOME RESULTS WERE WRONG" : "all results checked");
    return bench_failures ? 1 : 0;
}
