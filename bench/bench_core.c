/* Per-case benchmark: bind (pairs/s), cage factorisation and per-frame
 * solve, interpolation (weights/s, GB/s), batched interpolation (GFLOP/s),
 * end-to-end frames per second and peak memory, against the scalar double
 * reference and the machine's limits (bench_limits, same run).  Every
 * result is checked against the reference on a sample; a wrong result makes
 * the exit status 1, a time never does.
 *
 * usage: bench_core [quick|full] [JSON]            every case of the mode in this
 *                                                  process, limits measured here
 *        bench_core quick|full --case NAME --json JSON [--limits LIMITS_JSON]
 *                                                  one case (run.sh: one process per
 *                                                  case, so peak memory is per case)
 *        bench_core --list quick|full              the case names of a mode
 * Real models are read from $CD_BENCH_DATA or ../shared/data when present
 * (CD_BENCH_DATA=none forces the generated stand-ins).  run.sh runs it with
 * OPENBLAS_NUM_THREADS=1, as the command line runs CHOLMOD's BLAS (its idle
 * workers would spin on the interpolation's cores after each solve). */
#include "bench_common.h"
#include "autovec_mvc.h"
#include <sys/resource.h>

#define FRAMES 64 /* frames of the batched interpolation and of the solve timing */

typedef struct {
    int bind, interp, batch, e2e, create;
    double ref_pairs;
} reps_t;

/* The library's note of which bind kernel ran (its log callback): the host
 * kernel on CPU devices, else the OpenCL kernel. */
static char bind_path[256] = "OpenCL kernel (mvc_bind)";
static void note_bind_path(void *user, cd_log_level level, const char *message)
{
    (void)user;
    (void)level;
    if (!strncmp(message, "bind: host kernel ", 18)) snprintf(bind_path, sizeof bind_path, "%s", message + 6);
}

/* Working sets above this are read from DRAM: twice the last-level cache,
 * as the kernel reports it for this CPU (sysfs; the C library may give the
 * whole package's: 256 MB on a 2-core virtual machine with 32 MB), else the
 * C library's, else 64 MB. */
static double bench_dram_bytes(void)
{
    long l3 = -1;
    FILE *f = fopen("/sys/devices/system/cpu/cpu0/cache/index3/size", "r");
    if (f) {
        char unit = 0;
        if (fscanf(f, "%ld%c", &l3, &unit) < 1) l3 = -1;
        else if (unit == 'K') l3 *= 1024;
        else if (unit == 'M') l3 *= 1048576;
        fclose(f);
    }
#ifdef _SC_LEVEL3_CACHE_SIZE
    if (l3 <= 0) l3 = sysconf(_SC_LEVEL3_CACHE_SIZE);
#endif
    return l3 > 0 ? 2.0 * (double)l3 : 64.0 * 1048576;
}

static double max_abs_diff_d(const double *a, const double *b, size_t n)
{
    double e = 0;
    for (size_t i = 0; i < n; i++) e = fmax(e, fabs(a[i] - b[i]));
    return e;
}

/* The single-frame interpolation's figures.  A frame moves every byte of
 * the weights, reads the rest points (3 doubles a point) and writes the
 * output (3 doubles a point with cd_evaluate): the GB/s and the fraction
 * of the read bandwidth count all of it (the weights alone: weights_gbs),
 * against the read bandwidth of a buffer of that size. */
typedef struct {
    bstats interp;
    double weights_mb, rest_mb, output_mb, moved_mb, gbs, read_limit, read_curve, tref, e_interp, e_sample;
    double paired; /* frames beyond the caches: over a probe just before each group of them (NAN otherwise) */
} interp_result;

enum { PAIRED_GROUPS = 7, PAIRED_FRAMES = 3 };

/* A frame beyond the caches against the read bandwidth of its moment: a
 * read probe's buffer of the frame's size (up to 1 GB) made once, then in
 * PAIRED_GROUPS groups a probe trial and just after it PAIRED_FRAMES
 * frames; each group's GB/s (its median frame) over its probe; the median
 * of those ratios.  The 2-core virtual machine's DRAM bandwidth moves
 * between about 30 and 53 GB/s within a minute, so the best probe of the
 * run and the frames' median may come from different moments (as for the
 * bind's paired figure).  In this process (a probe in a child process
 * faults its buffer in afresh each time, and the frames after it ran
 * slower): called after the case's peak memory is read.  NAN if the
 * buffer cannot be had. */
static double frame_paired_fraction(cd_context *ocl, const cd_binding *b, const double *dc, double *out, int64_t n,
                                    double moved_mb, int threads)
{
    bench_read_probe probe;
    if (!bench_read_probe_open(&probe, threads, (size_t)fmin(1e6 * moved_mb, 1024.0 * 1048576))) return NAN;
    double ratio[PAIRED_GROUPS], t[PAIRED_FRAMES];
    for (int g = 0; g < PAIRED_GROUPS; g++) {
        const double read = bench_read_probe_trial(&probe);
        for (int k = 0; k < PAIRED_FRAMES; k++) {
            const double t0 = bench_now();
            if (cd_evaluate(ocl, b, dc, CAGE_LEN(b), out, 3 * (size_t)n) != CD_OK) bench_die(ocl, "cd_evaluate");
            t[k] = bench_now() - t0;
        }
        ratio[g] = moved_mb / 1e3 / bench_stats(t, PAIRED_FRAMES).median / read;
    }
    bench_read_probe_close(&probe);
    return bench_stats(ratio, PAIRED_GROUPS).median;
}

static interp_result measure_interpolation(const bench_case *c, int reps, bench_limits_t lim, cd_context *ocl,
                                           cd_context *ref, const cd_binding *b, const cd_binding *bref,
                                           const double *dc, const int64_t *idx, int64_t nref, int threads, double *out,
                                           double *out_ref)
{
    interp_result r;
    const int64_t n = c->n;
    double t[128];
    r.weights_mb = (double)cd_binding_bytes(n, cd_binding_cage_vertex_count(b), CD_PRECISION_SINGLE) / 1e6;
    r.rest_mb = 3.0 * sizeof(double) * (double)n / 1e6;
    r.output_mb = 3.0 * sizeof(double) * (double)n / 1e6;
    r.moved_mb = bench_frame_bytes(n, cd_binding_cage_vertex_count(b)) / 1e6; /* the three above */
    /* the read bandwidth for a buffer of this size, measured just before (the machine may be shared) */
    const double read_now = bench_limit_now('r', threads, 1e6 * r.moved_mb);
    bench_warm_frames(ocl, b, dc, out); /* after the probe, which evicts the frame's data */
    for (int k = 0; k < reps; k++) {
        double t0 = bench_now();
        if (cd_evaluate(ocl, b, dc, CAGE_LEN(b), out, 3 * (size_t)n) != CD_OK) bench_die(ocl, "cd_evaluate");
        t[k] = bench_now() - t0;
    }
    r.interp = bench_stats(t, reps);
    const double read_after = bench_limit_now('r', threads, 1e6 * r.moved_mb);
    double t0 = bench_now();
    if (cd_evaluate(ref, b, dc, CAGE_LEN(b), out_ref, 3 * (size_t)n) != CD_OK)
        bench_die(ref, "cd_evaluate (reference)");
    r.tref = bench_now() - t0;
    r.e_interp = max_abs_diff_d(out, out_ref, 3 * (size_t)n);
    bench_check(r.e_interp <= 1e-5 * c->scale, c->def->name,
                "interpolation: largest difference to the reference (same weights)", r.e_interp, 1e-5 * c->scale);
    /* end to end on the sample: double reference bind + reference evaluation */
    double *sref = bench_alloc(sizeof(double) * 3 * (size_t)nref);
    r.e_sample = 0;
    if (cd_evaluate(ref, bref, dc, CAGE_LEN(bref), sref, 3 * (size_t)nref) != CD_OK)
        bench_die(ref, "cd_evaluate (reference sample)");
    for (int64_t i = 0; i < nref; i++)
        for (int j = 0; j < 3; j++) r.e_sample = fmax(r.e_sample, fabs(sref[3 * i + j] - out[3 * idx[i] + j]));
    free(sref);
    bench_check(r.e_sample <= 1e-4 * c->scale, c->def->name,
                "bind + interpolation: largest difference to the double reference on the sample", r.e_sample,
                1e-4 * c->scale);
    r.gbs = r.moved_mb / 1e3 / r.interp.median;
    r.read_curve = lim.ok ? bench_read_limit_at(&lim, r.moved_mb) : 0;
    r.read_limit = fmax(fmax(read_now, read_after), r.read_curve); /* the best seen: others only lower it */
    const int dram = 1e6 * r.moved_mb > bench_dram_bytes();
    const double dram_limit = dram ? fmax(lim.read_gbs, r.read_limit) : lim.read_gbs; /* as in json_interpolation */
    r.paired = NAN;                                                                   /* run_case measures it last */
    printf("   interpolation (%s cage): %.3f ms (%.3f-%.3f), %.2f G weights/s, %.1f GB/s moved (%.0f MB of weights + "
           "%.0f MB of rest points + %.0f MB of output = %.0f MB a frame; the weights alone %.1f GB/s)",
           c->deformed ? "published deformed" : "solved", 1e3 * r.interp.median, 1e3 * r.interp.min, 1e3 * r.interp.max,
           (double)n * cd_binding_cage_vertex_count(b) / r.interp.median / 1e9, r.gbs, r.weights_mb, r.rest_mb,
           r.output_mb, r.moved_mb, r.weights_mb / 1e3 / r.interp.median);
    printf(" = %s of the read bandwidth for this size measured around it or at the start of the run, the better (%.1f "
           "GB/s; at the start %.1f GB/s; %s of %.1f GB/s from DRAM)",
           bench_pct(r.gbs, r.read_limit), r.read_limit, r.read_curve,
           dram ? bench_pct(r.gbs, dram_limit) : "in cache: not limited by", dram_limit);
    printf("; reference %.1f ms (%.1fx); max error %.2g (sample vs double bind %.2g)\n", 1e3 * r.tref,
           r.tref / r.interp.median, r.e_interp, r.e_sample);
    return r;
}

/* The "interpolate" object of the case's JSON: gbs and the fractions count
 * every byte a frame moves (moved_mb); weights_gbs the weights alone. */
static void json_interpolation(FILE *js, const interp_result *r, int64_t n, int32_t m, bench_limits_t lim,
                               int published)
{
    const double med = r->interp.median;
    fprintf(js, " \"interpolate\": {");
    bench_json_stats(js, "ms", r->interp, 1e3);
    fprintf(js,
            ", \"gweights_s\": %.4f, \"gbs\": {\"median\": %.3f, \"min\": %.3f, \"max\": %.3f}, \"weights_mb\": %.1f, "
            "\"rest_mb\": %.1f, \"output_mb\": %.1f, \"moved_mb\": %.1f, \"weights_gbs\": %.3f, "
            "\"read_limit_gbs\": %.3f, \"read_limit_run_gbs\": %.3f, "
            "\"reference_ms\": %.3f, \"speedup_vs_reference\": %.2f, \"max_error\": %.3g, \"sample_error\": %.3g, "
            "\"deformed_cage\": \"%s\", ",
            (double)n * m / med / 1e9, r->gbs, r->moved_mb / 1e3 / r->interp.max, r->moved_mb / 1e3 / r->interp.min,
            r->weights_mb, r->rest_mb, r->output_mb, r->moved_mb, r->weights_mb / 1e3 / med, r->read_limit,
            r->read_curve, 1e3 * r->tref, r->tref / med, r->e_interp, r->e_sample, published ? "published" : "solved");
    bench_json_fraction(js, "fraction_of_read_bandwidth", r->gbs, r->read_limit);
    /* the DRAM bandwidth limits only what does not fit in the caches (a few
     * MB read from the last-level cache go faster); for such a frame the
     * probes around it measured DRAM too: the best of them and the run's
     * start (the bandwidth of this shared machine moves by a few % between
     * the two, which had flagged a frame at 101% of the start's figure) */
    if (1e6 * r->moved_mb > bench_dram_bytes()) {
        fprintf(js, ", ");
        bench_json_fraction(js, "fraction_of_dram_bandwidth", r->gbs, fmax(lim.read_gbs, r->read_limit));
        fprintf(js, ", ");
        bench_json_fraction(js, "fraction_of_read_bandwidth_paired", r->paired, 1);
    }
    fprintf(js, "},\n");
}

/* The binds' CPU time split (getrusage, summed over the reps): system
 * time is the kernel faulting in and zeroing fresh pages (the first bind's
 * weights, then whatever else the bind allocates; later binds write into
 * the context's spare block, the weights of the binding destroyed before
 * them; on a virtual machine that backs guest memory lazily fresh pages
 * are a large part), user time the bind itself.  The share of the wall
 * time the kernel's part explains, and the GFLOP/s of the rest. */
typedef struct {
    double user, system;
} cpu_seconds;

static cpu_seconds cpu_now(void)
{
    struct rusage u;
    getrusage(RUSAGE_SELF, &u);
    return (cpu_seconds){(double)u.ru_utime.tv_sec + 1e-6 * (double)u.ru_utime.tv_usec,
                         (double)u.ru_stime.tv_sec + 1e-6 * (double)u.ru_stime.tv_usec};
}

typedef struct {
    double system_share, rest_gflops;
} bind_split;

static bind_split split_bind(cpu_seconds before, cpu_seconds after, double median, double pairs)
{
    const double user = after.user - before.user, system = after.system - before.system;
    bind_split f = {user + system > 0 ? system / (user + system) : 0, 0};
    if (f.system_share < 1) f.rest_gflops = pairs * BENCH_BIND_FLOP_PER_PAIR / (median * (1 - f.system_share)) / 1e9;
    return f;
}

/* The timed binds' steps (cd_binding_timings), each the median over the
 * binds: the MVC pass over all pairs (with the packing of the points and
 * the per-tile normalisation where the host kernel runs), the careful path
 * and the rest of the call (checks, copies, the points' sides). */
typedef struct {
    double kernel, careful, rest;
    int64_t careful_pairs;
} bind_steps;

static bind_steps split_steps(double *kernel, double *careful, double *rest, int reps, int64_t careful_pairs)
{
    bind_steps s = {bench_stats(kernel, reps).median, bench_stats(careful, reps).median, bench_stats(rest, reps).median,
                    careful_pairs};
    return s;
}

/* The gcc-vectorised C peer (autovec_mvc.h) on the first points of the case
 * (about `pairs` pairs), its weight buffer fresh for the first run and
 * written again by the later ones, as cd_bind's (the context's spare block),
 * on the run's threads: M pairs/s (median), and its largest difference to
 * our weights (normalised) on a sample of those points. */
typedef struct {
    double mpairs_s, max_diff;
    int64_t points;
} autovec_result;

static autovec_result measure_autovec(const bench_case *c, const cd_binding *b, int threads, int reps, double pairs)
{
    autovec_result r = {0, 0, 0};
    const int32_t m = c->cage.nv, T = c->cage.nt;
    int64_t n = (int64_t)(pairs / T) / 16 * 16;
    if (n < 16) n = 16;
    if (n > c->n) n = c->n;
    float *xyz = bench_alloc(sizeof(float) * 3 * (size_t)n);
    for (int64_t i = 0; i < n; i++)
        for (int k = 0; k < 3; k++) xyz[(size_t)k * (size_t)n + (size_t)i] = (float)c->points[3 * i + k];
    double t[32], *row = bench_alloc(sizeof(double) * (size_t)m);
    float *w = NULL;
    for (int k = 0; k < reps && k < 32; k++) {
        double t0 = bench_now();
        if (!w) w = bench_alloc(sizeof(float) * (size_t)m * (size_t)n); /* fresh for the first run, as cd_bind's */
        autovec_bind(xyz, xyz + n, xyz + 2 * n, n, c->cage.v, c->cage.t, T, m, threads, w);
        t[k] = bench_now() - t0;
    }
    for (int64_t i = 0; i < n; i += n / 257 + 1) {
        double sum = 0;
        for (int32_t v = 0; v < m; v++) sum += w[(size_t)v * (size_t)n + (size_t)i];
        if (cd_binding_weights(NULL, b, i, row, (size_t)m) != CD_OK) break;
        for (int32_t v = 0; v < m; v++)
            r.max_diff = fmax(r.max_diff, fabs(w[(size_t)v * (size_t)n + (size_t)i] / sum - row[v]));
    }
    r.points = n;
    r.mpairs_s = (double)n * T / bench_stats(t, reps < 32 ? reps : 32).median / 1e6;
    free(w);
    free(xyz);
    free(row);
    return r;
}

static void run_case(const bench_case_def *def, int full, bench_limits_t lim, FILE *js, cd_context *ocl,
                     cd_context *ref, const char *device, int threads)
{
    reps_t R = full ? (reps_t){7, 21, 7, 21, 5, 2e7} : (reps_t){3, 7, 3, 7, 3, 4e6};
    int failures_before = bench_failures;
    bench_case c = bench_make_case(ref, def, full, 0);
    const int64_t n = c.n;
    const int32_t m = c.cage.nv, T = c.cage.nt;
    printf("== %s: %s%s\n   model: %s\n   cage: %s (%d vertices)\n", def->name, def->label,
           c.real ? "" : " (no data directory: generated stand-in of the same size)", c.model_desc, c.cage_desc, m);
    cd_cage *cage = NULL;
    cd_cage_report rep = {.struct_size = sizeof rep};
    if (cd_cage_create(ref, c.cage.v, m, c.cage.t, T, &cage, &rep) != CD_OK) bench_die(ref, "cd_cage_create");

    /* warm-up: kernel build (or PoCL's cache), first-touch of the queue */
    {
        cd_binding *w = NULL;
        int64_t k = n < 64 ? n : 64;
        if (cd_bind(ocl, cage, c.points, k, &w) != CD_OK) bench_die(ocl, "cd_bind (warm-up)");
        double *o = bench_alloc(sizeof(double) * 3 * (size_t)k);
        if (cd_evaluate(ocl, w, c.cage.v, CAGE_LEN(w), o, 3 * (size_t)k) != CD_OK)
            bench_die(ocl, "cd_evaluate (warm-up)");
        free(o);
        cd_binding_destroy(w);
    }

    /* ---- bind */
    snprintf(bind_path, sizeof bind_path, "OpenCL kernel (mvc_bind)"); /* the log says if the host kernel ran */
    const double fma_bind = bench_limit_now('f', threads, 0);
    double t[128];
    cd_binding *b = NULL;
    int bind_reps = R.bind;
    cpu_seconds cpu_before_bind = {0, 0}, cpu_after_bind = {0, 0}; /* summed over the binds alone */
    double step_kernel[128], step_careful[128], step_rest[128];    /* each bind's steps (cd_binding_timings) */
    int64_t careful_pairs = 0;
    const double pairs = (double)n * T;
    double paired[128]; /* each bind's GFLOP/s over an FMA probe run just before it */
    for (int r = 0; r < bind_reps; r++) {
        cd_binding_destroy(b);
        b = NULL;
        const double probe = bench_fma_gflops(threads, 1, NULL);
        const cpu_seconds cpu0 = cpu_now();
        double t0 = bench_now();
        if (cd_bind(ocl, cage, c.points, n, &b) != CD_OK) bench_die(ocl, "cd_bind");
        t[r] = bench_now() - t0;
        const cpu_seconds cpu1 = cpu_now();
        paired[r] = pairs * BENCH_BIND_FLOP_PER_PAIR / t[r] / 1e9 / probe;
        cd_bind_timings tm;
        memset(&tm, 0, sizeof tm);
        tm.struct_size = sizeof tm;
        if (cd_binding_timings(ocl, b, &tm) != CD_OK) bench_die(ocl, "cd_binding_timings");
        step_kernel[r] = tm.kernel, step_careful[r] = tm.careful, step_rest[r] = tm.total - tm.kernel - tm.careful;
        careful_pairs = tm.careful_pairs;
        cpu_before_bind.user += cpu0.user, cpu_before_bind.system += cpu0.system;
        cpu_after_bind.user += cpu1.user, cpu_after_bind.system += cpu1.system;
        if (r == 0 && t[0] > 4 && bind_reps > 3) bind_reps = 3; /* long binds: 3 are enough for a median */
        /* short binds: more of them, up to a quarter second in all (at most
         * 63), so that a moment of the shared machine's noise does not
         * move the median */
        if (r == bind_reps - 1 && full && bind_reps < 63 && t[r] < 0.05) {
            double spent = 0;
            for (int k = 0; k <= r; k++) spent += t[k];
            if (spent < 0.25) bind_reps++;
        }
    }
    const double first_bind_s = t[0]; /* before bench_stats sorts t[] (which later steps reuse) */
    bstats bind = bench_stats(t, bind_reps);
    const bind_steps steps = split_steps(step_kernel, step_careful, step_rest, bind_reps, careful_pairs);
    const double fma_bind_after = bench_limit_now('f', threads, 0);
    int64_t nref = (int64_t)(R.ref_pairs / T);
    if (nref > 2000) nref = 2000;
    if (nref < 16) nref = 16;
    if (nref > n) nref = n;
    int64_t *idx = bench_sample(n, nref);
    double *sp = bench_alloc(sizeof(double) * 3 * (size_t)nref);
    for (int64_t i = 0; i < nref; i++) memcpy(sp + 3 * i, c.points + 3 * idx[i], 3 * sizeof(double));
    cd_binding *bref = NULL;
    double t0 = bench_now();
    if (cd_bind(ref, cage, sp, nref, &bref) != CD_OK) bench_die(ref, "cd_bind (reference)");
    double tref = bench_now() - t0;
    double dw = bench_weight_diff(b, bref, idx, nref);
    bench_check(dw < 1e-4, def->name, "bind: largest weight difference to the double reference", dw, 1e-4);
    int64_t outside = 0;
    cd_cage_winding(ref, cage, sp, nref, NULL, &outside);
    double ref_mps = (double)nref * T / tref / 1e6;
    const autovec_result av = measure_autovec(&c, b, threads, R.bind, full ? 1e8 : 3e7);
    const double fma_bind_limit = fmax(fmax(fma_bind, fma_bind_after), lim.fma_gflops);
    const double bind_gflops = pairs / bind.median * BENCH_BIND_FLOP_PER_PAIR / 1e9;
    const double paired_fraction = bench_stats(paired, bind_reps).median;
    printf("   bind: %.1f M pairs/s (%.1f-%.1f), %.3f s, %.0f GFLOP/s = %s of the FMA peak (measured around it or at "
           "the start); reference %.2f M pairs/s (%lld "
           "points): %.1fx; max |dw| %.2g; sample outside the cage: %lld of %lld\n",
           pairs / bind.median / 1e6, pairs / bind.max / 1e6, pairs / bind.min / 1e6, bind.median, bind_gflops,
           bench_pct(bind_gflops, fma_bind_limit), ref_mps, (long long)nref, pairs / bind.median / 1e6 / ref_mps, dw,
           (long long)outside, (long long)nref);
    printf("   bind path: %s; FMA peak measured around it %.0f GFLOP/s\n", bind_path, fma_bind_limit);
    printf("   bind against an FMA probe run just before each bind (one trial, the same threads; median of the "
           "binds' ratios): %s\n",
           bench_pct(paired_fraction, 1));
    const bind_split ft = split_bind(cpu_before_bind, cpu_after_bind, bind.median, pairs);
    printf("   the binds' CPU time: %.0f%% system time (page faults: the kernel zeroing fresh memory, mostly the first "
           "bind's %.0f MB of weights; the later binds reuse them); the "
           "rest %.0f GFLOP/s = %s of the FMA peak; the first bind (fresh weights) %.1f M pairs/s\n",
           100 * ft.system_share, (double)cd_binding_bytes(n, m, CD_PRECISION_SINGLE) / 1e6, ft.rest_gflops,
           bench_pct(ft.rest_gflops, fma_bind_limit), pairs / first_bind_s / 1e6);
    const double pass_gflops = steps.kernel > 0 ? pairs / steps.kernel * BENCH_BIND_FLOP_PER_PAIR / 1e9 : 0;
    printf("   the bind's steps (medians): the MVC pass %.2f ms (%.0f GFLOP/s = %s of the FMA peak), the careful path "
           "%.2f ms (%lld pairs, %.2f%%), the rest %.2f ms\n",
           1e3 * steps.kernel, pass_gflops, bench_pct(pass_gflops, fma_bind_limit), 1e3 * steps.careful,
           (long long)steps.careful_pairs, 100.0 * (double)steps.careful_pairs / pairs, 1e3 * steps.rest);
    printf("   gcc-vectorised C (float, no careful path; %lld points): %.1f M pairs/s, ours %.2fx; max |dw| to ours "
           "%.2g\n",
           (long long)av.points, av.mpairs_s, pairs / bind.median / 1e6 / av.mpairs_s, av.max_diff);

    /* ---- cage solver: factorisation (analysis + numeric), refactorisation, per-frame solve */
    int h = m / 3 < 12 ? m / 3 : 12;
    if (h < 1) h = 1;
    int32_t *handles = bench_alloc(sizeof(int32_t) * (size_t)h), *other = bench_alloc(sizeof(int32_t) * (size_t)h);
    const double *cv = cd_cage_vertices(cage);
    bench_spread_handles(cv, m, h, handles);
    memcpy(other, handles, sizeof(int32_t) * (size_t)h);
    for (int32_t v = 0; v < m; v++) { /* second set: the last handle moved to a free vertex */
        int used = 0;
        for (int k = 0; k < h; k++) used |= handles[k] == v;
        if (!used) {
            other[h - 1] = v;
            break;
        }
    }
    cd_solver *s = NULL;
    for (int r = 0; r < R.create; r++) {
        cd_solver_destroy(s);
        s = NULL;
        t0 = bench_now();
        if (cd_solver_create(ref, cage, handles, h, NULL, &s) != CD_OK) bench_die(ref, "cd_solver_create");
        t[r] = bench_now() - t0;
    }
    bstats create = bench_stats(t, R.create);
    int nref_f = full ? 10 : 4;
    for (int r = 0; r < nref_f; r++) {
        t0 = bench_now();
        if (cd_solver_set_handles(ref, s, r % 2 ? handles : other, h) != CD_OK) bench_die(ref, "cd_solver_set_handles");
        t[r] = bench_now() - t0;
    }
    bstats refactor = bench_stats(t, nref_f);
    double *targets = bench_alloc(sizeof(double) * 3 * (size_t)h);
    double *cages = bench_alloc(sizeof(double) * 3 * (size_t)m * FRAMES);
    double *solve_t = bench_alloc(sizeof(double) * FRAMES);
    for (int f = 0; f < FRAMES; f++) {
        bench_frame_targets(cv, handles, h, f + 1, c.diag, targets);
        t0 = bench_now();
        if (cd_solver_solve(ref, s, targets, TARGETS_LEN(s), cages + (size_t)f * 3 * (size_t)m, 3 * (size_t)m) != CD_OK)
            bench_die(ref, "cd_solver_solve");
        solve_t[f] = bench_now() - t0;
    }
    bstats solve = bench_stats(solve_t, FRAMES);
    printf(
        "   cage solver (%d handles): factorisation %.2f ms (%.2f-%.2f), refactorisation %.2f ms, solve %.3f ms/frame "
        "(%.3f-%.3f)\n",
        h, 1e3 * create.median, 1e3 * create.min, 1e3 * create.max, 1e3 * refactor.median, 1e3 * solve.median,
        1e3 * solve.min, 1e3 * solve.max);

    /* ---- interpolation, one frame */
    const double *dc = c.deformed ? c.deformed : cages;
    double *out = bench_alloc(sizeof(double) * 3 * (size_t)n), *out_ref = bench_alloc(sizeof(double) * 3 * (size_t)n);
    interp_result ir = measure_interpolation(&c, R.interp, lim, ocl, ref, b, bref, dc, idx, nref, threads, out,
                                             out_ref);

    /* ---- batched interpolation */
    float *outb = bench_alloc(sizeof(float) * 3 * (size_t)n * FRAMES);
    const double fma_now = bench_limit_now('f', threads, 0);
    int batch_reps = R.batch;
    for (int r = 0; r < batch_reps; r++) {
        t0 = bench_now();
        if (cd_evaluate_batch(ocl, b, FRAMES, cages, (size_t)FRAMES * CAGE_LEN(b), outb, 3 * (size_t)n * FRAMES) !=
            CD_OK)
            bench_die(ocl, "cd_evaluate_batch");
        t[r] = bench_now() - t0;
        if (r == 0 && t[0] > 4 && batch_reps > 3) batch_reps = 3;
    }
    bstats batch = bench_stats(t, batch_reps);
    const double fma_after = bench_limit_now('f', threads, 0);
    const double fma_limit = fmax(fmax(fma_now, fma_after), lim.fma_gflops);
    if (cd_evaluate(ref, b, cages + (size_t)(FRAMES - 1) * 3 * (size_t)m, CAGE_LEN(b), out_ref, 3 * (size_t)n) != CD_OK)
        bench_die(ref, "cd_evaluate (reference)");
    double e_batch = 0;
    const float *last = outb + (size_t)(FRAMES - 1) * 3 * (size_t)n;
    for (size_t i = 0; i < 3 * (size_t)n; i++) e_batch = fmax(e_batch, fabs((double)last[i] - out_ref[i]));
    bench_check(e_batch <= 1e-5 * c.scale, def->name, "batched interpolation: largest difference to the reference",
                e_batch, 1e-5 * c.scale);
    const double gflops = 6.0 * (double)n * m * FRAMES / batch.median / 1e9;
    printf("   batched interpolation, %d frames: %.3f ms/frame (%.3f-%.3f), %.1f GFLOP/s", FRAMES,
           1e3 * batch.median / FRAMES, 1e3 * batch.min / FRAMES, 1e3 * batch.max / FRAMES, gflops);
    printf(" = %s of the FMA peak measured around it or at the start of the run, the better (%.0f GFLOP/s; at the "
           "start %.0f)",
           bench_pct(gflops, fma_limit), fma_limit, lim.fma_gflops);
    printf("; max error %.2g\n", e_batch);

    /* ---- end to end: solve the cage from the handles, deform the model
     * (after warm-up frames: the batch above evicted the frame's data) */
    bench_warm_frames(ocl, b, cages, out);
    for (int f = 0; f < R.e2e; f++) {
        t0 = bench_now();
        bench_frame_targets(cv, handles, h, 100 + f, c.diag, targets);
        if (cd_solver_solve(ref, s, targets, TARGETS_LEN(s), cages, 3 * (size_t)m) != CD_OK)
            bench_die(ref, "cd_solver_solve");
        if (cd_evaluate(ocl, b, cages, CAGE_LEN(b), out, 3 * (size_t)n) != CD_OK) bench_die(ocl, "cd_evaluate");
        t[f] = bench_now() - t0;
    }
    bstats e2e = bench_stats(t, R.e2e);
    t0 = bench_now();
    for (int f = 0; f < FRAMES; f++) {
        bench_frame_targets(cv, handles, h, 200 + f, c.diag, targets);
        if (cd_solver_solve(ref, s, targets, TARGETS_LEN(s), cages + (size_t)f * 3 * (size_t)m, 3 * (size_t)m) != CD_OK)
            bench_die(ref, "cd_solver_solve");
    }
    if (cd_evaluate_batch(ocl, b, FRAMES, cages, (size_t)FRAMES * CAGE_LEN(b), outb, 3 * (size_t)n * FRAMES) != CD_OK)
        bench_die(ocl, "cd_evaluate_batch");
    double tb_e2e = bench_now() - t0;
    double peak = bench_peak_mb();
    printf("   end to end (solve + interpolate): %.2f ms/frame = %.1f frames/s (%.1f-%.1f); batched %d frames: %.1f "
           "frames/s; "
           "peak memory %.0f MB\n",
           1e3 * e2e.median, 1 / e2e.median, 1 / e2e.max, 1 / e2e.min, FRAMES, FRAMES / tb_e2e, peak);
    if (1e6 * ir.moved_mb > bench_dram_bytes()) { /* after the peak: its probe buffer is not the case's memory */
        ir.paired = frame_paired_fraction(ocl, b, dc, out, n, ir.moved_mb, threads);
        printf("   interpolation against a read probe just before each of %d groups of %d frames (median of the "
               "groups' ratios): %s\n",
               PAIRED_GROUPS, PAIRED_FRAMES, bench_pct(ir.paired, 1));
    }

    int wrong = bench_failures - failures_before;
    if (js) {
        fprintf(js, "{");
        bench_json_str(js, "case", def->name);
        fprintf(js, ", ");
        bench_json_str(js, "label", def->label);
        fprintf(js, ", ");
        bench_json_str(js, "model", c.model_desc);
        fprintf(js, ", ");
        bench_json_str(js, "cage", c.cage_desc);
        fprintf(js, ", ");
        bench_json_str(js, "note", def->note ? def->note : "");
        fprintf(js, ", ");
        bench_json_str(js, "device", device);
        fprintf(js,
                ",\n \"real_data\": %s, \"mode\": \"%s\", \"threads\": %d, \"points\": %lld, \"model_vertices\": %lld, "
                "\"model_triangles\": %lld, \"subsample\": %d, \"cage_vertices\": %d, \"cage_triangles\": %d, "
                "\"handles\": %d, "
                "\"load_ms\": %.1f, \"cage_ms\": %.3f, \"outside_sample\": %lld, \"sample_points\": %lld,\n",
                c.real ? "true" : "false", full ? "full" : "quick", threads, (long long)n, (long long)c.model_vertices,
                (long long)c.model_triangles, c.subsample, m, T, h, c.load_ms, c.cage_ms, (long long)outside,
                (long long)nref);
        fprintf(js, " \"bind\": {");
        bench_json_stats(js, "seconds", bind, 1);
        fprintf(js,
                ", \"mpairs_s\": {\"median\": %.2f, \"min\": %.2f, \"max\": %.2f}, \"reference_mpairs_s\": %.3f, "
                "\"speedup_vs_reference\": %.2f, \"max_weight_diff\": %.3g, \"gflops\": %.3f, ",
                pairs / bind.median / 1e6, pairs / bind.max / 1e6, pairs / bind.min / 1e6, ref_mps,
                pairs / bind.median / 1e6 / ref_mps, dw, bind_gflops);
        bench_json_fraction(js, "fraction_of_fma_peak", bind_gflops, fma_bind_limit);
        fprintf(js, ", ");
        bench_json_fraction(js, "fraction_of_fma_peak_paired", paired_fraction, 1);
        fprintf(js, ", \"fma_peak_gflops\": %.3f, ", fma_bind_limit);
        fprintf(js, "\"system_time_share\": %.3f, \"first_bind_mpairs_s\": %.2f, ", ft.system_share,
                pairs / first_bind_s / 1e6);
        bench_json_fraction(js, "fraction_of_fma_peak_user_time", ft.rest_gflops, fma_bind_limit);
        fprintf(js,
                ", \"steps_ms\": {\"mvc_pass\": %.4f, \"careful\": %.4f, \"rest\": %.4f}, \"careful_pairs\": %lld, ",
                1e3 * steps.kernel, 1e3 * steps.careful, 1e3 * steps.rest, (long long)steps.careful_pairs);
        bench_json_fraction(js, "mvc_pass_fraction_of_fma_peak", pass_gflops, fma_bind_limit);
        fprintf(js, ", ");
        fprintf(js,
                "\"autovec_mpairs_s\": %.2f, \"speedup_vs_autovec\": %.3f, \"autovec_points\": %lld, "
                "\"autovec_max_weight_diff\": %.3g, ",
                av.mpairs_s, pairs / bind.median / 1e6 / av.mpairs_s, (long long)av.points, av.max_diff);
        bench_json_str(js, "path", bind_path);
        fprintf(js, "},\n");
        fprintf(js, " \"solver\": {");
        bench_json_stats(js, "factor_ms", create, 1e3);
        fprintf(js, ", ");
        bench_json_stats(js, "refactor_ms", refactor, 1e3);
        fprintf(js, ", ");
        bench_json_stats(js, "solve_ms", solve, 1e3);
        fprintf(js, "},\n");
        json_interpolation(js, &ir, n, m, lim, c.deformed != NULL);
        fprintf(js, " \"batch\": {\"frames\": %d, ", FRAMES);
        bench_json_stats(js, "ms_per_frame", batch, 1e3 / FRAMES);
        fprintf(js, ", \"gflops\": %.3f, \"fma_limit_gflops\": %.2f, \"max_error\": %.3g, ", gflops, fma_limit,
                e_batch);
        bench_json_fraction(js, "fraction_of_fma_peak", gflops, fma_limit);
        fprintf(js, "},\n");
        fprintf(js, " \"end_to_end\": {");
        bench_json_stats(js, "frame_ms", e2e, 1e3);
        fprintf(js, ", \"fps\": %.3f, \"fps_min\": %.3f, \"fps_max\": %.3f, \"batched_fps\": %.3f},\n", 1 / e2e.median,
                1 / e2e.max, 1 / e2e.min, FRAMES / tb_e2e);
        fprintf(js,
                " \"limits\": {\"read_gbs\": %.3f, \"fma_gflops\": %.2f}, \"peak_mb\": %.1f, \"bench_defects\": %d, "
                "\"wrong_results\": %d}",
                lim.read_gbs, lim.fma_gflops, peak, bench_defects, wrong);
    }
    free(outb);
    free(out);
    free(out_ref);
    free(cages);
    free(solve_t);
    free(targets);
    free(handles);
    free(other);
    free(idx);
    free(sp);
    cd_solver_destroy(s);
    cd_binding_destroy(b);
    cd_binding_destroy(bref);
    cd_cage_destroy(cage);
    bench_free_case(&c);
}

int main(int argc, char **argv)
{
    int full = 0, list = 0;
    const char *case_name = NULL, *json_path = NULL, *limits_path = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "full")) full = 1;
        else if (!strcmp(argv[i], "quick")) full = 0;
        else if (!strcmp(argv[i], "--list")) list = 1;
        else if (!strcmp(argv[i], "--case") && i + 1 < argc) case_name = argv[++i];
        else if (!strcmp(argv[i], "--json") && i + 1 < argc) json_path = argv[++i];
        else if (!strcmp(argv[i], "--limits") && i + 1 < argc) limits_path = argv[++i];
        else if (argv[i][0] != '-' && !json_path) json_path = argv[i];
        else {
            fprintf(stderr, "usage: bench_core [quick|full] [JSON] | quick|full --case NAME --json JSON [--limits "
                            "FILE] | --list quick|full\n");
            return 2;
        }
    }
    if (list) {
        for (int i = 0; i < bench_case_count; i++)
            if (full || bench_cases[i].in_quick) printf("%s\n", bench_cases[i].name);
        return 0;
    }
    const bench_case_def *only = NULL;
    if (case_name && !(only = bench_find_case(case_name))) {
        fprintf(stderr, "bench_core: no case %s (--list)\n", case_name);
        return 2;
    }
    int threads = bench_threads();
    cd_context_options oo;
    cd_context_options_init(&oo);
    oo.backend = CD_BACKEND_OPENCL;
    oo.precision = CD_PRECISION_SINGLE;
    oo.log = note_bind_path;
    cd_context *ocl = NULL;
    char cerr[512] = "";
    if (cd_context_create(&oo, &ocl, cerr, sizeof cerr) != CD_OK) {
        fprintf(stderr, "bench: context: %s\n", cerr);
        return 4;
    }
    cd_context *ref = bench_context(CD_BACKEND_REFERENCE, CD_PRECISION_DOUBLE);
    char dev[512];
    bench_device(ocl, dev, sizeof dev);
    bench_limits_t lim = bench_read_limits(limits_path);
    if (!lim.ok) lim = bench_measure_limits_forked(threads, full); /* measured here, in a child process */
    printf("device: %s; %d threads; limits: read bandwidth %.1f GB/s, fp32 FMA peak %.0f GFLOP/s%s\n", dev, threads,
           lim.read_gbs, lim.fma_gflops, limits_path ? " (bench_limits, this run)" : " (measured now)");
    printf("data: %s\n\n", bench_data_dir() ? bench_data_dir() : "none (generated stand-ins)");
    FILE *js = json_path ? fopen(json_path, "w") : NULL;
    if (json_path && !js) {
        perror(json_path);
        return 4;
    }
    if (js && !only) fprintf(js, "{\"cases\": [\n");
    int first = 1;
    for (int i = 0; i < bench_case_count; i++) {
        const bench_case_def *d = &bench_cases[i];
        if (only ? d != only : !(full || d->in_quick)) continue;
        if (js && !first) fprintf(js, ",\n");
        first = 0;
        run_case(d, full, lim, js, ocl, ref, dev, threads);
        fflush(stdout);
    }
    if (js) {
        if (!only) fprintf(js, "\n], \"wrong_results\": %d}\n", bench_failures);
        else fprintf(js, "\n");
        fclose(js);
    }
    cd_context_destroy(ocl);
    cd_context_destroy(ref);
    printf("\n%s\n", bench_failures ? "SOME RESULTS WERE WRONG" : "all results checked against the reference");
    return bench_failures ? 1 : 0;
}
