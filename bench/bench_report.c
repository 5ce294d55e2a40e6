/* Collects the JSON files of one bench/run.sh run (the .json files in
 * DIR/raw) into DIR/results.json, writes the Markdown tables DIR/results.md
 * (also printed) and the gnuplot data (the .dat files in DIR).  Exit status 1 if any file reports a
 * wrong result, 0 otherwise (times never fail).
 * usage: bench_report DIR [PAGE INTRO]: with PAGE (bench/run.sh full passes docs/benchmarks.md) also writes
 * the benchmark page: INTRO (the method, bench/benchmarks_intro.md), then the tables of DIR/results.md and the
 * plots; the page is replaced whole (temporary file + rename), never edited by hand. */
#include "bench_common.h"
#include <cjson/cJSON.h>
#include <dirent.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A fraction of a limit as "NN%"; a bench defect when the figure was above
 * its limit (the producers write null then), "-" when absent. */
static const char *pct(const cJSON *o, const char *path)
{
    static char ring[16][48];
    static int at;
    char *out = ring[at++ % 16];
    o = bench_json_at(o, path);
    if (o && cJSON_IsNull(o)) snprintf(out, 48, "BENCH DEFECT: above its limit");
    else if (o && cJSON_IsNumber(o) && o->valuedouble > 1)
        snprintf(out, 48, "BENCH DEFECT: %.0f%% of its limit", 100 * o->valuedouble);
    else if (o && cJSON_IsNumber(o)) snprintf(out, 48, "%.0f%%", 100 * o->valuedouble);
    else snprintf(out, 48, "-");
    return out;
}

/* Figures above their limit anywhere in the tree (keys containing
 * "fraction": null, or a number above 1, which is replaced by null so no
 * fraction in results.json exceeds 1). */
static int count_defects(cJSON *o)
{
    int n = 0;
    cJSON *c;
    cJSON_ArrayForEach(c, o)
    {
        if (c->string && strstr(c->string, "fraction")) {
            if (cJSON_IsNull(c)) n++;
            else if (cJSON_IsNumber(c) && c->valuedouble > 1) {
                cJSON_ReplaceItemInObjectCaseSensitive(o, c->string, cJSON_CreateNull());
                return n + 1 + count_defects(o); /* the list changed: rescan */
            }
        }
        if (cJSON_IsObject(c) || cJSON_IsArray(c)) n += count_defects(c);
    }
    return n;
}

/* Integer with thousands separators. */

/* Number with about 3 significant digits. */
static const char *sig(double v)
{
    static char ring[16][32];
    static int at;
    char *out = ring[at++ % 16];
    double a = fabs(v);
    if (isnan(v)) snprintf(out, 32, "-");
    else if (a >= 1000) snprintf(out, 32, "%s", bench_grouped(v));
    else if (a >= 100) snprintf(out, 32, "%.0f", v);
    else if (a >= 10) snprintf(out, 32, "%.1f", v);
    else if (a >= 1) snprintf(out, 32, "%.2f", v);
    else if (a >= 0.01) snprintf(out, 32, "%.3f", v);
    else if (a == 0) snprintf(out, 32, "0");
    else snprintf(out, 32, "%.2g", v);
    return out;
}

typedef struct {
    char name[256];
} fname;

static int cmp_name(const void *a, const void *b) { return strcmp(((const fname *)a)->name, ((const fname *)b)->name); }

static FILE *md;

static void out(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfprintf(md, fmt, ap);
    va_end(ap);
    va_start(ap, fmt);
    vprintf(fmt, ap);
    va_end(ap);
}

static int by_threads(const void *a, const void *b)
{
    double x = bench_json_num(*(cJSON *const *)a, "threads"), y = bench_json_num(*(cJSON *const *)b, "threads");
    return (x > y) - (x < y);
}

static int append_file(FILE *to, const char *path)
{
    FILE *from = fopen(path, "rb");
    if (!from) {
        perror(path);
        return -1;
    }
    char buf[65536];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, from)) > 0) fwrite(buf, 1, n, to);
    int bad = ferror(from);
    fclose(from);
    return bad ? -1 : 0;
}

/* The benchmark page: the intro, the tables, the plots (copied next to the page by bench/run.sh). */
static int write_page(const char *dir, const char *page, const char *intro)
{
    char tmp[1400], results[1400];
    snprintf(tmp, sizeof tmp, "%s.tmp", page);
    snprintf(results, sizeof results, "%s/results.md", dir);
    FILE *f = fopen(tmp, "w");
    if (!f) {
        perror(tmp);
        return -1;
    }
    fprintf(f, "<!-- Written by bench/bench_report from the last full benchmark run (make bench-full): "
               "do not edit by hand. -->\n# Benchmarks\n\n");
    int bad = append_file(f, intro);
    fprintf(f, "\n");
    bad |= append_file(f, results);
    fprintf(f, "\n![throughput against size](bench/size.png)\n![time against work](bench/cost.png)\n"
               "![speed-up against threads](bench/cores.png)\n");
    bad |= ferror(f);
    bad |= fclose(f);
    if (bad || rename(tmp, page)) {
        perror(page);
        remove(tmp);
        return -1;
    }
    printf("page: %s\n", page);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: bench_report DIR\n");
        return 2;
    }
    const char *dir = argv[1];
    char path[1400];
    snprintf(path, sizeof path, "%s/raw", dir);
    DIR *d = opendir(path);
    if (!d) {
        perror(path);
        return 2;
    }
    fname *names = NULL;
    int count = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        size_t len = strlen(e->d_name);
        if (len < 6 || strcmp(e->d_name + len - 5, ".json")) continue;
        names = realloc(names, sizeof *names * (size_t)(count + 1));
        snprintf(names[count++].name, sizeof names->name, "%s", e->d_name);
    }
    closedir(d);
    qsort(names, (size_t)count, sizeof *names, cmp_name);

    cJSON *all = cJSON_CreateObject(), *limits = cJSON_CreateArray(), *cases = cJSON_CreateArray(),
          *threads = cJSON_CreateArray(), *peers = cJSON_CreateArray(), *run = NULL, *size = NULL, *limits_end = NULL,
          *table1 = NULL, *cli_bind = NULL;
    int wrong = 0, bad_files = 0;
    for (int i = 0; i < count; i++) {
        snprintf(path, sizeof path, "%s/raw/%s", dir, names[i].name);
        cJSON *j = bench_json_read(path);
        if (!j) {
            bad_files++;
            continue;
        }
        double w = bench_json_num(j, "wrong_results");
        if (!isnan(w)) wrong += (int)w;
        const char *n = names[i].name;
        if (!strncmp(n, "run", 3)) run = j;
        else if (!strcmp(n, "limits-end.json")) limits_end = j;
        else if (!strncmp(n, "limits-", 7)) cJSON_AddItemToArray(limits, j);
        else if (!strncmp(n, "case-", 5)) cJSON_AddItemToArray(cases, j);
        else if (!strncmp(n, "threads-", 8)) cJSON_AddItemToArray(threads, j);
        else if (!strncmp(n, "peers-", 6)) cJSON_AddItemToArray(peers, j);
        else if (!strcmp(n, "size.json")) size = j;
        else if (!strcmp(n, "paper.json")) table1 = j;
        else if (!strcmp(n, "cli-bind.json")) cli_bind = j;
        else cJSON_Delete(j);
    }
    free(names);
    /* sort per-thread arrays by thread count */
    cJSON *arrays[3] = {limits, threads, peers};
    for (int a = 0; a < 3; a++) {
        int n = cJSON_GetArraySize(arrays[a]);
        cJSON **v = malloc(sizeof *v * (size_t)(n ? n : 1));
        for (int i = n - 1; i >= 0; i--) v[i] = cJSON_DetachItemFromArray(arrays[a], i);
        qsort(v, (size_t)n, sizeof *v, by_threads);
        for (int i = 0; i < n; i++) cJSON_AddItemToArray(arrays[a], v[i]);
        free(v);
    }
    int nl = cJSON_GetArraySize(limits);
    cJSON *lmax = nl ? cJSON_GetArrayItem(limits, nl - 1) : NULL; /* all cores */
    if (run) cJSON_AddItemToObject(all, "run", run);
    cJSON_AddItemToObject(all, "limits", limits);
    if (limits_end) cJSON_AddItemToObject(all, "limits_end", limits_end);
    cJSON_AddItemToObject(all, "cases", cases);
    cJSON_AddItemToObject(all, "threads", threads);
    cJSON_AddItemToObject(all, "peers", peers);
    if (size) cJSON_AddItemToObject(all, "size", size);
    if (table1) cJSON_AddItemToObject(all, "table1", table1);
    if (cli_bind) cJSON_AddItemToObject(all, "cli_bind", cli_bind);
    cJSON *paper = cJSON_AddObjectToObject(all, "paper");
    cJSON_AddStringToObject(
        paper, "reference",
        "Yoo, D.-J., Shape Deformation of Triangular Net, 2007 (koreascience.kr JAKO200735822318554)");
    cJSON_AddStringToObject(paper, "hardware", "Pentium IV 3 GHz, 512 MB");
    cJSON_AddStringToObject(paper, "table1", "../shared/PAPER.md; rows at the paper's sizes: table1 (bench_paper)");
    cJSON_AddNumberToObject(paper, "manual_cage_dragon_s", 600);
    cJSON_AddNumberToObject(paper, "manual_cage_body_s", 1120);
    cJSON_AddNumberToObject(paper, "manual_cage_igea_s", 1730);
    const int defects = count_defects(all);
    cJSON_AddNumberToObject(all, "bench_defects", defects);
    cJSON_AddNumberToObject(all, "wrong_results", wrong);
    cJSON_AddNumberToObject(all, "unreadable_files", bad_files);
    snprintf(path, sizeof path, "%s/results.json", dir);
    FILE *f = fopen(path, "w");
    if (!f) {
        perror(path);
        return 2;
    }
    char *text = cJSON_Print(all);
    fputs(text, f);
    fputc('\n', f);
    fclose(f);
    free(text);

    snprintf(path, sizeof path, "%s/results.md", dir);
    md = fopen(path, "w");
    if (!md) {
        perror(path);
        return 2;
    }
    const char *mode = run ? bench_json_text(run, "mode") : "?";
    out("## Benchmark results (%s run, %s)\n\n", mode, run ? bench_json_text(run, "date") : "?");
    if (defects)
        out("**BENCH DEFECTS: %d figure%s above %s measured limit** (a limit probe or a FLOP/byte count is wrong: the "
            "fractions concerned are left out; see BENCH DEFECT in the logs).\n\n",
            defects, defects == 1 ? "" : "s", defects == 1 ? "its" : "their");
    if (lmax) {
        out("Machine: %s, %s cores, %.1f GB; %s.  \n", bench_json_text(lmax, "cpu"),
            bench_grouped(bench_json_num(lmax, "cores")), bench_json_num(lmax, "memory_gb"),
            bench_json_text(lmax, "os"));
        out("OpenCL: %s; device %s.  \n", bench_json_text(lmax, "opencl_platform"),
            bench_json_text(lmax, "opencl_device"));
        out("Limit probes: %s, all %s threads, best of several trials; a figure up to %.0f%% above its limit (the "
            "probes' own spread between runs) counts as at it, 100%%; more is a bench defect.  \n",
            bench_json_text(lmax, "isa"), 100 * BENCH_LIMIT_NOISE, bench_grouped(bench_json_num(lmax, "threads")));
        out("Built with %s (-O3 -march=native)%s%s; %s.\n\n", bench_json_text(lmax, "compiler"), run ? ", commit " : "",
            run ? bench_json_text(run, "commit") : "", run ? bench_json_text(run, "data") : "");
    }
    if (run)
        out("Load average (1, 5, 15 min) at the start %s, at the end %s: on a shared machine, compare the fractions of "
            "the limits "
            "measured around each kernel (the best of a measurement just before, one just after, in a child process, "
            "and the one at "
            "the start of the run) rather than the absolute figures.\n\n",
            bench_json_text(run, "load_start"), bench_json_text(run, "load_end"));
    out("Medians of repeated runs, (min-max) in brackets.  Limits measured in the same run, with the kernels' thread "
        "count: "
        "read bandwidth of a STREAM-like sum (the limit: the best of the buffers of 1 GB and more, beyond every "
        "cache), fp32 FMA peak of a "
        "register-resident loop.\n\n");

    /* limits */
    out("| threads | read GB/s by buffer size | read limit GB/s | FMA peak GFLOP/s |\n|---|---|---|---|\n");
    for (int i = 0; i < nl; i++) {
        cJSON *l = cJSON_GetArrayItem(limits, i), *c = cJSON_GetObjectItemCaseSensitive(l, "read_curve"), *p;
        char curve[512] = "";
        cJSON_ArrayForEach(p, c)
        {
            char one[64];
            snprintf(one, sizeof one, "%s%s MB: %s", curve[0] ? ", " : "",
                     bench_grouped(cJSON_GetArrayItem(p, 0)->valuedouble), sig(cJSON_GetArrayItem(p, 1)->valuedouble));
            strncat(curve, one, sizeof curve - strlen(curve) - 1);
        }
        out("| %s | %s | %s | %s |\n", bench_grouped(bench_json_num(l, "threads")), curve,
            sig(bench_json_num(l, "read_gbs")), sig(bench_json_num(l, "fma_gflops")));
    }
    if (limits_end)
        out("| %s (end of run) | | %s | %s |\n", bench_grouped(bench_json_num(limits_end, "threads")),
            sig(bench_json_num(limits_end, "read_gbs")), sig(bench_json_num(limits_end, "fma_gflops")));
    out("\n");

    /* cases */
    int nc = cJSON_GetArraySize(cases);
    if (nc) {
        cJSON *c0 = cJSON_GetArrayItem(cases, 0);
        out("### Cases (%s threads)\n\n", bench_grouped(bench_json_num(c0, "threads")));
        out("| case | points used / model vertices | cage triangles (vertices) | bind M pairs/s | bind, of the FMA "
            "peak (measured around it; against a probe just before each bind) | the bind's steps, ms: MVC pass (of the "
            "FMA peak) / careful path (its share of "
            "the pairs) / the rest | the binds' system time (page faults, mostly of the first one's fresh "
            "weights), share of their CPU time; the user time, of the FMA peak | the first bind (fresh weights) M "
            "pairs/s | gcc-vectorised C M pairs/s (ours / it) | scalar reference "
            "M pairs/s (speed-up) | factorisation ms | solve ms/frame | peak memory MB "
            "|\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        for (int i = 0; i < nc; i++) {
            cJSON *c = cJSON_GetArrayItem(cases, i);
            out("| %s%s | %s / %s | %s (%s) | %s (%s-%s) | %s; %s | %s (%s) / %s (%s%%) / %s | %s; %s | %s | %s (%sx) "
                "| %s "
                "(%sx) | %s "
                "| %s | %s |\n",
                bench_json_text(c, "case"), cJSON_IsTrue(cJSON_GetObjectItem(c, "real_data")) ? "" : " (generated)",
                bench_grouped(bench_json_num(c, "points")), bench_grouped(bench_json_num(c, "model_vertices")),
                bench_grouped(bench_json_num(c, "cage_triangles")), bench_grouped(bench_json_num(c, "cage_vertices")),
                sig(bench_json_num(c, "bind.mpairs_s.median")), sig(bench_json_num(c, "bind.mpairs_s.min")),
                sig(bench_json_num(c, "bind.mpairs_s.max")), pct(c, "bind.fraction_of_fma_peak"),
                pct(c, "bind.fraction_of_fma_peak_paired"), sig(bench_json_num(c, "bind.steps_ms.mvc_pass")),
                pct(c, "bind.mvc_pass_fraction_of_fma_peak"), sig(bench_json_num(c, "bind.steps_ms.careful")),
                sig(100.0 * bench_json_num(c, "bind.careful_pairs") /
                    (bench_json_num(c, "points") * bench_json_num(c, "cage_triangles"))),
                sig(bench_json_num(c, "bind.steps_ms.rest")), pct(c, "bind.system_time_share"),
                pct(c, "bind.fraction_of_fma_peak_user_time"), sig(bench_json_num(c, "bind.first_bind_mpairs_s")),
                sig(bench_json_num(c, "bind.autovec_mpairs_s")), sig(bench_json_num(c, "bind.speedup_vs_autovec")),
                sig(bench_json_num(c, "bind.reference_mpairs_s")), sig(bench_json_num(c, "bind.speedup_vs_reference")),
                sig(bench_json_num(c, "solver.factor_ms.median")), sig(bench_json_num(c, "solver.solve_ms.median")),
                bench_grouped(bench_json_num(c, "peak_mb")));
        }
        const char *bind_path = bench_json_text(cJSON_GetObjectItemCaseSensitive(c0, "bind"), "path");
        out("\nBind path: %s. Bind FLOP rate: %.0f FLOP per pair counted from kernels/mvc.cl (an FMA counts 2; the "
            "OpenCL kernel has 7 divisions and 3 square roots per pair, the host kernel one division a\ntriangle "
            "and one reciprocal square root an edge, refined by a Newton or second-order step), the same count for "
            "either path: the "
            "formula's work per\npair, not what runs. The host kernel computes each vertex's a = p - x once and each "
            "edge's angle once for the two\ntriangles that share it (1.5-1.9 edge records per triangle instead of 3), "
            "so it executes about 120-135 FLOP per pair.\n"
            "The gcc-vectorised C peer (bench/autovec_mvc.h): the same mean-vector formula in float as a user would "
            "write it for the\nvectoriser (triangles outer, points inner, the kernel's atan2 polynomial inline; "
            "-O3 -march=native -fno-math-errno), on the\nrun's threads, its weight buffer fresh for the first run and "
            "written again by the later ones, as ours (a context keeps\nthe weights of a destroyed binding for its "
            "next bind); no careful path and no normalisation, so it is wrong near the cage.\n",
            bind_path, 187.0 /* BENCH_BIND_FLOP_PER_PAIR, bench_common.h */);
        out("\nInterpolation GB/s count every byte a frame moves: the weights, the rest points read (3 doubles a "
            "point) "
            "and the output written (3 doubles a point); the read bandwidth is the best measured for a buffer of that "
            "size or larger.\nFrames beyond the caches also have a paired figure: in 7 groups, a read probe trial over "
            "a "
            "buffer of the frame's size (up to 1 GB) and just after it 3 frames; the median of the groups' ratios.\n"
            "Single frames are timed in the steady state of an animation, after up to 100 untimed frames (150 ms): "
            "a frame that\nfollows other work, the read probe included, runs up to 3x slower until the caches hold "
            "it again; the probe's\nfigure is likewise its best trial. The cases run with OPENBLAS_NUM_THREADS=1, "
            "as the command line runs CHOLMOD's BLAS.\n");
        out("\n| case | weights MB (MB moved a frame) | interpolation ms | G weights/s | GB/s moved (of the read "
            "bandwidth for that size, measured around it) | scalar reference ms "
            "(speed-up) | batched, %s frames: GFLOP/s (of the FMA peak measured around it) | end to end frames/s "
            "(batched) |\n|---|---|---|---|---|---|---|---|\n",
            bench_grouped(bench_json_num(c0, "batch.frames")));
        for (int i = 0; i < nc; i++) {
            cJSON *c = cJSON_GetArrayItem(cases, i);
            char paired[64] = "";
            if (bench_json_at(c, "interpolate.fraction_of_read_bandwidth_paired"))
                snprintf(paired, sizeof paired, "; %s paired", pct(c, "interpolate.fraction_of_read_bandwidth_paired"));
            out("| %s | %s (%s) | %s (%s-%s) | %s | %s (%s of %s%s) | %s (%sx) | %s (%s) | %s (%s) |\n",
                bench_json_text(c, "case"), bench_grouped(bench_json_num(c, "interpolate.weights_mb")),
                sig(bench_json_num(c, "interpolate.moved_mb")), sig(bench_json_num(c, "interpolate.ms.median")),
                sig(bench_json_num(c, "interpolate.ms.min")), sig(bench_json_num(c, "interpolate.ms.max")),
                sig(bench_json_num(c, "interpolate.gweights_s")), sig(bench_json_num(c, "interpolate.gbs.median")),
                pct(c, "interpolate.fraction_of_read_bandwidth"), sig(bench_json_num(c, "interpolate.read_limit_gbs")),
                paired, sig(bench_json_num(c, "interpolate.reference_ms")),
                sig(bench_json_num(c, "interpolate.speedup_vs_reference")), sig(bench_json_num(c, "batch.gflops")),
                pct(c, "batch.fraction_of_fma_peak"), sig(bench_json_num(c, "end_to_end.fps")),
                sig(bench_json_num(c, "end_to_end.batched_fps")));
        }
        out("\n");
        for (int i = 0; i < nc; i++) {
            cJSON *c = cJSON_GetArrayItem(cases, i);
            out("- %s: %s; cage %s%s%s.\n", bench_json_text(c, "case"), bench_json_text(c, "model"),
                bench_json_text(c, "cage"), bench_json_text(c, "note")[0] ? "; " : "", bench_json_text(c, "note"));
        }
        out("\n");
    }

    /* peers */
    int np = cJSON_GetArraySize(peers);
    cJSON *pmax = np ? cJSON_GetArrayItem(peers, np - 1) : NULL;
    if (pmax) {
        out("### Batched interpolation against OpenBLAS sgemm (same matrices, %s threads)\n\n%s.  C = W D with W the "
            "weights "
            "(points x cage vertices, row-major float) and D the displacements of %s frames; ours (cd_evaluate_batch, "
            "the whole "
            "API call) also adds the rest points.  1 frame: cd_evaluate_f against sgemm with 3 columns.\n\n",
            bench_grouped(bench_json_num(pmax, "threads")), bench_json_text(pmax, "blas"),
            bench_grouped(bench_json_num(pmax, "frames")));
        cJSON *pc0 = cJSON_GetArrayItem(cJSON_GetObjectItemCaseSensitive(pmax, "cases"), 0);
        if (pc0) out("Our batched path: %s.\n\n", bench_json_text(pc0, "batch_path"));
        out("| matrices | ours GFLOP/s (of the FMA peak measured around them) | sgemm GFLOP/s | ours / sgemm speed | 1 "
            "frame: ours ms | sgemm ms | ours / sgemm speed |\n"
            "|---|---|---|---|---|---|---|\n");
        cJSON *pc, *list = cJSON_GetObjectItemCaseSensitive(pmax, "cases");
        cJSON_ArrayForEach(pc, list)
        {
            double r = bench_json_num(pc, "speed_vs_sgemm");
            out("| %s: %s x %s | %s (%s of peak) | %s (%s) | %.2f (%s) | %s | %s | %.2f |\n",
                bench_json_text(pc, "case"), bench_grouped(bench_json_num(pc, "points")),
                bench_grouped(bench_json_num(pc, "cage_vertices")), sig(bench_json_num(pc, "ours_gflops")),
                pct(pc, "ours_fraction_of_fma_peak"), sig(bench_json_num(pc, "sgemm_gflops")),
                pct(pc, "sgemm_fraction_of_fma_peak"), r,
                r >= 1         ? "ahead"
                : r >= 1 / 1.2 ? "within 20%"
                               : "behind by more than 20%",
                sig(bench_json_num(pc, "single_ours_ms.median")), sig(bench_json_num(pc, "single_sgemm_ms.median")),
                bench_json_num(pc, "single_speed_vs_sgemm"));
        }
        out("\nPer call (%s threads): one cd_evaluate on a 4-point binding (44-triangle cage) %s us, cd_evaluate_f %s "
            "us; on "
            "4,096 points (98k weights: threads on a CPU device, a kernel launch on others) %s us; a second "
            "context's first call %s ms (programs are built once per process).\n\n",
            bench_grouped(bench_json_num(pmax, "threads")), sig(bench_json_num(pmax, "per_call.evaluate_us")),
            sig(bench_json_num(pmax, "per_call.evaluate_f_us")), sig(bench_json_num(pmax, "per_call.device_path_us")),
            sig(bench_json_num(pmax, "per_call.new_context_ms")));
    }

    /* the command line's bind */
    if (cli_bind && !isnan(bench_json_num(cli_bind, "median.end_to_end_mpairs_s"))) {
        out("### The bind through the command line\n\n`cagedeform bind` of %s (%s points) into `%s`, in the "
            "11,264-triangle "
            "prism minus the same run in the 44-triangle prism (the fixed costs cancel), alternately, %d rounds after "
            "one not counted (`bench/bench_cli_bind.sh`): **%s M pairs/s end to end** (the median; the rounds: ",
            bench_json_text(cli_bind, "model"), bench_grouped(bench_json_num(cli_bind, "points")),
            bench_json_text(cli_bind, "directory"), (int)bench_json_num(cli_bind, "rounds"),
            sig(bench_json_num(cli_bind, "median.end_to_end_mpairs_s")));
        const cJSON *x;
        int k = 0;
        cJSON_ArrayForEach(x, cJSON_GetObjectItemCaseSensitive(cli_bind, "end_to_end_mpairs_s"))
            out("%s%s", k++ ? ", " : "", sig(x->valuedouble));
        out("; target 400); the bind phase alone %s M pairs/s.  Writing the %s GB bind file is part of it: the same "
            "bytes "
            "written alone into the same directory took %s s (%s GB/s).",
            sig(bench_json_num(cli_bind, "median.bind_phase_mpairs_s")),
            sig(bench_json_num(cli_bind, "file_bytes") / 1e9), sig(bench_json_num(cli_bind, "median.raw_write_s")),
            sig(bench_json_num(cli_bind, "median.raw_write_gb_s")));
        if (!isnan(bench_json_num(cli_bind, "median.apply_load_s")))
            out("  `cagedeform apply` loads the file (checked, its weights into fresh memory) in %s s (%s GB/s; the "
                "median of three loads of one more bind's file, after the rounds).",
                sig(bench_json_num(cli_bind, "median.apply_load_s")),
                sig(bench_json_num(cli_bind, "median.apply_load_gb_s")));
        out("\n\n");
    }

    /* the paper */
    cJSON *cdragon = NULL, *cigea = NULL, *cbody = NULL, *c;
    cJSON_ArrayForEach(c, cases)
    {
        const char *n = bench_json_text(c, "case");
        if (!strcmp(n, "dragon-44")) cdragon = c;
        if (!strcmp(n, "igea-44")) cigea = c;
        if (!strcmp(n, "smpl-248")) cbody = c;
    }
    out("### Against the paper\n\nYoo, \"Shape Deformation of Triangular Net\" (2007), Table 1, on a Pentium IV 3 GHz "
        "with 512 MB.  Each row runs at the paper's size (`bench/bench_paper.c`): the public model's vertices, thinned "
        "or topped up with points on its triangles, to the paper's vertex count (F / 2 + 2 for F triangles), in a "
        "generated prism of the paper's cage triangle count fitted around it; cage deformation is a CHOLMOD solve "
        "(factored once, 12 handles), model deformation one `cd_evaluate` with the weights held.  The last column "
        "computes the weights again for the frame (bind + frame; the bind into the memory of the binding before it, as "
        "for every frame; the first bind into fresh memory is in the JSON, first_bind_s), as 512 MB forced for the "
        "paper's Igea (4.8 GB of weights).\n\n");
    out("| model (paper's triangles: points here) | cage | cage deformation per frame: paper / this run | model "
        "deformation per frame: paper / this run | both, ratio | weights computed again: bind + frame |\n"
        "|---|---|---|---|---|---|\n");
    cJSON *row;
    cJSON_ArrayForEach(row, cJSON_GetObjectItemCaseSensitive(table1, "rows"))
    {
        const double solve = bench_json_num(row, "solve_ms.median"), frame = bench_json_num(row, "frame_ms.median");
        const double pc = bench_json_num(row, "paper.cage_s_per_frame"),
                     pm = bench_json_num(row, "paper.model_s_per_frame");
        const double again = bench_json_num(row, "bind_s.median") + frame / 1e3;
        out("| %s (%s: %s; %s) | %s triangles | %s s / %s ms | %s s / %s ms (%s MB of weights) | %.0fx | %s s "
            "(%.1fx) |\n",
            bench_json_text(row, "model"), bench_grouped(bench_json_num(row, "paper_triangles")),
            bench_grouped(bench_json_num(row, "points")), bench_json_text(row, "points_from"),
            bench_grouped(bench_json_num(row, "cage_triangles")), sig(pc), sig(solve), sig(pm), sig(frame),
            sig(bench_json_num(row, "weights_mb")), (pc + pm) * 1e3 / (solve + frame), sig(again), pm / again);
    }
    if (!table1) out("| (bench_paper did not run) | | | | | |\n");
    out("\nCage design: by hand in the paper, dragon 600 s, body 1,120 s, Igea 1,730 s; here a generated enclosing "
        "prism in %s ms (dragon), %s ms (Igea); body: a published cage read in %s ms (not designed cages: not "
        "comparable in quality; `cagedeform autocage` makes tight ones, docs/autocage.md).\n\n",
        cdragon ? sig(bench_json_num(cdragon, "cage_ms")) : "-", cigea ? sig(bench_json_num(cigea, "cage_ms")) : "-",
        cbody ? sig(bench_json_num(cbody, "cage_ms")) : "-");

    /* threads */
    int nt = cJSON_GetArraySize(threads);
    snprintf(path, sizeof path, "%s/threads.dat", dir);
    FILE *dat = fopen(path, "w");
    if (nt) {
        cJSON *t1 = cJSON_GetArrayItem(threads, 0);
        out("### Scaling with cores (one process per thread count, POCL_MAX_PTHREAD_COUNT)\n\n");
        out("Fractions are of the limits measured around each kernel, with the same thread count.\n\n");
        out("| threads | read limit GB/s | FMA peak GFLOP/s | bind M pairs/s (%s triangles; of FMA peak) | "
            "interpolation GB/s moved (%s MB of weights; of the "
            "read bandwidth) | batched GFLOP/s (of FMA peak) | sgemm GFLOP/s |\n|---|---|---|---|---|---|---|\n",
            bench_grouped(bench_json_num(t1, "bind.cage_triangles")),
            bench_grouped(bench_json_num(t1, "interpolate.weights_mb")));
        if (dat)
            fprintf(dat, "# threads read_gbs fma_gflops bind_mpairs interp_gbs batch_gflops sgemm_gflops (then each / "
                         "its 1-thread value)\n");
        double base[6] = {0};
        for (int i = 0; i < nt; i++) {
            cJSON *t = cJSON_GetArrayItem(threads, i), *l = NULL, *p = NULL, *x;
            cJSON_ArrayForEach(x, limits) if (bench_json_num(x, "threads") == bench_json_num(t, "threads")) l = x;
            cJSON_ArrayForEach(x, peers) if (bench_json_num(x, "threads") == bench_json_num(t, "threads")) p = x;
            double sg = p ? bench_json_num(cJSON_GetArrayItem(cJSON_GetObjectItem(p, "cases"), 0), "sgemm_gflops")
                          : NAN;
            double v[6] = {l ? bench_json_num(l, "read_gbs") : NAN, l ? bench_json_num(l, "fma_gflops") : NAN,
                           bench_json_num(t, "bind.mpairs_s"),      bench_json_num(t, "interpolate.gbs"),
                           bench_json_num(t, "batch.gflops"),       sg};
            if (i == 0) memcpy(base, v, sizeof v);
            out("| %s | %s | %s | %s (%s) | %s (%s) | %s (%s) | %s |\n", bench_grouped(bench_json_num(t, "threads")),
                sig(v[0]), sig(v[1]), sig(v[2]), pct(t, "bind_fraction_of_fma_peak"), sig(v[3]),
                pct(t, "fraction_of_read_bandwidth"), sig(v[4]), pct(t, "fraction_of_fma_peak"), sig(v[5]));
            if (dat) {
                fprintf(dat, "%g", bench_json_num(t, "threads"));
                for (int k = 0; k < 6; k++) fprintf(dat, " %g", v[k]);
                for (int k = 0; k < 6; k++) fprintf(dat, " %g", v[k] / base[k]);
                fprintf(dat, "\n");
            }
        }
        out("\n");
    }
    if (dat) fclose(dat);

    /* size */
    if (size) {
        const char *sweeps[2] = {"vertex_sweep", "cage_sweep"};
        const char *files[2] = {"size_points.dat", "size_cages.dat"};
        out("### Scaling with size (%s threads, generated points in the prism cage)\n\n",
            bench_grouped(bench_json_num(size, "threads")));
        for (int s = 0; s < 2; s++) {
            cJSON *arr = cJSON_GetObjectItemCaseSensitive(size, sweeps[s]), *p;
            snprintf(path, sizeof path, "%s/%s", dir, files[s]);
            dat = fopen(path, "w");
            if (dat)
                fprintf(dat, "# points cage_triangles cage_vertices bind_s interp_s mpairs_s gweights_s pairs weights "
                             "fraction_of_read_bw\n");
            out("| points | cage triangles (vertices) | bind s | M pairs/s | ns per pair | interpolation ms | G "
                "weights/s | ns per weight | "
                "GB/s moved (of the read bandwidth for that size) |\n|---|---|---|---|---|---|---|---|---|\n");
            cJSON_ArrayForEach(p, arr)
            {
                out("| %s | %s (%s) | %s | %s | %s | %s | %s | %s | %s (%s of %s) |\n",
                    bench_grouped(bench_json_num(p, "points")), bench_grouped(bench_json_num(p, "cage_triangles")),
                    bench_grouped(bench_json_num(p, "cage_vertices")), sig(bench_json_num(p, "bind_s.median")),
                    sig(bench_json_num(p, "mpairs_s")), sig(bench_json_num(p, "ns_per_pair")),
                    sig(bench_json_num(p, "interp_ms.median")), sig(bench_json_num(p, "gweights_s")),
                    sig(bench_json_num(p, "ns_per_weight")), sig(bench_json_num(p, "gbs")),
                    pct(p, "fraction_of_read_bandwidth"), sig(bench_json_num(p, "read_now_gbs")));
                if (dat)
                    fprintf(dat, "%g %g %g %g %g %g %g %g %g %g\n", bench_json_num(p, "points"),
                            bench_json_num(p, "cage_triangles"), bench_json_num(p, "cage_vertices"),
                            bench_json_num(p, "bind_s.median"), bench_json_num(p, "interp_ms.median") / 1e3,
                            bench_json_num(p, "mpairs_s"), bench_json_num(p, "gweights_s"),
                            bench_json_num(p, "points") * bench_json_num(p, "cage_triangles"),
                            bench_json_num(p, "points") * bench_json_num(p, "cage_vertices"),
                            bench_json_num(p, "fraction_of_read_bandwidth"));
            }
            if (dat) fclose(dat);
            out("\n");
        }
        out("Growth (log-log slopes over all but the smallest size; 1 = linear): bind ~ points^%.2f x triangles^%.2f, "
            "interpolation ~ "
            "points^%.2f x cage vertices^%.2f.\n\n",
            bench_json_num(size, "growth.bind_vs_points"), bench_json_num(size, "growth.bind_vs_triangles"),
            bench_json_num(size, "growth.interp_vs_points"), bench_json_num(size, "growth.interp_vs_cage_vertices"));
        out("Over the model sizes, time = fixed cost per call (what the smallest size leaves after the unit cost) + "
            "cost per unit of work (from the largest size): bind %s ms + %s ns per pair; "
            "interpolation %s ms + %s ns per weight.\n\n",
            sig(bench_json_num(size, "growth.bind_fixed_ms")), sig(bench_json_num(size, "growth.bind_ns_per_pair")),
            sig(bench_json_num(size, "growth.interp_fixed_ms")),
            sig(bench_json_num(size, "growth.interp_ns_per_weight")));
    }
    if (wrong || bad_files)
        out("**%d wrong result(s), %d unreadable result file(s): see the log.**\n", wrong, bad_files);
    else out("Every case checked its output against the double reference on a sample: no wrong result.\n");
    fclose(md);
    cJSON_Delete(all);
    if (argc > 3 && write_page(dir, argv[2], argv[3])) return 2;
    return wrong || bad_files ? 1 : 0;
}
