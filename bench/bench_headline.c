/* The README's headline speed table, written from the last full benchmark run
 * (bench/run.sh full calls it after bench_report), so the README's figures are
 * never typed by hand.
 *
 * usage: bench_headline DIR README.md
 *   reads DIR/results.json (bench_report) and DIR/scale.json (bench_scale.sh)
 *   and replaces the lines between the README's markers
 *   "<!-- bench_headline: begin -->" and "<!-- bench_headline: end -->"
 *   (atomically: a temporary file renamed over it).  A figure the run lacks
 *   is left out of the table, never invented.  Exit status 2 on a missing
 *   marker or an unreadable file. */
#include "bench_common.h"
#include <cjson/cJSON.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define BEGIN_MARK "<!-- bench_headline: begin -->"
#define END_MARK "<!-- bench_headline: end -->"

static char *read_text(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    size_t cap = 1 << 16, len = 0;
    char *s = malloc(cap);
    for (size_t got; s && (got = fread(s + len, 1, cap - len - 1, f)) > 0;) {
        len += got;
        if (len + 1 < cap) continue;
        char *grown = realloc(s, cap *= 2);
        if (!grown) free(s);
        s = grown;
    }
    fclose(f);
    if (s) s[len] = 0;
    return s;
}

static const cJSON *find_case(const cJSON *cases, const char *name)
{
    const cJSON *c;
    cJSON_ArrayForEach(c, cases) if (!strcmp(bench_json_text(c, "case"), name)) return c;
    return NULL;
}

/* The table being written. */
typedef struct {
    char *text;
    size_t len, cap;
} buffer;

static void put(buffer *b, const char *fmt, ...)
{
    char line[2048];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    if (n < 0) return;
    if ((size_t)n >= sizeof line) n = (int)sizeof line - 1;
    if (b->len + (size_t)n + 1 > b->cap) {
        size_t cap = 2 * (b->cap + (size_t)n + 1);
        char *grown = realloc(b->text, cap);
        if (!grown) return;
        b->text = grown;
        b->cap = cap;
    }
    memcpy(b->text + b->len, line, (size_t)n + 1);
    b->len += (size_t)n;
}

static const char *percent(double fraction, char *buf, size_t n)
{
    if (isnan(fraction)) snprintf(buf, n, "n/a");
    else snprintf(buf, n, "%.0f%%", 100 * fraction);
    return buf;
}

/* Bind rows: pairs/s against gcc-vectorised C (and the scalar reference), and the share of the FMA peak. */
static void bind_rows(buffer *b, const cJSON *cases)
{
    static const char *names[] = {"dragon-44", "dragon-11264", "igea-11264"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        const cJSON *c = find_case(cases, names[i]);
        double mp = bench_json_num(c, "bind.mpairs_s.median"), ref = bench_json_num(c, "bind.reference_mpairs_s");
        double av = bench_json_num(c, "bind.autovec_mpairs_s");
        if (!c || isnan(mp)) continue;
        char p[32];
        percent(bench_json_num(c, "bind.fraction_of_fma_peak"), p, sizeof p);
        if (isnan(av)) /* results of a run before the peer was measured */
            put(b,
                "| bind, %s (%s points) | %.0f M pairs/s = %s of the FMA peak | scalar double reference: %.3g M "
                "pairs/s | %.0fx |\n",
                bench_json_text(c, "label"), bench_grouped(bench_json_num(c, "points")), mp, p, ref, mp / ref);
        else
            put(b,
                "| bind, %s (%s points) | %.0f M pairs/s = %s of the FMA peak | gcc-vectorised C: %.3g M pairs/s "
                "(scalar double reference: %.3g) | %.2fx (%.0fx) |\n",
                bench_json_text(c, "label"), bench_grouped(bench_json_num(c, "points")), mp, p, av, ref, mp / av,
                mp / ref);
    }
}

/* The bind through the command line, end to end (bench_cli_bind.sh). */
static void cli_row(buffer *b, const cJSON *c)
{
    const double rate = bench_json_num(c, "median.end_to_end_mpairs_s");
    if (isnan(rate)) return;
    put(b,
        "| `cagedeform bind`, %s (%s points), 11,264-triangle cage, end to end (minus the 44-triangle run) | %.0f M "
        "pairs/s (bind phase %.0f) | writing its %.1f GB file alone: %.2f s | |\n",
        bench_json_text(c, "model"), bench_grouped(bench_json_num(c, "points")), rate,
        bench_json_num(c, "median.bind_phase_mpairs_s"), bench_json_num(c, "file_bytes") / 1e9,
        bench_json_num(c, "median.raw_write_s"));
    const double load = bench_json_num(c, "median.apply_load_s");
    if (!isnan(load))
        put(b,
            "| `cagedeform apply` of that file: its load (checked, weights into fresh memory) | %.2f s (%.2f GB/s) | | "
            "|\n",
            load, bench_json_num(c, "median.apply_load_gb_s"));
}

/* One frame: time against the reference, and the share of the read bandwidth. */
static void frame_rows(buffer *b, const cJSON *cases)
{
    static const char *names[] = {"dragon-44", "dragon-11264"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        const cJSON *c = find_case(cases, names[i]);
        double ms = bench_json_num(c, "interpolate.ms.median"), ref = bench_json_num(c, "interpolate.reference_ms");
        if (!c || isnan(ms)) continue;
        char p[32], q[32], paired[64] = "";
        const double fp = bench_json_num(c, "interpolate.fraction_of_read_bandwidth_paired");
        if (!isnan(fp)) snprintf(paired, sizeof paired, " (against a probe just before: %s)", percent(fp, q, sizeof q));
        put(b,
            "| one frame, %s (%.0f MB of weights) | %.3g ms = %s of the read bandwidth%s | scalar double reference: "
            "%.3g ms | %.1fx |\n",
            bench_json_text(c, "label"), bench_json_num(c, "interpolate.weights_mb"), ms,
            percent(bench_json_num(c, "interpolate.fraction_of_read_bandwidth"), p, sizeof p), paired, ref, ref / ms);
    }
}

/* Batched frames and the cost of a call, against OpenBLAS sgemm on the same matrices (all threads). */
static void peer_rows(buffer *b, const cJSON *peers)
{
    const cJSON *all = cJSON_GetArrayItem(peers, cJSON_GetArraySize(peers) - 1), *c;
    cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(all, "cases"))
    {
        double ours = bench_json_num(c, "ours_gflops"), sgemm = bench_json_num(c, "sgemm_gflops");
        if (isnan(ours) || isnan(sgemm)) continue;
        put(b,
            "| %.0f frames batched, %s x %s weights (%s) | %.1f GFLOP/s | OpenBLAS `sgemm`: %.1f GFLOP/s | "
            "%.2fx |\n",
            bench_json_num(c, "frames"), bench_grouped(bench_json_num(c, "points")),
            bench_grouped(bench_json_num(c, "cage_vertices")), bench_json_text(c, "label"), ours, sgemm, ours / sgemm);
    }
    double us = bench_json_num(all, "per_call.evaluate_us");
    if (!isnan(us)) put(b, "| one `cd_evaluate` call, tiny binding (its fixed cost) | %.2g us | | |\n", us);
}

/* The paper's Table 1 at its sizes (bench_paper): cage and model deformation per frame. */
static void paper_rows(buffer *b, const cJSON *table1)
{
    const cJSON *r;
    cJSON_ArrayForEach(r, cJSON_GetObjectItemCaseSensitive(table1, "rows"))
    {
        const double solve = bench_json_num(r, "solve_ms.median"), frame = bench_json_num(r, "frame_ms.median");
        const double pc = bench_json_num(r, "paper.cage_s_per_frame"),
                     pm = bench_json_num(r, "paper.model_s_per_frame");
        if (isnan(solve) || isnan(frame)) continue;
        put(b,
            "| the paper's %s, its size (%s points), %s-triangle cage: cage + model deformation per frame | %.3g + "
            "%.3g ms | the paper, Pentium IV 3 GHz: %.3g + %.3g s | %.0fx |\n",
            bench_json_text(r, "model"), bench_grouped(bench_json_num(r, "points")),
            bench_grouped(bench_json_num(r, "cage_triangles")), solve, frame, pc, pm,
            (pc + pm) * 1e3 / (solve + frame));
    }
}

/* Beyond memory (bench_scale.sh full): the whole dragon in the 11,264-triangle cage. */
static void scale_rows(buffer *b, const cJSON *scale)
{
    const cJSON *r;
    cJSON_ArrayForEach(r, cJSON_GetObjectItemCaseSensitive(scale, "runs"))
    {
        const char *name = bench_json_text(r, "name");
        double s = bench_json_num(r, "seconds"), mb = bench_json_num(r, "peak_mb");
        if (isnan(mb) || strncmp(name, "dragon-", 7) || bench_json_num(r, "rc") != 0) continue;
        put(b,
            "| whole dragon (437,645 vertices), 11,264-triangle cage: %s | %.0f s, peak %.0f MB | its dense weights: "
            "9.9 GB | |\n",
            name + 7, s, mb);
    }
    double q = bench_json_num(scale, "handle_frames_over_raw_write_rate");
    if (q > 0)
        put(b,
            "| 240 frames of the dragon's handle-space binding to PC2 | %.2f of the rate of merely writing the "
            "bytes | | |\n",
            q);
}

static int write_readme(const char *path, const char *text, const buffer *table)
{
    const char *a = strstr(text, BEGIN_MARK), *z = a ? strstr(a, END_MARK) : NULL;
    if (!a || !z) {
        fprintf(stderr, "bench_headline: %s lacks the markers %s ... %s\n", path, BEGIN_MARK, END_MARK);
        return 2;
    }
    a = strchr(a, '\n');
    char tmp[2100];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "wb");
    if (!f) {
        perror(tmp);
        return 2;
    }
    size_t head = (size_t)(a + 1 - text);
    int bad = fwrite(text, 1, head, f) != head;
    bad |= fputs(table->text ? table->text : "", f) == EOF;
    bad |= fputs(z, f) == EOF;
    bad |= fclose(f) != 0;
    if (bad || rename(tmp, path) != 0) {
        perror(path);
        remove(tmp);
        return 2;
    }
    return 0;
}

/* The OpenCL implementation in a few words: "PoCL 3.1" out of PoCL's long platform string. */
static const char *platform_name(const char *platform, char *buf, size_t n)
{
    const char *p = strstr(platform, "PoCL ");
    if (p) snprintf(buf, n, "PoCL %.*s", (int)strcspn(p + 5, "+ ,"), p + 5);
    else snprintf(buf, n, "%.40s", platform);
    return buf;
}

/* Appends text wrapped at 120 columns (the README's width). */
static void put_wrapped(buffer *b, const char *text)
{
    size_t col = 0;
    while (*text) {
        size_t word = strcspn(text, " ");
        if (col && col + 1 + word > 120) {
            put(b, "\n");
            col = 0;
        } else if (col) {
            put(b, " ");
            col++;
        }
        put(b, "%.*s", (int)word, text);
        col += word;
        text += word;
        while (*text == ' ') text++;
    }
    put(b, "\n\n");
}

/* The paragraph above the table: when, where, and the limits the fractions refer to. */
static void intro(buffer *b, const cJSON *results)
{
    const cJSON *run = cJSON_GetObjectItemCaseSensitive(results, "run");
    const cJSON *limits = cJSON_GetObjectItemCaseSensitive(results, "limits");
    const cJSON *lmax = cJSON_GetArrayItem(limits, cJSON_GetArraySize(limits) - 1);
    const int full = !strcmp(bench_json_text(run, "mode"), "full");
    char text[2048], pl[64];
    snprintf(text, sizeof text,
             "From the last %s benchmark run (`make %s`, **%s, %s, %s cores, %s, %s**; load average at the start %s), "
             "written here by `bench/bench_headline`: medians of repeated runs, every peer in the same run on the same "
             "data, fractions of the limits measured in the same run (FMA peak %.0f GFLOP/s, read bandwidth %.1f "
             "GB/s). Full tables, limits and method: [docs/benchmarks.md](docs/benchmarks.md).",
             full ? "full" : "quick", full ? "bench-full" : "bench", bench_json_text(run, "date"),
             bench_json_text(lmax, "cpu"), bench_grouped(bench_json_num(lmax, "cores")), bench_json_text(lmax, "isa"),
             platform_name(bench_json_text(lmax, "opencl_platform"), pl, sizeof pl), bench_json_text(run, "load_start"),
             bench_json_num(lmax, "fma_gflops"), bench_json_num(lmax, "read_gbs"));
    put_wrapped(b, text);
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: bench_headline DIR README.md\n");
        return 2;
    }
    char path[2048];
    snprintf(path, sizeof path, "%s/results.json", argv[1]);
    cJSON *results = bench_json_read(path);
    snprintf(path, sizeof path, "%s/scale.json", argv[1]);
    cJSON *scale = bench_json_read(path);
    char *readme = read_text(argv[2]);
    if (!results || !readme) {
        fprintf(stderr, "bench_headline: cannot read %s/results.json or %s\n", argv[1], argv[2]);
        return 2;
    }
    const cJSON *cases = cJSON_GetObjectItemCaseSensitive(results, "cases");
    buffer table = {0};
    intro(&table, results);
    put(&table, "| task (model, cage) | cagedeform | peer | ratio |\n|---|---|---|---|\n");
    bind_rows(&table, cases);
    cli_row(&table, cJSON_GetObjectItemCaseSensitive(results, "cli_bind"));
    frame_rows(&table, cases);
    peer_rows(&table, cJSON_GetObjectItemCaseSensitive(results, "peers"));
    paper_rows(&table, cJSON_GetObjectItemCaseSensitive(results, "table1"));
    if (scale) scale_rows(&table, scale);
    int rc = write_readme(argv[2], readme, &table);
    if (!rc) printf("bench_headline: wrote the speed table of %s\n", argv[2]);
    free(table.text);
    free(readme);
    cJSON_Delete(results);
    cJSON_Delete(scale);
    return rc;
}
