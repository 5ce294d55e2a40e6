/* Shared parts of the benchmark binaries (declared in bench/bench_common.h). */
#include "bench_common.h"
#include <cjson/cJSON.h>

/* ------------------------------------------------------------------ */
int bench_cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

bstats bench_stats(double *t, int n)
{
    qsort(t, (size_t)n, sizeof *t, bench_cmp_double);
    bstats s = {t[0], n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]), t[n - 1], n};
    return s;
}

double bench_peak_mb(void)
{
    struct rusage u;
    getrusage(RUSAGE_SELF, &u);
    return (double)u.ru_maxrss / 1024.0;
}

double bench_frame_bytes(int64_t points, int32_t cage_vertices)
{
    return (double)cd_binding_bytes(points, cage_vertices, CD_PRECISION_SINGLE) + 6.0 * sizeof(double) * (double)points;
}

void bench_warm_frames(cd_context *ctx, const cd_binding *b, const double *cage, double *out)
{
    const size_t cage_len = 3 * (size_t)cd_binding_cage_vertex_count(b);
    const size_t out_len = 3 * (size_t)cd_binding_point_count(b);
    const double t0 = bench_now();
    for (int k = 0; k < 100 && bench_now() - t0 < 0.15; k++)
        if (cd_evaluate(ctx, b, cage, cage_len, out, out_len) != CD_OK) bench_die(ctx, "cd_evaluate (warm-up)");
}

void *bench_alloc(size_t bytes)
{
    void *p = malloc(bytes ? bytes : 1);
    if (!p) {
        fprintf(stderr, "bench: out of memory (%zu bytes)\n", bytes);
        exit(4);
    }
    return p;
}

cd_context *bench_context(cd_backend backend, cd_precision precision)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    o.precision = precision;
    cd_context *ctx = NULL;
    char err[512] = "";
    if (cd_context_create(&o, &ctx, err, sizeof err) != CD_OK) {
        fprintf(stderr, "bench: context: %s\n", err);
        exit(4);
    }
    return ctx;
}

void bench_die(cd_context *ctx, const char *what)
{
    fprintf(stderr, "bench: %s failed: %s\n", what, ctx ? cd_last_error(ctx) : "");
    exit(4);
}

int bench_threads(void)
{
    const char *e = getenv("POCL_MAX_PTHREAD_COUNT");
    int n = e ? atoi(e) : 0;
    if (n < 1) n = (int)sysconf(_SC_NPROCESSORS_ONLN);
    if (n < 1) n = 1;
    if (n > 64) n = 64;
    return n;
}

/* ------------------------------------------------------------------ */
int bench_failures;
int bench_defects;

int bench_check(int ok, const char *where, const char *what, double value, double limit)
{
    /* CD_BENCH_FAULT=1 fails the first check of each process: tests that the
     * driver reports wrong results (bench/run.sh exits 1) */
    static int checks;
    const char *fault = getenv("CD_BENCH_FAULT");
    if (fault && *fault == '1' && checks++ == 0) ok = 0;
    if (!ok) {
        fprintf(stderr, "WRONG RESULT: %s: %s = %.3g exceeds %.3g\n", where, what, value, limit);
        bench_failures++;
    }
    return ok;
}

/* ------------------------------------------------------------------ */
void bench_bbox(const double *p, int64_t n, double lo[3], double hi[3])
{
    for (int j = 0; j < 3; j++) lo[j] = INFINITY, hi[j] = -INFINITY;
    for (int64_t i = 0; i < n; i++)
        for (int j = 0; j < 3; j++) {
            lo[j] = fmin(lo[j], p[3 * i + j]);
            hi[j] = fmax(hi[j], p[3 * i + j]);
        }
}

double bench_diagonal(const double *p, int64_t n)
{
    double lo[3], hi[3];
    bench_bbox(p, n, lo, hi);
    return sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                (hi[2] - lo[2]) * (hi[2] - lo[2]));
}

test_mesh bench_unit_cage(const char *spec)
{
    if (!strcmp(spec, "cube")) return geom_cube();
    if (!strncmp(spec, "ico", 3)) return geom_icosphere(atoi(spec + 3));
    test_mesh base = geom_prism_cage(11, 1.0, 1.0);
    int levels = !strncmp(spec, "prism", 5) ? atoi(spec + 5) : 0;
    test_mesh m = geom_subdivide(base, levels);
    geom_free(&base);
    return m;
}

/* The box lo..hi's centre c and half sizes h (at least 1e-9). */
static void box_centre(const double lo[3], const double hi[3], double c[3], double h[3])
{
    for (int j = 0; j < 3; j++) {
        c[j] = 0.5 * (lo[j] + hi[j]);
        h[j] = fmax(0.5 * (hi[j] - lo[j]), 1e-9);
    }
}

void bench_fit_cage(test_mesh *cage, const char *spec, const double lo[3], const double hi[3])
{
    double c[3], h[3];
    box_centre(lo, hi, c, h);
    if (!strcmp(spec, "cube")) {
        for (int32_t i = 0; i < cage->nv; i++)
            for (int j = 0; j < 3; j++) cage->v[3 * i + j] = c[j] + 1.05 * h[j] * cage->v[3 * i + j];
        return;
    }
    if (!strncmp(spec, "ico", 3)) {
        /* the icosphere's inscribed sphere has radius ~0.79 at level 0 */
        double r = 1.05 * sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]) / 0.79;
        for (int32_t i = 0; i < cage->nv; i++)
            for (int j = 0; j < 3; j++) cage->v[3 * i + j] = c[j] + r * cage->v[3 * i + j];
        return;
    }
    (void)bench_fit_prism(cage, 11, lo, hi);
}

int bench_fit_prism(test_mesh *cage, int sides, const double lo[3], const double hi[3])
{
    double c[3], h[3], s[3];
    box_centre(lo, hi, c, h);
    int a = 0;
    for (int j = 1; j < 3; j++)
        if (h[j] > h[a]) a = j;
    const int b = (a + 1) % 3, d = (a + 2) % 3;
    const double k = 1.05 * sqrt(2.0) / cos(M_PI / sides);
    s[b] = k * h[b];
    s[d] = k * h[d];
    s[a] = 1.05 * h[a];
    for (int32_t i = 0; i < cage->nv; i++) {
        double x = cage->v[3 * i], y = cage->v[3 * i + 1], z = cage->v[3 * i + 2];
        cage->v[3 * i + b] = c[b] + s[b] * x;
        cage->v[3 * i + d] = c[d] + s[d] * y;
        cage->v[3 * i + a] = c[a] + s[a] * z;
    }
    return a;
}

double *bench_points_in(const char *spec, int64_t n, unsigned seed)
{
    if (!strncmp(spec, "prism", 5)) return bench_points_in_prism(11, n, seed);
    double *p = bench_alloc(sizeof(double) * 3 * (size_t)n);
    const int cube = !strcmp(spec, "cube");
    for (int64_t i = 0; i < n;) {
        double x = geom_random(&seed, -1, 1), y = geom_random(&seed, -1, 1), z = geom_random(&seed, -1, 1);
        if (cube && (fabs(x) > 0.95 || fabs(y) > 0.95 || fabs(z) > 0.95)) continue;
        if (!cube && x * x + y * y + z * z > 0.6) continue; /* inside the level-0 icosahedron */
        p[3 * i] = x;
        p[3 * i + 1] = y;
        p[3 * i + 2] = z;
        i++;
    }
    return p;
}

double *bench_points_in_prism(int sides, int64_t n, unsigned seed)
{
    double *p = bench_alloc(sizeof(double) * 3 * (size_t)n);
    const double r = 0.9 * cos(M_PI / sides);
    for (int64_t i = 0; i < n;) {
        double x = geom_random(&seed, -1, 1), y = geom_random(&seed, -1, 1), z = geom_random(&seed, -1, 1);
        if (x * x + y * y > r * r || fabs(z) > 0.95) continue;
        p[3 * i] = x;
        p[3 * i + 1] = y;
        p[3 * i + 2] = z;
        i++;
    }
    return p;
}

void bench_spread_handles(const double *v, int32_t n, int h, int32_t *handles)
{
    double *d = bench_alloc(sizeof(double) * (size_t)n);
    for (int32_t i = 0; i < n; i++) d[i] = INFINITY;
    int32_t cur = 0;
    for (int k = 0; k < h; k++) {
        handles[k] = cur;
        int32_t best = 0;
        for (int32_t i = 0; i < n; i++) {
            double dd = 0;
            for (int j = 0; j < 3; j++) dd += (v[3 * cur + j] - v[3 * i + j]) * (v[3 * cur + j] - v[3 * i + j]);
            if (dd < d[i]) d[i] = dd;
            if (d[i] > d[best]) best = i;
        }
        cur = best;
    }
    free(d);
}

void bench_frame_targets(const double *v, const int32_t *handles, int h, int f, double diag, double *u)
{
    for (int k = 0; k < h; k++) {
        const double *p = v + 3 * handles[k];
        double ph = 0.05 * f + 0.7 * k, a = 0.05 * diag;
        u[3 * k] = p[0] + a * sin(ph);
        u[3 * k + 1] = p[1] + a * cos(1.3 * ph);
        u[3 * k + 2] = p[2] + 0.7 * a * sin(0.7 * ph + 1.0);
    }
}

/* ------------------------------------------------------------------ */
const bench_case_def bench_cases[] = {
    {"dragon-44", "Stanford dragon, 44-triangle cage", "models/stanford_dragon_vrip.obj.gz", "prism0", NULL, 1, 1, 1,
     437645, "prism0", "generated enclosing 11-sided prism"},
    {"dragon-11264", "Stanford dragon, 11,264-triangle cage", "models/stanford_dragon_vrip.obj.gz", "prism4", NULL, 16,
     2, 1, 437645, "prism4",
     "the 44-triangle prism subdivided 4 times; vertex subsample (weights of all 437,645 vertices: 9.9 GB)"},
    {"dragon200k-44", "dragon res2 (202,520 triangles), 44-triangle cage", "models/stanford_dragon_vrip_res2.obj",
     "prism0", NULL, 1, 1, 1, 100250, "prism0",
     "a ~200k-triangle model in a 44-triangle cage (the paper's dragon at its size: bench_paper)"},
    {"igea-44", "Igea, 44-triangle cage", "models/igea.obj", "prism0", NULL, 1, 1, 1, 134345, "prism0",
     "generated enclosing 11-sided prism"},
    {"igea-11264", "Igea, 11,264-triangle cage", "models/igea.obj", "prism4", NULL, 8, 2, 0, 134345, "prism4",
     "vertex subsample"},
    {"smpl-248", "SMPL body, published 248-triangle cage", "pairs/neuralcage_smpl_rest/model.obj",
     "pairs/neuralcage_smpl_rest/cage_neuralcage.obj", NULL, 1, 1, 1, 6890, "ico2",
     "cage from Neural Cages (deep_cage)"},
    {"smpl-woman-704", "SMPL female body, 704-triangle cage", "models/smpl_human_woman.obj", "prism2", NULL, 1, 1, 0,
     6890, "prism2", "generated enclosing prism subdivided twice"},
    {"qmvc-bench-44", "QMVC bench, published 44-triangle cage", "pairs/qmvc_bench/model.obj",
     "pairs/qmvc_bench/cage_qmvc.obj", "pairs/qmvc_bench/cage_qmvc_deformed.obj", 1, 1, 1, 65430, "prism0",
     "published cage and deformed pose (QMVC)"},
    {"cactus-68", "cactus, published 68-triangle cage", "pairs/cactus/model.obj", "pairs/cactus/cage_qmvc.obj",
     "pairs/cactus/cage_qmvc_deformed.obj", 1, 1, 0, 50000, "prism0", "published cage and deformed pose (QMVC)"},
    {"horse-98", "horse, published 98-triangle cage", "pairs/pgc_horse/model.obj", "pairs/pgc_horse/cage_pgc.obj", NULL,
     1, 1, 0, 48485, "ico1", "published cage (PGC)"},
    {"animal-808", "animal, published 808-triangle cage", "pairs/junyu_animal/model.obj",
     "pairs/junyu_animal/cage_bounding_proxy.obj", NULL, 1, 1, 0, 19522, "ico3", "published cage (Junyu Liu)"},
};
const int bench_case_count = (int)(sizeof bench_cases / sizeof bench_cases[0]);
const char *bench_data_dir(void)
{
    static char dir[1024];
    const char *e = getenv("CD_BENCH_DATA");
    snprintf(dir, sizeof dir, "%s", e && *e ? e : "../shared/data");
    char probe[1100];
    struct stat st;
    snprintf(probe, sizeof probe, "%s/README.md", dir);
    if (e && !strcmp(e, "none")) return NULL;
    return stat(probe, &st) == 0 ? dir : NULL;
}

int bench_file_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

cd_mesh *bench_load_obj(cd_context *ctx, const char *path)
{
    cd_mesh *m = NULL;
    size_t len = strlen(path);
    if (len > 3 && !strcmp(path + len - 3, ".gz")) {
        char tmp[] = "/tmp/cd_bench_XXXXXX";
        int fd = mkstemp(tmp);
        if (fd < 0) {
            perror("mkstemp");
            exit(4);
        }
        close(fd);
        char cmd[2400];
        snprintf(cmd, sizeof cmd, "gzip -dc '%s' > '%s'", path, tmp);
        if (system(cmd) != 0) {
            fprintf(stderr, "bench: %s failed\n", cmd);
            unlink(tmp);
            exit(4);
        }
        /* tinyobjloader wants an .obj name? it does not: read as is */
        cd_status st = cd_mesh_load_obj(ctx, tmp, &m);
        unlink(tmp);
        if (st != CD_OK) bench_die(ctx, path);
        return m;
    }
    if (cd_mesh_load_obj(ctx, path, &m) != CD_OK) bench_die(ctx, path);
    return m;
}

const bench_case_def *bench_find_case(const char *name)
{
    for (int i = 0; i < bench_case_count; i++)
        if (!strcmp(bench_cases[i].name, name)) return &bench_cases[i];
    return NULL;
}

bench_case bench_make_case(cd_context *ctx, const bench_case_def *def, int full, int force_sub)
{
    bench_case c;
    memset(&c, 0, sizeof c);
    c.def = def;
    const char *data = bench_data_dir();
    char mpath[1400] = "", cpath[1400] = "", dpath[1400] = "";
    if (data && def->model) {
        snprintf(mpath, sizeof mpath, "%s/%s", data, def->model);
        if (def->cage && strchr(def->cage, '/')) snprintf(cpath, sizeof cpath, "%s/%s", data, def->cage);
        if (def->deformed) snprintf(dpath, sizeof dpath, "%s/%s", data, def->deformed);
        c.real = bench_file_exists(mpath) && (!cpath[0] || bench_file_exists(cpath));
    }
    c.subsample = force_sub > 0 ? force_sub : (full ? def->sub_full : def->sub_quick);
    if (c.subsample < 1) c.subsample = 1;
    const char *spec = c.real ? def->cage : def->gen_cage;
    double t0 = bench_now();
    double *all = NULL;
    if (c.real) {
        cd_mesh *m = bench_load_obj(ctx, mpath);
        c.model_vertices = cd_mesh_vertex_count(m);
        c.model_triangles = cd_mesh_triangle_count(m);
        all = bench_alloc(sizeof(double) * 3 * (size_t)c.model_vertices);
        memcpy(all, cd_mesh_vertices(m), sizeof(double) * 3 * (size_t)c.model_vertices);
        cd_mesh_destroy(m);
    } else {
        c.model_vertices = def->gen_points;
        c.model_triangles = 0;
        all = bench_points_in(def->gen_cage, def->gen_points, 1234u);
    }
    c.load_ms = 1e3 * (bench_now() - t0);
    c.n = (c.model_vertices + c.subsample - 1) / c.subsample;
    c.points = bench_alloc(sizeof(double) * 3 * (size_t)c.n);
    for (int64_t i = 0; i < c.n; i++) memcpy(c.points + 3 * i, all + 3 * i * c.subsample, 3 * sizeof(double));
    free(all);
    t0 = bench_now();
    if (c.real && cpath[0]) {
        cd_mesh *cm = bench_load_obj(ctx, cpath);
        c.cage.nv = cd_mesh_vertex_count(cm);
        c.cage.nt = cd_mesh_triangle_count(cm);
        c.cage.v = bench_alloc(sizeof(double) * 3 * (size_t)c.cage.nv);
        c.cage.t = bench_alloc(sizeof(int32_t) * 3 * (size_t)c.cage.nt);
        memcpy(c.cage.v, cd_mesh_vertices(cm), sizeof(double) * 3 * (size_t)c.cage.nv);
        memcpy(c.cage.t, cd_mesh_triangles(cm), sizeof(int32_t) * 3 * (size_t)c.cage.nt);
        cd_mesh_destroy(cm);
        if (dpath[0] && bench_file_exists(dpath)) {
            cd_mesh *dm = bench_load_obj(ctx, dpath);
            if (cd_mesh_vertex_count(dm) == c.cage.nv) {
                c.deformed = bench_alloc(sizeof(double) * 3 * (size_t)c.cage.nv);
                memcpy(c.deformed, cd_mesh_vertices(dm), sizeof(double) * 3 * (size_t)c.cage.nv);
            }
            cd_mesh_destroy(dm);
        }
        snprintf(c.cage_desc, sizeof c.cage_desc, "%s (published), %d triangles", def->cage, c.cage.nt);
    } else {
        c.cage = bench_unit_cage(spec);
        if (c.real) {
            double lo[3], hi[3];
            bench_bbox(c.points, c.n, lo, hi);
            bench_fit_cage(&c.cage, spec, lo, hi);
        }
        snprintf(c.cage_desc, sizeof c.cage_desc, "generated %s%s, %d triangles", spec,
                 c.real ? " fitted around the model" : "", c.cage.nt);
    }
    c.cage_ms = 1e3 * (bench_now() - t0);
    if (c.real)
        snprintf(c.model_desc, sizeof c.model_desc, "%s: %lld of %lld vertices%s", def->model, (long long)c.n,
                 (long long)c.model_vertices, c.subsample > 1 ? " (subsample)" : "");
    else
        snprintf(c.model_desc, sizeof c.model_desc, "generated: %lld of %lld points inside the cage%s", (long long)c.n,
                 (long long)c.model_vertices, c.subsample > 1 ? " (subsample)" : "");
    c.diag = bench_diagonal(c.cage.v, c.cage.nv);
    c.scale = c.diag;
    for (int32_t i = 0; i < 3 * c.cage.nv; i++) c.scale = fmax(c.scale, fabs(c.cage.v[i]));
    return c;
}

void bench_free_case(bench_case *c)
{
    free(c->points);
    free(c->deformed);
    geom_free(&c->cage);
}

int64_t *bench_sample(int64_t n, int64_t k)
{
    if (k > n) k = n;
    int64_t *idx = bench_alloc(sizeof(int64_t) * (size_t)k);
    for (int64_t i = 0; i < k; i++) idx[i] = (int64_t)((double)i * (double)n / (double)k);
    return idx;
}

double bench_weight_diff(const cd_binding *b, const cd_binding *ref, const int64_t *idx, int64_t k)
{
    int32_t m = cd_binding_cage_vertex_count(b);
    double *w1 = bench_alloc(sizeof(double) * (size_t)m), *w2 = bench_alloc(sizeof(double) * (size_t)m), dw = 0;
    for (int64_t i = 0; i < k; i++) {
        cd_binding_weights(NULL, b, idx[i], w1, (size_t)m);
        cd_binding_weights(NULL, ref, i, w2, (size_t)m);
        for (int32_t v = 0; v < m; v++) dw = fmax(dw, fabs(w1[v] - w2[v]));
    }
    free(w1);
    free(w2);
    return dw;
}

/* ------------------------------------------------------------------ */
bench_limits_t bench_read_limits(const char *path)
{
    bench_limits_t l;
    memset(&l, 0, sizeof l);
    FILE *f = path ? fopen(path, "r") : NULL;
    if (!f) return l;
    char buf[65536];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    const char *p = strstr(buf, "\"read_gbs\":"), *q = strstr(buf, "\"fma_gflops\":"), *t = strstr(buf, "\"threads\":");
    if (p) l.read_gbs = atof(p + 11);
    if (q) l.fma_gflops = atof(q + 13);
    if (t) l.threads = atoi(t + 10);
    const char *c = strstr(buf, "\"read_curve\":");
    if (c) {
        c = strchr(c, '[');
        while (c && l.curve_n < 16) {
            c = strchr(c + 1, '[');
            double mb, g;
            if (!c || sscanf(c, "[%lf, %lf]", &mb, &g) != 2) break;
            l.curve_mb[l.curve_n] = mb;
            l.curve_gbs[l.curve_n++] = g;
        }
    }
    l.ok = l.read_gbs > 0 && l.fma_gflops > 0;
    return l;
}

double bench_read_limit_at(const bench_limits_t *l, double mb)
{
    double best = 0;
    for (int i = 0; i < l->curve_n; i++)
        if (l->curve_mb[i] >= mb) best = fmax(best, l->curve_gbs[i]);
    return best > 0 ? best : l->read_gbs;
}

double bench_read_gbs(int threads, size_t bytes, int trials, double *median_out)
{
    return bench_read_gbs_isa(threads, bytes, trials, median_out);
}

bench_limits_t bench_measure_limits(int threads, int full, double *read_median, double *fma_median)
{
    bench_limits_t l;
    memset(&l, 0, sizeof l);
    l.threads = threads;
    static const double sizes[] = {16, 64, 256, 1024, 2048};
    int count = full ? 5 : 4;
    for (int i = 0; i < count; i++) {
        double med = 0;
        l.curve_mb[i] = sizes[i];
        l.curve_gbs[i] = bench_read_gbs(threads, (size_t)(sizes[i] * 1048576.0), full ? 7 : 5, &med);
        if (i == count - 1 && read_median) *read_median = med;
    }
    l.curve_n = count;
    /* the limit: the best of the buffers of 1 GB and more (beyond any cache;
     * the best, since another tenant can only lower it) */
    l.read_gbs = 0;
    for (int i = 0; i < count; i++)
        if (sizes[i] >= 1024) l.read_gbs = fmax(l.read_gbs, l.curve_gbs[i]);
    l.fma_gflops = bench_fma_gflops(threads, 5, fma_median);
    l.ok = 1;
    return l;
}

bench_limits_t bench_measure_limits_forked(int threads, int full)
{
    bench_limits_t l;
    memset(&l, 0, sizeof l);
    int fd[2];
    if (pipe(fd) != 0) return bench_measure_limits(threads, full, NULL, NULL);
    fflush(NULL);
    pid_t pid = fork();
    if (pid == 0) {
        close(fd[0]);
        l = bench_measure_limits(threads, full, NULL, NULL);
        ssize_t w = write(fd[1], &l, sizeof l);
        _exit(w == (ssize_t)sizeof l ? 0 : 1);
    }
    close(fd[1]);
    ssize_t got = pid > 0 ? read(fd[0], &l, sizeof l) : -1;
    close(fd[0]);
    if (pid > 0) waitpid(pid, NULL, 0);
    if (got != (ssize_t)sizeof l) return bench_measure_limits(threads, full, NULL, NULL);
    return l;
}

double bench_limit_now(char kind, int threads, double bytes)
{
    int fd[2];
    double v = 0;
    if (pipe(fd) != 0) return 0;
    fflush(NULL);
    pid_t pid = fork();
    if (pid == 0) {
        close(fd[0]);
        if (kind == 'r') {
            double b = fmin(fmax(bytes, 1048576.0), 1024.0 * 1048576);
            v = bench_read_gbs(threads, (size_t)b, 5, NULL);
        } else v = bench_fma_gflops(threads, 5, NULL);
        ssize_t w = write(fd[1], &v, sizeof v);
        _exit(w == (ssize_t)sizeof v ? 0 : 1);
    }
    close(fd[1]);
    ssize_t got = pid > 0 ? read(fd[0], &v, sizeof v) : -1;
    close(fd[0]);
    if (pid > 0) waitpid(pid, NULL, 0);
    return got == (ssize_t)sizeof v ? v : 0;
}

const char *bench_pct(double value, double limit)
{
    static char ring[8][64];
    static int at;
    char *s = ring[at++ % 8];
    if (!(limit > 0) || !(value >= 0)) snprintf(s, 64, "?%%");
    else if (value > limit * (1 + BENCH_LIMIT_NOISE))
        snprintf(s, 64, "ABOVE THE LIMIT (%.0f%%: bench defect)", 100 * value / limit);
    else if (value > limit) snprintf(s, 64, "100%% (at the limit, within its noise)");
    else snprintf(s, 64, "%.0f%%", 100 * value / limit);
    return s;
}

void bench_json_fraction(FILE *js, const char *key, double value, double limit)
{
    if (limit > 0 && value > limit * (1 + BENCH_LIMIT_NOISE)) {
        printf("BENCH DEFECT: %s = %.3f: a figure above its measured limit\n", key, value / limit);
        bench_defects++;
        fprintf(js, "\"%s\": null", key);
    } else fprintf(js, "\"%s\": %.4f", key, limit > 0 ? fmin(value / limit, 1.0) : 0);
}

void bench_json_stats(FILE *js, const char *key, bstats s, double scale)
{
    fprintf(js, "\"%s\": {\"median\": %.6g, \"min\": %.6g, \"max\": %.6g, \"n\": %d}", key, s.median * scale,
            s.min * scale, s.max * scale, s.n);
}

void bench_json_str(FILE *js, const char *key, const char *value)
{
    fprintf(js, "\"%s\": \"", key);
    for (const char *p = value; *p; p++) {
        if (*p == '"' || *p == '\\') fputc('\\', js);
        if ((unsigned char)*p >= 0x20) fputc(*p, js);
    }
    fputc('"', js);
}

void bench_device(cd_context *ocl, char *dev, size_t size)
{
    snprintf(dev, size, "?");
    if (cd_device_name(ocl, dev, size, NULL) != CD_OK) bench_die(ocl, "OpenCL device");
}

/* ------------------------------------------------------------------ */
/* Reading results                                                      */

cJSON *bench_json_read(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *buf = malloc((size_t)n + 1);
    if (!buf || fread(buf, 1, (size_t)n, f) != (size_t)n) {
        fclose(f);
        free(buf);
        return NULL;
    }
    fclose(f);
    buf[n] = 0;
    cJSON *j = cJSON_ParseWithLength(buf, (size_t)n);
    free(buf);
    if (!j) fprintf(stderr, "%s is not valid JSON\n", path);
    return j;
}

const cJSON *bench_json_at(const cJSON *o, const char *path)
{
    char key[128];
    const char *p = path;
    while (o && *p) {
        size_t k = strcspn(p, ".");
        snprintf(key, sizeof key, "%.*s", (int)k, p);
        o = cJSON_GetObjectItemCaseSensitive(o, key);
        p += k + (p[k] == '.');
    }
    return o;
}

double bench_json_num(const cJSON *o, const char *path)
{
    o = bench_json_at(o, path);
    return o && cJSON_IsNumber(o) ? o->valuedouble : NAN;
}

const char *bench_json_text(const cJSON *o, const char *key)
{
    const cJSON *s = cJSON_GetObjectItemCaseSensitive(o, key);
    return cJSON_IsString(s) ? s->valuestring : "";
}

const char *bench_grouped(double v)
{
    static char ring[32][32]; /* one table row's cells at a time */
    static int at;
    char *out = ring[at++ % 32], tmp[32];
    if (isnan(v)) return "-";
    snprintf(tmp, sizeof tmp, "%.0f", v);
    int len = (int)strlen(tmp), o = 0, lead = len % 3;
    for (int i = 0; i < len; i++) {
        if (i && (i - lead) % 3 == 0 && tmp[i - 1] != '-') out[o++] = ',';
        out[o++] = tmp[i];
    }
    out[o] = 0;
    return out;
}
