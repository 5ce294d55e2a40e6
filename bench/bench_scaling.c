/* How the cost grows, on generated geometry (points inside an 11-sided
 * prism; cages: the prism and its subdivisions, and a cube).
 *
 * usage: bench_scaling threads quick|full JSON [--limits LIMITS_JSON]
 *          one thread count (run.sh runs one process per count with
 *          POCL_MAX_PTHREAD_COUNT=1..nproc: PoCL reads it when OpenCL starts):
 *          bind, interpolation (weights beyond the caches) and batched
 *          interpolation throughput.
 *        bench_scaling size quick|full JSON [--limits LIMITS_JSON]
 *          model size 10k to 300k (1M in full) points in a 176-triangle cage,
 *          and cage size 12 to 11,264 triangles around 10k (30k) points:
 *          bind and interpolation times and the fitted growth exponents
 *          (expected: bind ~ points x triangles, interpolation ~ points x
 *          cage vertices).
 * Every measurement is checked against the double reference on a sample;
 * exit status 1 on a wrong result, never for a time. */
#include "bench_common.h"

typedef struct {
    int64_t n;
    int32_t m, t;
    bstats bind, interp;
    double dw, e_interp;
    double read_now; /* read bandwidth for a buffer of the frame's size (bench_frame_bytes), measured around it */
} point_result;

/* limits of the run (bench_limits JSON), when given: the read bandwidth curve */
static bench_limits_t size_limits;

/* Binds n points (inside the unit prism) to the unit cage `spec`, times the
 * bind and the interpolation, checks both on a sample. */
static point_result measure(cd_context *ocl, cd_context *ref, const char *spec, const double *pts, int64_t n,
                            int bind_reps, int interp_reps, cd_binding **keep)
{
    point_result r;
    memset(&r, 0, sizeof r);
    test_mesh cm = bench_unit_cage(spec);
    cd_cage *cage;
    if (cd_cage_create(ref, cm.v, cm.nv, cm.t, cm.nt, &cage, NULL) != CD_OK) bench_die(ref, "cd_cage_create");
    r.n = n;
    r.m = cm.nv;
    r.t = cm.nt;
    double t[64];
    cd_binding *b = NULL;
    for (int k = 0; k < bind_reps; k++) {
        cd_binding_destroy(b);
        b = NULL;
        double t0 = bench_now();
        if (cd_bind(ocl, cage, pts, n, &b) != CD_OK) bench_die(ocl, "cd_bind");
        t[k] = bench_now() - t0;
    }
    r.bind = bench_stats(t, bind_reps);
    int64_t k = 64 < n ? 64 : n;
    int64_t *idx = bench_sample(n, k);
    double *sp = bench_alloc(sizeof(double) * 3 * (size_t)k);
    for (int64_t i = 0; i < k; i++) memcpy(sp + 3 * i, pts + 3 * idx[i], 3 * sizeof(double));
    cd_binding *br;
    if (cd_bind(ref, cage, sp, k, &br) != CD_OK) bench_die(ref, "cd_bind (reference)");
    r.dw = bench_weight_diff(b, br, idx, k);
    char where[96];
    snprintf(where, sizeof where, "%s cage, %lld points", spec, (long long)n);
    bench_check(r.dw < 1e-4, where, "bind: largest weight difference to the double reference", r.dw, 1e-4);
    if (interp_reps > 0) {
        double *moved = bench_alloc(sizeof(double) * 3 * (size_t)cm.nv);
        unsigned seed = 5;
        for (int32_t i = 0; i < 3 * cm.nv; i++) moved[i] = cm.v[i] * 1.1 + geom_random(&seed, -0.05, 0.05);
        double *o = bench_alloc(sizeof(double) * 3 * (size_t)n), *o2 = bench_alloc(sizeof(double) * 3 * (size_t)n);
        r.read_now = bench_limit_now('r', bench_threads(), bench_frame_bytes(n, cm.nv));
        bench_warm_frames(ocl, b, moved, o); /* after the probe, which evicts the frame's data */
        for (int q = 0; q < interp_reps; q++) {
            double t0 = bench_now();
            if (cd_evaluate(ocl, b, moved, CAGE_LEN(b), o, 3 * (size_t)n) != CD_OK) bench_die(ocl, "cd_evaluate");
            t[q] = bench_now() - t0;
        }
        r.interp = bench_stats(t, interp_reps);
        r.read_now = fmax(r.read_now, bench_limit_now('r', bench_threads(), bench_frame_bytes(n, cm.nv)));
        if (size_limits.ok) /* the best seen: other tenants only lower it */
            r.read_now = fmax(r.read_now, bench_read_limit_at(&size_limits, bench_frame_bytes(n, cm.nv) / 1e6));
        if (cd_evaluate(ref, b, moved, CAGE_LEN(b), o2, 3 * (size_t)n) != CD_OK)
            bench_die(ref, "cd_evaluate (reference)");
        for (size_t i = 0; i < 3 * (size_t)n; i++) r.e_interp = fmax(r.e_interp, fabs(o[i] - o2[i]));
        bench_check(r.e_interp <= 1e-5 * 3.5, where, "interpolation: largest difference to the reference", r.e_interp,
                    3.5e-5);
        free(moved);
        free(o);
        free(o2);
    }
    free(idx);
    free(sp);
    cd_binding_destroy(br);
    if (keep) *keep = b;
    else cd_binding_destroy(b);
    cd_cage_destroy(cage);
    geom_free(&cm);
    return r;
}

static void json_point(FILE *js, const point_result *r)
{
    double pairs = (double)r->n * r->t, w = (double)r->n * r->m,
           mb = (double)cd_binding_bytes(r->n, r->m, CD_PRECISION_SINGLE) / 1e6,
           moved = bench_frame_bytes(r->n, r->m) / 1e6;
    fprintf(js, "{\"points\": %lld, \"cage_vertices\": %d, \"cage_triangles\": %d, ", (long long)r->n, r->m, r->t);
    bench_json_stats(js, "bind_s", r->bind, 1);
    fprintf(js, ", \"mpairs_s\": %.3f, \"ns_per_pair\": %.4f", pairs / r->bind.median / 1e6,
            1e9 * r->bind.median / pairs);
    if (r->interp.n) {
        fprintf(js, ", ");
        bench_json_stats(js, "interp_ms", r->interp, 1e3);
        fprintf(js,
                ", \"gweights_s\": %.4f, \"ns_per_weight\": %.5f, \"gbs\": %.3f, \"weights_mb\": %.1f, "
                "\"moved_mb\": %.1f, \"weights_gbs\": %.3f, \"read_now_gbs\": %.3f, ",
                w / r->interp.median / 1e9, 1e9 * r->interp.median / w, moved / 1e3 / r->interp.median, mb, moved,
                mb / 1e3 / r->interp.median, r->read_now);
        bench_json_fraction(js, "fraction_of_read_bandwidth", moved / 1e3 / r->interp.median, r->read_now);
    }
    fprintf(js, ", \"max_weight_diff\": %.3g, \"max_interp_error\": %.3g}", r->dw, r->e_interp);
}

static void print_point(const point_result *r)
{
    double pairs = (double)r->n * r->t, w = (double)r->n * r->m;
    printf("%9lld %7d %7d %10.4f %9.1f %9.3f", (long long)r->n, r->t, r->m, r->bind.median,
           pairs / r->bind.median / 1e6, 1e9 * r->bind.median / pairs);
    if (r->interp.n) {
        double gbs = bench_frame_bytes(r->n, r->m) / 1e9 / r->interp.median; /* every byte the frame moves */
        printf(" %9.3f %9.3f %8.4f %7.1f %6s", 1e3 * r->interp.median, w / r->interp.median / 1e9,
               1e9 * r->interp.median / w, gbs, bench_pct(gbs, r->read_now));
    }
    printf("\n");
}

/* Cost per unit of work from the largest size, fixed cost per call from
 * the smallest (what is left of its time): *fixed, returns the unit cost.
 * Robust to noise at the ends, unlike a least-squares line. */
static double cost_split(const double *x, const double *y, int n, double *fixed)
{
    double per = y[n - 1] / x[n - 1];
    *fixed = fmax(0, y[0] - per * x[0]);
    per = (y[n - 1] - *fixed) / x[n - 1];
    return per;
}

/* Least-squares slope of log(y) against log(x). */
static double loglog_slope(const double *x, const double *y, int n)
{
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (int i = 0; i < n; i++) {
        double a = log(x[i]), b = log(y[i]);
        sx += a;
        sy += b;
        sxx += a * a;
        sxy += a * b;
    }
    double d = n * sxx - sx * sx;
    return d != 0 ? (n * sxy - sx * sy) / d : 0;
}

static int run_size(int full, const char *json, cd_context *ocl, cd_context *ref)
{
    static const int64_t sizes[] = {10000, 30000, 100000, 300000, 1000000};
    static const char *cages[] = {"cube", "prism0", "prism1", "prism2", "prism3", "prism4"};
    const int nsizes = full ? 5 : 4, ncages = 6, reps_b = 3, reps_i = full ? 9 : 5;
    const int64_t cage_points = full ? 30000 : 10000;
    point_result vs[5], cs[6];
    const char *head = "   points   tris  cverts     bind s   Mpair/s   ns/pair  interp ms  Gweight/s  ns/wt     GB/s  "
                       "of read bw (this size, now)\n";
    printf("model size, 176-triangle cage (90 vertices)\n%s", head);
    double *pts = bench_points_in("prism0", sizes[nsizes - 1], 77u);
    for (int i = 0; i < nsizes; i++) {
        vs[i] = measure(ocl, ref, "prism1", pts, sizes[i], reps_b, reps_i, NULL);
        print_point(&vs[i]);
        fflush(stdout);
    }
    printf("\ncage size, %lld points\n%s", (long long)cage_points, head);
    for (int i = 0; i < ncages; i++) {
        cs[i] = measure(ocl, ref, cages[i], pts, cage_points, reps_b, reps_i, NULL);
        print_point(&cs[i]);
        fflush(stdout);
    }
    free(pts);
    /* growth exponents over the larger sizes (the smallest are dominated by fixed costs) */
    double x[6], yb[6], yi[6];
    int from = 1;
    for (int i = from; i < nsizes; i++) {
        x[i - from] = (double)vs[i].n;
        yb[i - from] = vs[i].bind.median;
        yi[i - from] = vs[i].interp.median;
    }
    double bind_n = loglog_slope(x, yb, nsizes - from), interp_n = loglog_slope(x, yi, nsizes - from);
    double xt[6], xm[6];
    for (int i = from; i < ncages; i++) {
        xt[i - from] = cs[i].t;
        xm[i - from] = cs[i].m;
        yb[i - from] = cs[i].bind.median;
        yi[i - from] = cs[i].interp.median;
    }
    double bind_t = loglog_slope(xt, yb, ncages - from), interp_m = loglog_slope(xm, yi, ncages - from);
    /* time = fixed cost per call + cost per pair / per weight, over the model-size sweep */
    double wx[5], tb[5], ti[5], bind_fixed, interp_fixed;
    for (int i = 0; i < nsizes; i++) {
        wx[i] = (double)vs[i].n * vs[i].t;
        tb[i] = vs[i].bind.median;
    }
    double bind_per = cost_split(wx, tb, nsizes, &bind_fixed);
    for (int i = 0; i < nsizes; i++) {
        wx[i] = (double)vs[i].n * vs[i].m;
        ti[i] = vs[i].interp.median;
    }
    double interp_per = cost_split(wx, ti, nsizes, &interp_fixed);
    printf("\ngrowth (log-log slopes, sizes from the second on): bind ~ points^%.2f x triangles^%.2f, "
           "interpolation ~ points^%.2f x cage vertices^%.2f (1 = linear)\n"
           "time = fixed cost per call (from the smallest size) + cost per unit (from the largest): bind %.3f ms + "
           "%.3f ns per pair; interpolation %.3f ms + %.4f ns per weight\n",
           bind_n, bind_t, interp_n, interp_m, 1e3 * bind_fixed, 1e9 * bind_per, 1e3 * interp_fixed, 1e9 * interp_per);
    if (json) {
        FILE *js = fopen(json, "w");
        if (!js) {
            perror(json);
            return 4;
        }
        fprintf(js, "{\"kind\": \"size\", \"mode\": \"%s\", \"threads\": %d,\n \"vertex_sweep\": [",
                full ? "full" : "quick", bench_threads());
        for (int i = 0; i < nsizes; i++) {
            fprintf(js, "%s\n  ", i ? "," : "");
            json_point(js, &vs[i]);
        }
        fprintf(js, "],\n \"cage_sweep\": [");
        for (int i = 0; i < ncages; i++) {
            fprintf(js, "%s\n  ", i ? "," : "");
            json_point(js, &cs[i]);
        }
        fprintf(js,
                "],\n \"growth\": {\"bind_vs_points\": %.3f, \"bind_vs_triangles\": %.3f, \"interp_vs_points\": %.3f, "
                "\"interp_vs_cage_vertices\": %.3f, \"bind_fixed_ms\": %.4f, \"bind_ns_per_pair\": %.4f, "
                "\"interp_fixed_ms\": %.4f, "
                "\"interp_ns_per_weight\": %.5f},\n \"peak_mb\": %.1f, \"wrong_results\": %d}\n",
                bind_n, bind_t, interp_n, interp_m, 1e3 * bind_fixed, 1e9 * bind_per, 1e3 * interp_fixed,
                1e9 * interp_per, bench_peak_mb(), bench_failures);
        fclose(js);
    }
    return 0;
}

static int run_threads(int full, const char *json, const char *limits, cd_context *ocl, cd_context *ref)
{
    const int threads = bench_threads();
    bench_limits_t lim = bench_read_limits(limits);
    char dev[512];
    bench_device(ocl, dev, sizeof dev);
    printf("threads: %d; device: %s\n", threads, dev);
    /* bind: 704-triangle cage */
    double fma_bind = bench_limit_now('f', threads, 0);
    int64_t nb = full ? 100000 : 40000;
    double *pb = bench_points_in("prism0", nb, 11u);
    point_result b = measure(ocl, ref, "prism2", pb, nb, full ? 5 : 3, 0, NULL);
    const double fma_bind_after = bench_limit_now('f', threads, 0);
    free(pb);
    double mps = (double)nb * b.t / b.bind.median / 1e6;
    const double bind_gf = mps * BENCH_BIND_FLOP_PER_PAIR / 1e3;
    fma_bind = fmax(fmax(fma_bind, fma_bind_after), lim.fma_gflops);
    printf("bind, %d-triangle cage, %lld points: %.1f M pairs/s (%.1f-%.1f), %.0f GFLOP/s", b.t, (long long)nb, mps,
           (double)nb * b.t / b.bind.max / 1e6, (double)nb * b.t / b.bind.min / 1e6, bind_gf);
    printf(" = %s of the FMA peak measured around it (%.0f GFLOP/s)\n", bench_pct(bind_gf, fma_bind), fma_bind);
    /* interpolation: weights well beyond the caches */
    int64_t ni = full ? 2000000 : 1200000;
    double *pi = bench_points_in("prism0", ni, 12u);
    point_result in = measure(ocl, ref, "prism1", pi, ni, 1, full ? 15 : 7, NULL);
    free(pi);
    double mb = (double)cd_binding_bytes(ni, in.m, CD_PRECISION_SINGLE) / 1e6,
           moved = bench_frame_bytes(ni, in.m) / 1e6;
    double gbs = moved / 1e3 / in.interp.median;
    printf(
        "interpolation, %d cage vertices, %lld points (%.0f MB of weights, %.0f MB moved a frame with the rest points "
        "and the output): %.2f ms (%.2f-%.2f), %.1f GB/s moved",
        in.m, (long long)ni, mb, moved, 1e3 * in.interp.median, 1e3 * in.interp.min, 1e3 * in.interp.max, gbs);
    printf(" = %s of the read bandwidth for this size measured around it (%.1f GB/s)", bench_pct(gbs, in.read_now),
           in.read_now);
    if (lim.ok)
        printf("; %s of the run's read limit with %d threads (%.1f GB/s)", bench_pct(gbs, lim.read_gbs), lim.threads,
               lim.read_gbs);
    printf("\n");
    /* batched interpolation: the 11,264-triangle cage */
    int64_t nq = full ? 16000 : 4000;
    const int frames = 64;
    double *pq = bench_points_in("prism0", nq, 13u);
    cd_binding *bq = NULL;
    point_result q = measure(ocl, ref, "prism4", pq, nq, 1, 0, &bq);
    free(pq);
    test_mesh cm = bench_unit_cage("prism4");
    double *cg = bench_alloc(sizeof(double) * 3 * (size_t)cm.nv * frames);
    for (int f = 0; f < frames; f++)
        for (int32_t i = 0; i < 3 * cm.nv; i++)
            cg[(size_t)f * 3 * (size_t)cm.nv + (size_t)i] = cm.v[i] * (1 + 0.01 * f);
    float *out = bench_alloc(sizeof(float) * 3 * (size_t)nq * frames);
    const double fma_batch_before = bench_limit_now('f', threads, 0);
    double t[16];
    int reps = full ? 5 : 3;
    for (int r = 0; r < reps; r++) {
        double t0 = bench_now();
        if (cd_evaluate_batch(ocl, bq, frames, cg, (size_t)frames * CAGE_LEN(bq), out, 3 * (size_t)nq * frames) !=
            CD_OK)
            bench_die(ocl, "cd_evaluate_batch");
        t[r] = bench_now() - t0;
    }
    bstats bs = bench_stats(t, reps);
    const double fma_batch = fmax(fmax(fma_batch_before, bench_limit_now('f', threads, 0)), lim.fma_gflops);
    double *o = bench_alloc(sizeof(double) * 3 * (size_t)nq), e = 0;
    if (cd_evaluate(ref, bq, cg + (size_t)(frames - 1) * 3 * (size_t)cm.nv, CAGE_LEN(bq), o, 3 * (size_t)nq) != CD_OK)
        bench_die(ref, "cd_evaluate");
    for (size_t i = 0; i < 3 * (size_t)nq; i++)
        e = fmax(e, fabs(o[i] - out[(size_t)(frames - 1) * 3 * (size_t)nq + i]));
    bench_check(e <= 3.5e-5, "threads: batched interpolation", "largest difference to the reference", e, 3.5e-5);
    double gf = 6.0 * (double)nq * cm.nv * frames / bs.median / 1e9;
    printf("batched interpolation, %d cage vertices, %lld points, %d frames: %.1f GFLOP/s (%.1f-%.1f)", cm.nv,
           (long long)nq, frames, gf, 6.0 * (double)nq * cm.nv * frames / bs.max / 1e9,
           6.0 * (double)nq * cm.nv * frames / bs.min / 1e9);
    printf(" = %s of the FMA peak measured around it (%.0f GFLOP/s)\n", bench_pct(gf, fma_batch), fma_batch);
    if (json) {
        FILE *js = fopen(json, "w");
        if (!js) {
            perror(json);
            return 4;
        }
        fprintf(js, "{\"kind\": \"threads\", \"mode\": \"%s\", \"threads\": %d, ", full ? "full" : "quick", threads);
        bench_json_str(js, "device", dev);
        fprintf(js, ",\n \"bind\": ");
        json_point(js, &b);
        fprintf(js, ",\n \"interpolate\": ");
        json_point(js, &in);
        fprintf(js, ",\n \"batch\": {\"points\": %lld, \"cage_vertices\": %d, \"frames\": %d, ", (long long)nq, cm.nv,
                frames);
        bench_json_stats(js, "seconds", bs, 1);
        fprintf(js, ", \"gflops\": %.3f, \"gflops_min\": %.3f, \"gflops_max\": %.3f, \"max_error\": %.3g},\n", gf,
                6.0 * (double)nq * cm.nv * frames / bs.max / 1e9, 6.0 * (double)nq * cm.nv * frames / bs.min / 1e9, e);
        fprintf(js, " \"limits\": {\"threads\": %d, \"read_gbs\": %.3f, \"fma_gflops\": %.2f},\n", lim.threads,
                lim.read_gbs, lim.fma_gflops);
        fprintf(js, " \"limits_now\": {\"read_gbs\": %.3f, \"fma_gflops_bind\": %.2f, \"fma_gflops_batch\": %.2f},\n",
                in.read_now, fma_bind, fma_batch);
        fprintf(js, " ");
        bench_json_fraction(js, "fraction_of_read_bandwidth", gbs, in.read_now);
        fprintf(js, ", ");
        bench_json_fraction(js, "fraction_of_fma_peak", gf, fma_batch);
        fprintf(js, ", \"bind_gflops\": %.3f, ", bind_gf);
        bench_json_fraction(js, "bind_fraction_of_fma_peak", bind_gf, fma_bind);
        fprintf(js, ", \"peak_mb\": %.1f, \"bench_defects\": %d, \"wrong_results\": %d}\n", bench_peak_mb(),
                bench_defects, bench_failures);
        fclose(js);
    }
    (void)q;
    free(cg);
    free(out);
    free(o);
    geom_free(&cm);
    cd_binding_destroy(bq);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 3 || (strcmp(argv[1], "threads") && strcmp(argv[1], "size"))) {
        fprintf(stderr, "usage: bench_scaling threads|size quick|full [JSON] [--limits FILE]\n");
        return 2;
    }
    int full = !strcmp(argv[2], "full");
    const char *json = argc > 3 && argv[3][0] != '-' ? argv[3] : NULL, *limits = NULL;
    for (int i = 3; i + 1 < argc; i++)
        if (!strcmp(argv[i], "--limits")) limits = argv[i + 1];
    cd_context *ocl = bench_context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE);
    cd_context *ref = bench_context(CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE);
    { /* warm-up: kernel build or PoCL's cache */
        double *p = bench_points_in("prism0", 64, 1u);
        measure(ocl, ref, "prism0", p, 64, 1, 1, NULL);
        free(p);
    }
    size_limits = bench_read_limits(limits);
    int rc = !strcmp(argv[1], "size") ? run_size(full, json, ocl, ref) : run_threads(full, json, limits, ocl, ref);
    cd_context_destroy(ocl);
    cd_context_destroy(ref);
    if (rc) return rc;
    printf("%s\n", bench_failures ? "SOME RESULTS WERE WRONG" : "all results checked against the reference");
    return bench_failures ? 1 : 0;
}
