/* Scale benchmarks' helper (bench/bench_scale.sh): makes the inputs and
 * measures child processes.
 *
 *   bench_scale setup DIR MODEL.obj   DIR/cage.obj (the 44-triangle 11-sided
 *       prism subdivided 4 times: 11,264 triangles, fitted around the model
 *       as bench_common.h does), DIR/cage44.obj (the prism itself, fitted the
 *       same way), DIR/deformed.obj (a bent and twisted copy),
 *       DIR/handles.txt (12 handles: 6 on each end cap; targets of the
 *       bent pose), DIR/scene.json and DIR/scene_arap.json (240 frames to a
 *       PC2 cache, the far end bending over the shot)
 *   bench_scale tube N OUT.obj        a generated closed-ish tube of about N vertices
 *   bench_scale run NAME OUT.jsonl -- COMMAND...
 *       runs COMMAND, appends {"name", "rc", "seconds", "peak_mb"} (the
 *       child's getrusage ru_maxrss) to OUT.jsonl
 *   bench_scale summary MODE IN.jsonl OUT.json OUT.md   the runs with their
 *       targets (peak memory; streamed / dense time; handle-space frames
 *       against the raw write rate)
 *   bench_scale write-rate BYTES FRAMES PATH OUT.jsonl
 *       writes BYTES in FRAMES pwrite calls to PATH and fsyncs (what a PC2
 *       writer does), appends {"name": "raw-write", "seconds", "bytes_per_s"} */
#include "bench/bench_common.h"
#include <fcntl.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/wait.h>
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

static int die(const char *what)
{
    fprintf(stderr, "bench_scale: %s\n", what);
    return 2;
}

/* Bounding box of the OBJ's vertices (v lines only). */
static int obj_bbox(const char *path, double lo[3], double hi[3])
{
    FILE *f = fopen(path, "r");
    if (!f) return 0;
    char line[512];
    long n = 0;
    for (int j = 0; j < 3; j++) {
        lo[j] = HUGE_VAL;
        hi[j] = -HUGE_VAL;
    }
    while (fgets(line, sizeof line, f)) {
        double p[3];
        if (line[0] != 'v' || line[1] != ' ' || sscanf(line + 2, "%lf %lf %lf", &p[0], &p[1], &p[2]) != 3) continue;
        for (int j = 0; j < 3; j++) {
            lo[j] = fmin(lo[j], p[j]);
            hi[j] = fmax(hi[j], p[j]);
        }
        n++;
    }
    fclose(f);
    return n > 0;
}

static int write_obj(const char *path, const double *v, int32_t nv, const int32_t *t, int32_t nt)
{
    FILE *f = fopen(path, "w");
    if (!f) return 0;
    for (int32_t i = 0; i < nv; i++) fprintf(f, "v %.9g %.9g %.9g\n", v[3 * i], v[3 * i + 1], v[3 * i + 2]);
    for (int32_t i = 0; i < nt; i++) fprintf(f, "f %d %d %d\n", t[3 * i] + 1, t[3 * i + 1] + 1, t[3 * i + 2] + 1);
    return fclose(f) == 0;
}

/* Bend about the axis a: angle grows along the axis, the far end turns by `degrees`; a twist on top. */
static void bend(const double *in, double *out, int32_t nv, int a, double lo, double hi, double degrees)
{
    int b = (a + 1) % 3, d = (a + 2) % 3;
    for (int32_t i = 0; i < nv; i++) {
        double u = (in[3 * i + a] - lo) / (hi - lo);
        double th = degrees * M_PI / 180 * u * u, tw = 0.5 * th;
        double x = in[3 * i + a] - lo, y = in[3 * i + b], z = in[3 * i + d];
        double yt = y * cos(tw) - z * sin(tw), zt = y * sin(tw) + z * cos(tw);
        out[3 * i + a] = lo + x * cos(th) - yt * sin(th) * 0.3;
        out[3 * i + b] = yt + x * sin(th) * 0.3;
        out[3 * i + d] = zt;
    }
}

/* 6 cage vertices on each end cap (extreme along the axis), spread around it. */
static void pick_handles(const test_mesh *cage, int a, int32_t handles[12])
{
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    for (int32_t i = 0; i < cage->nv; i++) {
        lo = fmin(lo, cage->v[3 * i + a]);
        hi = fmax(hi, cage->v[3 * i + a]);
    }
    for (int end = 0; end < 2; end++) {
        int32_t list[4096], n = 0;
        for (int32_t i = 0; i < cage->nv && n < 4096; i++)
            if (fabs(cage->v[3 * i + a] - (end ? hi : lo)) < 1e-9 * (hi - lo)) list[n++] = i;
        for (int k = 0; k < 6; k++) handles[6 * end + k] = list[(int64_t)k * n / 6];
    }
}

static int write_scene(const char *path, const int32_t handles[12], const char *solver, double reach)
{
    FILE *f = fopen(path, "w");
    if (!f) return 0;
    fprintf(f, "{\"fps\": 24, \"start\": 1, \"frames\": 240, \"cage\": \"cage.obj\", %s\n", solver);
    fprintf(f, " \"models\": [{\"name\": \"model\", \"path\": \"model.obj\"}],\n \"groups\": [\n");
    fprintf(f, "   {\"name\": \"fixed\", \"vertices\": [%d, %d, %d, %d, %d, %d]},\n", handles[0], handles[1],
            handles[2], handles[3], handles[4], handles[5]);
    fprintf(f,
            "   {\"name\": \"far\", \"vertices\": [%d, %d, %d, %d, %d, %d], \"interpolation\": \"smooth\", "
            "\"keys\": [\n",
            handles[6], handles[7], handles[8], handles[9], handles[10], handles[11]);
    fprintf(f, "     {\"frame\": 1, \"translate\": [0, 0, 0]},\n");
    fprintf(f,
            "     {\"frame\": 120, \"translate\": [0, %.6g, 0], "
            "\"rotate\": {\"axis\": [1, 0, 0], \"angle\": 30}},\n",
            0.2 * reach);
    fprintf(f, "     {\"frame\": 240, \"translate\": [0, %.6g, %.6g], \"scale\": 0.9}]}],\n", -0.1 * reach,
            0.15 * reach);
    fprintf(f, " \"outputs\": {\"pc2\": \"out/{model}.pc2\"}}\n");
    return fclose(f) == 0;
}

static int setup(const char *dir, const char *model)
{
    double lo[3], hi[3];
    if (!obj_bbox(model, lo, hi)) return die("cannot read the model's vertices");
    test_mesh base = geom_prism_cage(11, 1.0, 1.0);
    test_mesh cage = geom_subdivide(base, 4);
    const int a = bench_fit_prism(&cage, 11, lo, hi); /* as the bench cases fit it */
    (void)bench_fit_prism(&base, 11, lo, hi);
    char path[4096];
    snprintf(path, sizeof path, "%s/cage.obj", dir);
    if (!write_obj(path, cage.v, cage.nv, cage.t, cage.nt)) return die("cannot write cage.obj");
    snprintf(path, sizeof path, "%s/cage44.obj", dir);
    if (!write_obj(path, base.v, base.nv, base.t, base.nt)) return die("cannot write cage44.obj");
    geom_free(&base);
    double clo = HUGE_VAL, chi = -HUGE_VAL;
    for (int32_t i = 0; i < cage.nv; i++) {
        clo = fmin(clo, cage.v[3 * i + a]);
        chi = fmax(chi, cage.v[3 * i + a]);
    }
    double *bent = malloc(sizeof(double) * 3 * (size_t)cage.nv);
    if (!bent) return die("out of memory");
    bend(cage.v, bent, cage.nv, a, clo, chi, 40);
    snprintf(path, sizeof path, "%s/deformed.obj", dir);
    if (!write_obj(path, bent, cage.nv, cage.t, cage.nt)) return die("cannot write deformed.obj");
    int32_t handles[12];
    pick_handles(&cage, a, handles);
    snprintf(path, sizeof path, "%s/handles.txt", dir);
    FILE *f = fopen(path, "w");
    if (!f) return die("cannot write handles.txt");
    for (int k = 0; k < 12; k++)
        fprintf(f, "%d %.9g %.9g %.9g\n", handles[k], bent[3 * handles[k]], bent[3 * handles[k] + 1],
                bent[3 * handles[k] + 2]);
    fclose(f);
    snprintf(path, sizeof path, "%s/scene.json", dir);
    if (!write_scene(path, handles, "", chi - clo)) return die("cannot write scene.json");
    snprintf(path, sizeof path, "%s/scene_arap.json", dir);
    if (!write_scene(path, handles, "\"solver\": {\"method\": \"arap\", \"iterations\": 4},", chi - clo))
        return die("cannot write scene_arap.json");
    printf("cage: %d vertices, %d triangles; handles %d..%d\n", cage.nv, cage.nt, handles[0], handles[11]);
    free(bent);
    geom_free(&cage);
    return 0;
}

/* A wavy tube of rings x segments vertices (quads split in two). */
static int tube(long n, const char *path)
{
    long seg = (long)sqrt((double)n / 4), rings = n / seg;
    FILE *f = fopen(path, "w");
    if (!f) return die("cannot write the tube");
    for (long i = 0; i < rings; i++) {
        double x = -1 + 2.0 * (double)i / (double)(rings - 1);
        for (long j = 0; j < seg; j++) {
            double t = 2 * M_PI * (double)j / (double)seg, r = 0.3 * (1 + 0.2 * sin(3 * t) * sin(7 * x));
            fprintf(f, "v %.7f %.7f %.7f\n", 2 * x, r * cos(t), r * sin(t));
        }
    }
    for (long i = 0; i + 1 < rings; i++)
        for (long j = 0; j < seg; j++) {
            long a = i * seg + j + 1, b = i * seg + (j + 1) % seg + 1;
            fprintf(f, "f %ld %ld %ld\nf %ld %ld %ld\n", a, b, b + seg, a, b + seg, a + seg);
        }
    if (fclose(f) != 0) return die("cannot write the tube");
    printf("tube: %ld vertices\n", rings * seg);
    return 0;
}

static int run(const char *name, const char *out, char **cmd)
{
    double t0 = now();
    pid_t pid = fork();
    if (pid < 0) return die("fork failed");
    if (pid == 0) {
        execvp(cmd[0], cmd);
        _exit(127);
    }
    int status = 0;
    struct rusage u; /* this process has one child: the children's peak is its peak */
    if (waitpid(pid, &status, 0) < 0 || getrusage(RUSAGE_CHILDREN, &u) != 0) return die("wait failed");
    double secs = now() - t0;
    int rc = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    FILE *f = fopen(out, "a");
    if (!f) return die("cannot append to the results");
    fprintf(f, "{\"name\": \"%s\", \"rc\": %d, \"seconds\": %.3f, \"peak_mb\": %.1f}\n", name, rc, secs,
            (double)u.ru_maxrss / 1024.0);
    fclose(f);
    printf("%-28s rc %d  %8.2f s  peak %7.1f MB\n", name, rc, secs, (double)u.ru_maxrss / 1024.0);
    return rc == 0 ? 0 : 1;
}

static int write_rate(double bytes, int frames, const char *path, const char *out)
{
    size_t chunk = (size_t)(bytes / frames);
    char *buf = malloc(chunk ? chunk : 1);
    if (!buf) return die("out of memory");
    for (size_t i = 0; i < chunk; i++) buf[i] = (char)(i * 131);
    double t0 = now();
    int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd < 0) return die("cannot create the raw-write file");
    for (int k = 0; k < frames; k++) {
        size_t done = 0;
        while (done < chunk) {
            ssize_t w = pwrite(fd, buf + done, chunk - done, (off_t)k * (off_t)chunk + (off_t)done);
            if (w <= 0) return die("raw write failed");
            done += (size_t)w;
        }
    }
    if (fsync(fd) != 0 || close(fd) != 0) return die("raw write: fsync failed");
    double secs = now() - t0;
    unlink(path);
    free(buf);
    FILE *f = fopen(out, "a");
    if (!f) return die("cannot append to the results");
    fprintf(f, "{\"name\": \"raw-write\", \"rc\": 0, \"seconds\": %.3f, \"bytes\": %.0f, \"bytes_per_s\": %.0f}\n",
            secs, (double)chunk * frames, (double)chunk * frames / secs);
    fclose(f);
    printf("%-28s %8.2f s  %.0f MB/s\n", "raw-write", secs, (double)chunk * frames / secs / 1e6);
    return 0;
}

typedef struct result {
    char name[64];
    char line[512];
    double seconds, peak_mb, bytes, bytes_per_s;
    int rc;
} result;

static double field(const char *line, const char *key)
{
    char pat[80];
    snprintf(pat, sizeof pat, "\"%s\": ", key);
    const char *p = strstr(line, pat);
    return p ? atof(p + strlen(pat)) : -1;
}

static const result *find(const result *r, int n, const char *name)
{
    for (int i = 0; i < n; i++)
        if (!strcmp(r[i].name, name)) return &r[i];
    return NULL;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Median over the runs called name of seconds (which 0) or bytes per second (which 1); -1 if none. */
static double median_of(const result *r, int n, const char *name, int which)
{
    double v[64];
    int k = 0;
    for (int i = 0; i < n; i++)
        if (!strcmp(r[i].name, name)) v[k++] = which ? r[i].bytes_per_s : r[i].seconds;
    if (!k) return -1;
    qsort(v, (size_t)k, sizeof *v, cmp_double);
    return k % 2 ? v[k / 2] : 0.5 * (v[k / 2 - 1] + v[k / 2]);
}

static double ratio(const result *r, int n, const char *a, const char *b)
{
    const result *x = find(r, n, a), *y = find(r, n, b);
    return x && y && y->seconds > 0 ? x->seconds / y->seconds : -1;
}

/* Peak-memory targets of the issue (MB). */
static double target_mb(const char *name)
{
    if (!strncmp(name, "dragon-", 7)) return 1536;
    if (!strncmp(name, "tube-1M", 7)) return 2048;
    return 0;
}

static void write_md(FILE *md, const result *r, int n, double handles_over_raw)
{
    fprintf(md, "| run | time | peak memory | target |\n|---|---|---|---|\n");
    for (int i = 0; i < n; i++) {
        if (!strcmp(r[i].name, "raw-write")) {
            fprintf(md, "| raw write of the same bytes (240 pwrites, fsync) | %.2f s | | %.0f MB/s |\n", r[i].seconds,
                    r[i].bytes_per_s / 1e6);
            continue;
        }
        if (r[i].peak_mb < 0) {
            fprintf(md, "| %s (frames only) | %.2f s | | %.0f MB/s |\n", r[i].name, r[i].seconds,
                    r[i].bytes / r[i].seconds / 1e6);
            continue;
        }
        double t = target_mb(r[i].name);
        char tt[64] = "";
        if (t > 0) snprintf(tt, sizeof tt, "< %.0f MB: %s", t, r[i].peak_mb < t ? "met" : "MISSED");
        fprintf(md, "| %s%s | %.2f s | %.0f MB | %s |\n", r[i].name, r[i].rc ? " (FAILED)" : "", r[i].seconds,
                r[i].peak_mb, tt);
    }
    fprintf(md,
            "\nstreamed / dense, same run (23k-vertex dragon, 11,264-triangle cage): deform %.2fx, 240-frame ARAP "
            "animation %.2fx (target: at most 1.2x)\n",
            ratio(r, n, "sub-deform-streamed", "sub-deform-dense"),
            ratio(r, n, "sub-animate-arap-streamed", "sub-animate-arap-dense"));
    if (handles_over_raw > 0)
        fprintf(md,
                "handle-space frames at %.2f of the raw write rate (medians of 3 alternating runs; target: at "
                "least 0.5: %s)\n",
                handles_over_raw, handles_over_raw >= 0.5 ? "met" : "MISSED");
}

static int summary(const char *mode, const char *in, const char *out_json, const char *out_md)
{
    FILE *f = fopen(in, "r");
    if (!f) return die("cannot read the runs");
    result r[64];
    int n = 0;
    char line[512];
    while (n < 64 && fgets(line, sizeof line, f)) {
        result *x = &r[n];
        line[strcspn(line, "\n")] = 0;
        const char *p = strstr(line, "\"name\": \"");
        if (!p) continue;
        snprintf(x->line, sizeof x->line, "%s", line);
        snprintf(x->name, sizeof x->name, "%.*s", (int)strcspn(p + 9, "\""), p + 9);
        x->seconds = field(line, "seconds");
        x->peak_mb = field(line, "peak_mb");
        x->bytes = field(line, "bytes");
        x->bytes_per_s = field(line, "bytes_per_s");
        x->rc = (int)field(line, "rc");
        n++;
    }
    fclose(f);
    const result *hf = find(r, n, "dragon-handles-240-frames");
    double raw_rate = median_of(r, n, "raw-write", 1), frames_s = median_of(r, n, "dragon-handles-240-frames", 0);
    double q = hf && frames_s > 0 && raw_rate > 0 ? hf->bytes / frames_s / raw_rate : -1; /* medians */
    FILE *js = fopen(out_json, "w"), *md = fopen(out_md, "w");
    if (!js || !md) return die("cannot write the summary");
    fprintf(js, "{\"mode\": \"%s\", \"runs\": [", mode);
    for (int i = 0; i < n; i++) fprintf(js, "%s%s", i ? ", " : "", r[i].line);
    fprintf(js,
            "],\n \"streamed_over_dense_deform\": %.3f, \"streamed_over_dense_animate_arap_240\": %.3f, "
            "\"handle_frames_over_raw_write_rate\": %.3f}\n",
            ratio(r, n, "sub-deform-streamed", "sub-deform-dense"),
            ratio(r, n, "sub-animate-arap-streamed", "sub-animate-arap-dense"), q);
    write_md(md, r, n, q);
    fclose(js);
    return fclose(md) == 0 ? 0 : die("cannot write the summary");
}

int main(int argc, char **argv)
{
    if (argc == 4 && !strcmp(argv[1], "setup")) return setup(argv[2], argv[3]);
    if (argc == 4 && !strcmp(argv[1], "tube")) return tube(atol(argv[2]), argv[3]);
    if (argc >= 6 && !strcmp(argv[1], "run") && !strcmp(argv[4], "--")) return run(argv[2], argv[3], argv + 5);
    if (argc == 6 && !strcmp(argv[1], "summary")) return summary(argv[2], argv[3], argv[4], argv[5]);
    if (argc == 6 && !strcmp(argv[1], "write-rate")) return write_rate(atof(argv[2]), atoi(argv[3]), argv[4], argv[5]);
    fprintf(stderr, "usage: bench_scale setup DIR MODEL.obj | tube N OUT.obj | run NAME OUT.jsonl -- COMMAND... | "
                    "summary MODE IN.jsonl OUT.json OUT.md | write-rate BYTES FRAMES PATH OUT.jsonl\n");
    return 2;
}
