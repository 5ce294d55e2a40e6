/* The batched interpolation (cd_evaluate_batch) and the single-frame one
 * (cd_evaluate_f) against OpenBLAS sgemm on the same matrices: the weights
 * W (points x cage vertices, row-major float, copied out of the binding)
 * times the displacements D (cage vertices x 3 frames), C = W D; our
 * kernel also adds the rest points, sgemm does not.  Outputs are compared
 * (and against the double reference); exit status 1 on a wrong result.
 *
 * usage: bench_peers quick|full [JSON] [--limits FILE] [--first]
 *   --first: only the first (11,264-triangle cage) case: the per-thread-
 *   count runs.  OpenBLAS uses as many threads as PoCL (POCL_MAX_PTHREAD_COUNT,
 *   else every core); run it with OPENBLAS_THREAD_TIMEOUT=4 (bench/run.sh
 *   does), or OpenBLAS's idle workers spin through our timed runs. */
#include "bench_common.h"
#include <cblas.h>

void openblas_set_num_threads(int num_threads);
char *openblas_get_config(void);
char *openblas_get_corename(void);

#define FRAMES 64

static const bench_case_def peer_cases[] = {
    {"dragon-11264", "dragon subsample, 11,264-triangle cage", "models/stanford_dragon_vrip.obj.gz", "prism4", NULL, 64,
     16, 1, 437645, "prism4", NULL},
    {"igea-704", "Igea, 704-triangle cage", "models/igea.obj", "prism2", NULL, 2, 1, 1, 134345, "prism2", NULL},
    {"dragon-44", "Stanford dragon, 44-triangle cage", "models/stanford_dragon_vrip.obj.gz", "prism0", NULL, 1, 1, 1,
     437645, "prism0", NULL},
};

/* The library's note of which batched path ran (its log callback). */
static char batch_path[256] = "OpenCL kernel (mvc_interpolate_batch)";
static void note_path(void *user, cd_log_level level, const char *message)
{
    (void)user;
    (void)level;
    if (!strncmp(message, "batched interpolation: ", 23)) snprintf(batch_path, sizeof batch_path, "%s", message + 23);
}

/* Cost of one API call: cd_evaluate and cd_evaluate_f on a 4-point binding
 * (44-triangle prism cage) and on 4,096 points (98k weights: the threaded
 * host path on a CPU device, a kernel launch on others), medians of
 * many calls; a second context's first call (the programs are shared). */
typedef struct {
    double eval_us, eval_f_us, device_us, new_context_ms;
} per_call_t;

static double median_call_us(cd_context *ctx, const cd_binding *b, const double *cage, double *o, float *of, size_t len,
                             int f)
{
    const size_t clen = 3 * (size_t)cd_binding_cage_vertex_count(b);
    enum { CALLS = 501 };
    double t[CALLS];
    for (int i = 0; i < CALLS; i++) {
        double t0 = bench_now();
        cd_status st = f ? cd_evaluate_f(ctx, b, cage, clen, of, len) : cd_evaluate(ctx, b, cage, clen, o, len);
        t[i] = bench_now() - t0;
        if (st != CD_OK) bench_die(ctx, "cd_evaluate (per call)");
    }
    return 1e6 * bench_stats(t, CALLS).median;
}

static per_call_t measure_per_call(void)
{
    per_call_t r;
    cd_context *ctx = bench_context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE);
    test_mesh cm = bench_unit_cage("prism0");
    cd_cage *cage;
    if (cd_cage_create(ctx, cm.v, cm.nv, cm.t, cm.nt, &cage, NULL) != CD_OK) bench_die(ctx, "cd_cage_create");
    double *pts = bench_points_in("prism0", 4096, 77u), *o = bench_alloc(sizeof(double) * 3 * 4096);
    float *of = bench_alloc(sizeof(float) * 3 * 4096);
    cd_binding *tiny, *dev;
    if (cd_bind(ctx, cage, pts, 4, &tiny) != CD_OK || cd_bind(ctx, cage, pts, 4096, &dev) != CD_OK)
        bench_die(ctx, "cd_bind");
    r.eval_us = median_call_us(ctx, tiny, cm.v, o, of, 12, 0);
    r.eval_f_us = median_call_us(ctx, tiny, cm.v, o, of, 12, 1);
    r.device_us = median_call_us(ctx, dev, cm.v, o, of, 3 * 4096, 0);
    double t0 = bench_now();
    cd_context *second = bench_context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE);
    if (cd_evaluate(second, dev, cm.v, 3 * (size_t)cm.nv, o, 3 * 4096) != CD_OK)
        bench_die(second, "cd_evaluate (second context)");
    r.new_context_ms = 1e3 * (bench_now() - t0);
    printf("per call: cd_evaluate %.1f us, cd_evaluate_f %.1f us (4 points, 44-triangle cage); 4,096 points (98k "
           "weights) %.1f us; a new context's first call %.2f ms\n",
           r.eval_us, r.eval_f_us, r.device_us, r.new_context_ms);
    cd_context_destroy(second);
    cd_binding_destroy(tiny);
    cd_binding_destroy(dev);
    cd_cage_destroy(cage);
    geom_free(&cm);
    free(pts);
    free(o);
    free(of);
    cd_context_destroy(ctx);
    return r;
}

int main(int argc, char **argv)
{
    int full = 0, first_only = 0;
    const char *json = NULL, *limits = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "full")) full = 1;
        else if (!strcmp(argv[i], "quick")) full = 0;
        else if (!strcmp(argv[i], "--first")) first_only = 1;
        else if (!strcmp(argv[i], "--limits") && i + 1 < argc) limits = argv[++i];
        else if (argv[i][0] != '-') json = argv[i];
        else {
            fprintf(stderr, "usage: bench_peers quick|full [JSON] [--limits FILE] [--first]\n");
            return 2;
        }
    }
    const int threads = bench_threads();
    openblas_set_num_threads(threads);
    bench_limits_t lim = bench_read_limits(limits);
    cd_context_options oo;
    cd_context_options_init(&oo);
    oo.backend = CD_BACKEND_OPENCL;
    oo.precision = CD_PRECISION_SINGLE;
    oo.log = note_path;
    cd_context *ocl = NULL;
    char cerr[512] = "";
    if (cd_context_create(&oo, &ocl, cerr, sizeof cerr) != CD_OK) {
        fprintf(stderr, "bench: context: %s\n", cerr);
        return 4;
    }
    cd_context *ref = bench_context(CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE);
    char dev[512], blas[512];
    bench_device(ocl, dev, sizeof dev);
    snprintf(blas, sizeof blas, "OpenBLAS %s (core %s)", openblas_get_config(), openblas_get_corename());
    printf("peers: %d threads; %s; device %s\n", threads, blas, dev);
    FILE *js = json ? fopen(json, "w") : NULL;
    if (json && !js) {
        perror(json);
        return 4;
    }
    if (js) {
        fprintf(js, "{\"kind\": \"peers\", \"mode\": \"%s\", \"threads\": %d, ", full ? "full" : "quick", threads);
        bench_json_str(js, "blas", blas);
        per_call_t pc = measure_per_call();
        fprintf(js,
                ", \"per_call\": {\"evaluate_us\": %.2f, \"evaluate_f_us\": %.2f, \"device_path_us\": %.2f, "
                "\"new_context_ms\": %.3f}",
                pc.eval_us, pc.eval_f_us, pc.device_us, pc.new_context_ms);
        fprintf(js, ", \"frames\": %d, \"cases\": [", FRAMES);
    }
    const int ncases = first_only ? 1 : (int)(sizeof peer_cases / sizeof peer_cases[0]);
    const int reps = full ? 7 : 3;
    for (int ci = 0; ci < ncases; ci++) {
        bench_case c = bench_make_case(ref, &peer_cases[ci], full, 0);
        const int64_t n = c.n;
        const int32_t m = c.cage.nv;
        cd_cage *cage;
        if (cd_cage_create(ref, c.cage.v, m, c.cage.t, c.cage.nt, &cage, NULL) != CD_OK)
            bench_die(ref, "cd_cage_create");
        cd_binding *b;
        if (cd_bind(ocl, cage, c.points, n, &b) != CD_OK) bench_die(ocl, "cd_bind");
        /* the same matrices: W row-major float, D = displacements of FRAMES cages */
        float *W = bench_alloc(sizeof(float) * (size_t)n * (size_t)m);
        double *row = bench_alloc(sizeof(double) * (size_t)m);
        for (int64_t i = 0; i < n; i++) {
            cd_binding_weights(NULL, b, i, row, (size_t)m);
            for (int32_t v = 0; v < m; v++) W[(size_t)i * (size_t)m + (size_t)v] = (float)row[v];
        }
        free(row);
        const double *rest = cd_cage_vertices(cage);
        double *cages = bench_alloc(sizeof(double) * 3 * (size_t)m * FRAMES);
        float *D = bench_alloc(sizeof(float) * (size_t)m * 3 * FRAMES);
        for (int f = 0; f < FRAMES; f++)
            for (int32_t v = 0; v < m; v++)
                for (int j = 0; j < 3; j++) {
                    double x = rest[3 * v + j];
                    double y = x * (1 + 0.01 * f) +
                               0.02 * c.diag * sin(0.3 * f + 7.0 * rest[3 * v + (j + 1) % 3] / c.diag);
                    cages[((size_t)f * (size_t)m + (size_t)v) * 3 + (size_t)j] = y;
                    D[(size_t)v * 3 * FRAMES + 3 * (size_t)f + (size_t)j] = (float)(y - x);
                }
        const size_t nout = 3 * (size_t)n * FRAMES;
        float *ours = bench_alloc(sizeof(float) * nout), *C = bench_alloc(sizeof(float) * nout);
        double t[32];
        /* warm-up both (OpenBLAS starts its threads, PoCL builds or loads the kernel) */
        cd_evaluate_batch(ocl, b, FRAMES, cages, (size_t)FRAMES * CAGE_LEN(b), ours, nout);
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, (int)n, 3 * FRAMES, m, 1.0f, W, m, D, 3 * FRAMES, 0.0f,
                    C, 3 * FRAMES);
        const double fma_before = bench_limit_now('f', threads, 0);
        /* ours and sgemm alternate, so a change in the machine's load falls on both */
        double tb[32];
        for (int r = 0; r < reps; r++) {
            double t0 = bench_now();
            if (cd_evaluate_batch(ocl, b, FRAMES, cages, (size_t)FRAMES * CAGE_LEN(b), ours, nout) != CD_OK)
                bench_die(ocl, "cd_evaluate_batch");
            t[r] = bench_now() - t0;
            t0 = bench_now();
            cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, (int)n, 3 * FRAMES, m, 1.0f, W, m, D, 3 * FRAMES,
                        0.0f, C, 3 * FRAMES);
            tb[r] = bench_now() - t0;
        }
        bstats so = bench_stats(t, reps);
        bstats sb = bench_stats(tb, reps);
        const double fma = fmax(fmax(fma_before, bench_limit_now('f', threads, 0)), lim.fma_gflops);
        /* same results: ours [frame][point][xyz] = rest + C[point][3 frame + xyz] */
        const double *pts = cd_binding_rest_points(b);
        double e = 0;
        for (int f = 0; f < FRAMES; f++)
            for (int64_t i = 0; i < n; i++)
                for (int j = 0; j < 3; j++)
                    e = fmax(e, fabs((double)ours[((size_t)f * (size_t)n + (size_t)i) * 3 + (size_t)j] -
                                     (pts[3 * i + j] + (double)C[(size_t)i * 3 * FRAMES + 3 * (size_t)f + (size_t)j])));
        printf("   batched path: %s\n", batch_path);
        bench_check(e <= 1e-5 * c.scale, peer_cases[ci].name, "batched interpolation vs sgemm: largest difference", e,
                    1e-5 * c.scale);
        double *o = bench_alloc(sizeof(double) * 3 * (size_t)n), er = 0;
        if (cd_evaluate(ref, b, cages + (size_t)(FRAMES - 1) * 3 * (size_t)m, CAGE_LEN(b), o, 3 * (size_t)n) != CD_OK)
            bench_die(ref, "cd_evaluate");
        for (size_t i = 0; i < 3 * (size_t)n; i++)
            er = fmax(er, fabs(o[i] - (double)ours[(size_t)(FRAMES - 1) * 3 * (size_t)n + i]));
        bench_check(er <= 1e-5 * c.scale, peer_cases[ci].name,
                    "batched interpolation vs the reference: largest difference", er, 1e-5 * c.scale);
        /* one frame: cd_evaluate_f against sgemm with 3 columns */
        float *of = bench_alloc(sizeof(float) * 3 * (size_t)n), *C1 = bench_alloc(sizeof(float) * 3 * (size_t)n);
        float *D1 = bench_alloc(sizeof(float) * 3 * (size_t)m);
        for (int32_t v = 0; v < m; v++)
            for (int j = 0; j < 3; j++) D1[3 * v + j] = D[(size_t)v * 3 * FRAMES + (size_t)j];
        int reps1 = full ? 15 : 7;
        cd_evaluate_f(ocl, b, cages, CAGE_LEN(b), of, 3 * (size_t)n);
        for (int r = 0; r < reps1; r++) {
            double t0 = bench_now();
            if (cd_evaluate_f(ocl, b, cages, CAGE_LEN(b), of, 3 * (size_t)n) != CD_OK) bench_die(ocl, "cd_evaluate_f");
            t[r] = bench_now() - t0;
            t0 = bench_now();
            cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, (int)n, 3, m, 1.0f, W, m, D1, 3, 0.0f, C1, 3);
            tb[r] = bench_now() - t0;
        }
        bstats s1o = bench_stats(t, reps1);
        bstats s1b = bench_stats(tb, reps1);
        double e1 = 0;
        for (size_t i = 0; i < 3 * (size_t)n; i++) e1 = fmax(e1, fabs((double)of[i] - (pts[i] + (double)C1[i])));
        bench_check(e1 <= 1e-5 * c.scale, peer_cases[ci].name, "interpolation vs sgemm: largest difference", e1,
                    1e-5 * c.scale);

        const double flop = 6.0 * (double)n * m * FRAMES, go = flop / so.median / 1e9, gb = flop / sb.median / 1e9;
        const double wgb = (double)n * m * 4 / 1e9;
        printf("%s: %lld points x %d cage vertices (%s)\n", peer_cases[ci].name, (long long)n, m, c.model_desc);
        printf("   %d frames: ours %.2f ms (%.2f-%.2f) = %.1f GFLOP/s; sgemm %.2f ms (%.2f-%.2f) = %.1f GFLOP/s; ours "
               "is %.2fx sgemm's "
               "speed (%s)",
               FRAMES, 1e3 * so.median, 1e3 * so.min, 1e3 * so.max, go, 1e3 * sb.median, 1e3 * sb.min, 1e3 * sb.max, gb,
               sb.median / so.median,
               sb.median / so.median >= 1         ? "ahead"
               : sb.median / so.median >= 1 / 1.2 ? "within 20%"
                                                  : "behind by more than 20%");
        printf("; FMA peak measured around them %.0f GFLOP/s: ours %s, sgemm %s", fma, bench_pct(go, fma),
               bench_pct(gb, fma));
        printf("; max difference %.2g\n", e);
        printf("   1 frame: ours %.3f ms (%.1f GB/s of weights), sgemm (3 columns) %.3f ms (%.1f GB/s): ours is %.2fx "
               "sgemm's speed\n",
               1e3 * s1o.median, wgb / s1o.median, 1e3 * s1b.median, wgb / s1b.median, s1b.median / s1o.median);
        fflush(stdout);
        if (js) {
            fprintf(js, "%s\n  {", ci ? "," : "");
            bench_json_str(js, "case", peer_cases[ci].name);
            fprintf(js, ", ");
            bench_json_str(js, "label", peer_cases[ci].label);
            fprintf(js, ", ");
            bench_json_str(js, "model", c.model_desc);
            fprintf(js,
                    ", \"real_data\": %s, \"points\": %lld, \"cage_vertices\": %d, \"cage_triangles\": %d, \"frames\": "
                    "%d,\n   ",
                    c.real ? "true" : "false", (long long)n, m, c.cage.nt, FRAMES);
            bench_json_str(js, "batch_path", batch_path);
            fprintf(js, ", ");
            bench_json_stats(js, "ours_ms", so, 1e3);
            fprintf(js, ", ");
            bench_json_stats(js, "sgemm_ms", sb, 1e3);
            fprintf(
                js,
                ",\n   \"ours_gflops\": %.3f, \"sgemm_gflops\": %.3f, \"speed_vs_sgemm\": %.3f, \"fma_gflops\": %.2f, ",
                go, gb, sb.median / so.median, fma);
            bench_json_fraction(js, "ours_fraction_of_fma_peak", go, fma);
            fprintf(js, ", ");
            bench_json_fraction(js, "sgemm_fraction_of_fma_peak", gb, fma); /* the cross-check of the FMA peak */
            fprintf(js, ", ");
            bench_json_stats(js, "single_ours_ms", s1o, 1e3);
            fprintf(js, ", ");
            bench_json_stats(js, "single_sgemm_ms", s1b, 1e3);
            fprintf(js,
                    ", \"single_speed_vs_sgemm\": %.3f, \"weights_gb\": %.4f, \"max_diff\": %.3g, "
                    "\"max_diff_reference\": %.3g}",
                    s1b.median / s1o.median, wgb, fmax(e, e1), er);
        }
        free(W);
        free(D);
        free(D1);
        free(C);
        free(C1);
        free(of);
        free(o);
        free(ours);
        free(cages);
        cd_binding_destroy(b);
        cd_cage_destroy(cage);
        bench_free_case(&c);
    }
    if (js) {
        fprintf(js, "],\n \"peak_mb\": %.1f, \"bench_defects\": %d, \"wrong_results\": %d}\n", bench_peak_mb(),
                bench_defects, bench_failures);
        fclose(js);
    }
    cd_context_destroy(ocl);
    cd_context_destroy(ref);
    printf("%s\n", bench_failures ? "SOME RESULTS WERE WRONG" : "all results checked against the reference");
    return bench_failures ? 1 : 0;
}
