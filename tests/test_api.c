/* The public API as an embedder sees it (include/cagedeform.h only):
 *  - every error path returns a status and, where a context is passed, a
 *    non-empty message; NULL handles and arrays are refused, never followed;
 *  - the library writes nothing to stdout/stderr (fd 1 and 2 are redirected
 *    to a file around the failing calls) and reports warnings only through
 *    the caller's log callback;
 *  - arrays that are too small are refused (ASan catches any overrun);
 *  - two contexts on two threads give the same results as one after the
 *    other (both backends), and threads may evaluate one binding at once;
 *  - caller-owned inputs (double and float points) and outputs, size queries
 *    before allocation, bind files through a path and a memory buffer. */
#include "cagedeform.h"
#include "geometry.h"
#include "test.h"
#include <fcntl.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* ------------------------------------------------------------------ */
/* helpers                                                              */

static cd_context *new_context(cd_backend backend, cd_precision precision)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    o.precision = precision;
    cd_context *ctx = NULL;
    if (cd_context_create(&o, &ctx, NULL, 0) != CD_OK) return NULL;
    return ctx;
}

static int opencl_available(void)
{
    static int known = -1;
    if (known < 0) {
        cd_context *ctx = new_context(CD_BACKEND_OPENCL, CD_PRECISION_SINGLE);
        char name[256];
        known = ctx && cd_device_name(ctx, name, sizeof name, NULL) == CD_OK;
        cd_context_destroy(ctx);
    }
    return known;
}

static double *points_in_ball(int n, double r, unsigned seed)
{
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    for (int i = 0; i < n; i++) {
        double x, y, z;
        do {
            x = geom_random(&seed, -r, r);
            y = geom_random(&seed, -r, r);
            z = geom_random(&seed, -r, r);
        } while (x * x + y * y + z * z > r * r);
        p[3 * i] = x, p[3 * i + 1] = y, p[3 * i + 2] = z;
    }
    return p;
}

static void twist(const double *in, int n, double amount, double *out)
{
    for (int i = 0; i < n; i++) {
        double a = amount * in[3 * i + 2], c = cos(a), s = sin(a);
        out[3 * i] = c * in[3 * i] - s * in[3 * i + 1];
        out[3 * i + 1] = s * in[3 * i] + c * in[3 * i + 1];
        out[3 * i + 2] = 1.1 * in[3 * i + 2];
    }
}

static const char *tmp_path(const char *name)
{
    static char buf[8][600];
    static int k;
    char *p = buf[k++ % 8];
    snprintf(p, sizeof buf[0], "%s/api-%s", test_tmpdir(), name);
    return p;
}

static void write_file(const char *path, const void *data, size_t size)
{
    FILE *f = fopen(path, "wb");
    if (!f) return;
    if (size) fwrite(data, 1, size, f);
    fclose(f);
}

/* fd 1 and 2 go to a file between capture_begin and capture_end; the
 * latter returns the number of bytes written and shows them. */
typedef struct {
    int out, err;
    char path[600];
} capture;

static void capture_begin(capture *c, const char *name)
{
    fflush(stdout);
    fflush(stderr);
    snprintf(c->path, sizeof c->path, "%s/api-capture-%s", test_tmpdir(), name);
    int fd = open(c->path, O_CREAT | O_TRUNC | O_WRONLY, 0600);
    c->out = dup(1);
    c->err = dup(2);
    if (fd >= 0) {
        dup2(fd, 1);
        dup2(fd, 2);
        close(fd);
    }
}

static long capture_end(capture *c)
{
    fflush(stdout);
    fflush(stderr);
    dup2(c->out, 1);
    dup2(c->err, 2);
    close(c->out);
    close(c->err);
    struct stat sb;
    long size = stat(c->path, &sb) == 0 ? (long)sb.st_size : -1;
    if (size != 0) {
        fprintf(stderr, "    output while fd 1/2 were captured (%ld bytes):\n", size);
        FILE *f = fopen(c->path, "r");
        char line[512];
        for (int i = 0; f && i < 40 && fgets(line, sizeof line, f); i++)
            fprintf(stderr, "    | %s%s", line, strchr(line, '\n') ? "" : "\n");
        if (f) fclose(f);
    }
    unlink(c->path);
    return size;
}

/* Runs CALL (which uses the fresh context E) and checks its status is WANT
 * and that E then has a message. */
#define EXPECT_FAIL(backend, want, call)                                                            \
    do {                                                                                            \
        cd_context *E = new_context(backend, CD_PRECISION_SINGLE);                                  \
        cd_status st_ = (call);                                                                     \
        const char *msg_ = cd_last_error(E);                                                        \
        if (st_ != (want))                                                                          \
            fprintf(stderr, "    %s: status %d (%s), expected %d; message '%s'\n", #call, (int)st_, \
                    cd_status_name(st_), (int)(want), msg_);                                        \
        CHECK(st_ == (want));                                                                       \
        if (!msg_ || !msg_[0]) fprintf(stderr, "    %s: no message\n", #call);                      \
        CHECK(msg_ &&msg_[0]);                                                                      \
        cd_context_destroy(E);                                                                      \
    } while (0)
#define REF CD_BACKEND_REFERENCE
#define OCL CD_BACKEND_OPENCL

static void log_collect(void *user, cd_log_level level, const char *msg)
{
    int *count = user;
    (void)level;
    if (msg && msg[0]) (*count)++;
}

static int cancel_now(void *user, const char *what, double fraction)
{
    (void)what;
    (void)fraction;
    (*(int *)user)++;
    return 1;
}

/* ------------------------------------------------------------------ */
/* version, status names, contexts                                      */

static void test_version_and_status(void)
{
    char want[64];
    snprintf(want, sizeof want, "%d.%d.%d", CAGEDEFORM_VERSION_MAJOR, CAGEDEFORM_VERSION_MINOR,
             CAGEDEFORM_VERSION_PATCH);
    CHECK(cd_version() != NULL);
    CHECK(strcmp(cd_version(), want) == 0);
    cd_status all[] = {CD_OK,         CD_ERR_ARGUMENT, CD_ERR_INPUT,     CD_ERR_IO,      CD_ERR_MEMORY,
                       CD_ERR_DEVICE, CD_ERR_SOLVER,   CD_ERR_CANCELLED, CD_ERR_INTERNAL};
    for (size_t i = 0; i < sizeof all / sizeof *all; i++) {
        const char *n = cd_status_name(all[i]);
        CHECK(n && n[0]);
        for (size_t j = 0; j < i; j++) CHECK(strcmp(n, cd_status_name(all[j])) != 0);
    }
    CHECK(cd_status_name((cd_status)99) && cd_status_name((cd_status)99)[0]);
    CHECK(cd_status_name((cd_status)-1) && cd_status_name((cd_status)-1)[0]);
}

static void test_context_errors(void)
{
    capture cap;
    capture_begin(&cap, "context");
    char err[256];
    cd_context *ctx = (cd_context *)&err; /* must be overwritten with NULL on failure */
    CHECK(cd_context_create(NULL, NULL, err, sizeof err) == CD_ERR_ARGUMENT);
    CHECK(err[0] != 0);
    CHECK(cd_context_create(NULL, NULL, NULL, 0) == CD_ERR_ARGUMENT);
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = (cd_backend)7;
    err[0] = 0;
    CHECK(cd_context_create(&o, &ctx, err, sizeof err) == CD_ERR_ARGUMENT);
    CHECK(ctx == NULL);
    CHECK(err[0] != 0 && strstr(err, "backend"));
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_ERR_ARGUMENT);
    cd_context_options_init(&o);
    o.precision = (cd_precision)-3;
    err[0] = 0;
    CHECK(cd_context_create(&o, &ctx, err, sizeof err) == CD_ERR_ARGUMENT);
    CHECK(ctx == NULL && err[0] && strstr(err, "precision"));
    /* a tiny message buffer is truncated and terminated, never overrun */
    char small[6] = {'x', 'x', 'x', 'x', 'x', 'x'};
    CHECK(cd_context_create(&o, &ctx, small, 4) == CD_ERR_ARGUMENT);
    CHECK(strlen(small) == 3 && small[4] == 'x' && small[5] == 'x');
    CHECK(cd_context_create(&o, &ctx, small, 0) == CD_ERR_ARGUMENT);
    /* defaults with NULL options; a fresh context has an empty message */
    err[0] = 'x';
    CHECK(cd_context_create(NULL, &ctx, err, sizeof err) == CD_OK);
    CHECK(ctx != NULL && err[0] == 0);
    CHECK(cd_last_error(ctx) != NULL && cd_last_error(ctx)[0] == 0);
    cd_context_destroy(ctx);
    CHECK(cd_last_error(NULL) != NULL);
    cd_context_options_init(NULL);
    cd_solver_options_init(NULL);
    cd_context_destroy(NULL);
    /* device queries */
    char buf[4096];
    int count = -1;
    CHECK(cd_list_devices(NULL, buf, sizeof buf, NULL, &count) == CD_OK);
    CHECK(count >= 0);
    CHECK(memchr(buf, 0, sizeof buf) != NULL);
    CHECK(cd_list_devices(NULL, NULL, 0, NULL, &count) == CD_OK);
    CHECK(cd_list_devices(NULL, NULL, 0, NULL, NULL) == CD_OK);
    char tiny[8];
    memset(tiny, 'x', sizeof tiny);
    /* text outputs report the size they need; a short buffer is truncated and refused, with a message */
    size_t need = 0;
    CHECK(cd_list_devices(NULL, NULL, 0, &need, NULL) == CD_OK && need == strlen(buf) + 1);
    ctx = new_context(REF, CD_PRECISION_SINGLE);
    if (need > 3) {
        CHECK(cd_list_devices(ctx, tiny, 3, NULL, NULL) == CD_ERR_ARGUMENT);
        CHECK(memchr(tiny, 0, 3) != NULL && tiny[3] == 'x');
        CHECK(strstr(cd_last_error(ctx), "bytes") != NULL);
    }
    memset(tiny, 'x', sizeof tiny);
    size_t need_name = 0;
    CHECK(cd_device_name(ctx, tiny, 5, &need_name) == CD_ERR_ARGUMENT);
    CHECK(strlen(tiny) == 4 && tiny[5] == 'x');
    char want_msg[64];
    snprintf(want_msg, sizeof want_msg, "needs %zu bytes", need_name);
    CHECK(need_name > 5 && strstr(cd_last_error(ctx), want_msg) != NULL);
    char *exact = malloc(need_name);
    CHECK(cd_device_name(ctx, exact, need_name, NULL) == CD_OK && strlen(exact) == need_name - 1);
    CHECK(cd_device_name(ctx, NULL, 0, &need) == CD_OK && need == need_name);
    free(exact);
    cd_context_destroy(ctx);
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_device_name(E, NULL, 10, NULL));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_device_name(E, buf, 0, NULL));
    CHECK(cd_device_name(NULL, buf, sizeof buf, NULL) == CD_ERR_ARGUMENT);
    if (opencl_available()) {
        cd_context_options_init(&o);
        o.device_index = 1000;
        CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
        CHECK(cd_device_name(ctx, buf, sizeof buf, NULL) == CD_ERR_DEVICE);
        CHECK(cd_last_error(ctx)[0] != 0 && strstr(cd_last_error(ctx), "1000"));
        cd_context_destroy(ctx);
    }
    CHECK(capture_end(&cap) == 0);
}

/* ------------------------------------------------------------------ */
/* cages                                                                */

static void test_cage_errors(void)
{
    capture cap;
    capture_begin(&cap, "cage");
    test_mesh m = geom_icosphere(1);
    size_t vb = sizeof(double) * 3 * (size_t)m.nv, tb = sizeof(int32_t) * 3 * (size_t)m.nt;
    double *v = malloc(vb + 3 * sizeof(double));
    int32_t *t = malloc(tb + 3 * sizeof(int32_t));
    cd_cage *cage = NULL;
#define RESET() (memcpy(v, m.v, vb), memcpy(t, m.t, tb))
    RESET();
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_cage_create(E, v, m.nv, t, m.nt, NULL, NULL));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_cage_create(E, NULL, m.nv, t, m.nt, &cage, NULL));
    CHECK(cage == NULL);
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_cage_create(E, v, m.nv, NULL, m.nt, &cage, NULL));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, 3, t, m.nt, &cage, NULL));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, -5, t, m.nt, &cage, NULL));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, 2, &cage, NULL));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, -1, &cage, NULL));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, m.nt - 1, &cage, NULL)); /* open */
    v[7] = NAN;
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, m.nt, &cage, NULL));
    v[7] = INFINITY;
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, m.nt, &cage, NULL));
    RESET();
    t[5] = m.nv;
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, m.nt, &cage, NULL));
    t[5] = -1;
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, m.nt, &cage, NULL));
    RESET();
    t[4] = t[3]; /* repeated vertex */
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, m.nt, &cage, NULL));
    RESET();
    {
        int32_t s = t[3];
        t[3] = t[4];
        t[4] = s;
    } /* one triangle flipped */
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, m.nt, &cage, NULL));
    RESET();
    memcpy(t + 3, t, 3 * sizeof(int32_t)); /* duplicate triangle */
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, m.nt, &cage, NULL));
    RESET();
    v[3 * m.nv] = 5, v[3 * m.nv + 1] = 5, v[3 * m.nv + 2] = 5; /* unused extra vertex */
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv + 1, t, m.nt, &cage, NULL));
    RESET();
    for (int i = 0; i < 3 * m.nv; i++) v[i] = 1.5; /* no extent */
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, m.nt, &cage, NULL));
    RESET();
    memcpy(v + 3 * t[0], v + 3 * t[1], 3 * sizeof(double)); /* zero-area triangles */
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t, m.nt, &cage, NULL));
    RESET();
    { /* a fourth triangle on an edge: not edge-manifold */
        int32_t *t2 = malloc(tb + 3 * sizeof(int32_t));
        memcpy(t2, t, tb);
        int32_t opp = -1;
        for (int32_t i = 0; i < m.nv && opp < 0; i++)
            if (i != t[0] && i != t[1] && i != t[2]) opp = i;
        t2[3 * m.nt] = t[0], t2[3 * m.nt + 1] = t[1], t2[3 * m.nt + 2] = opp;
        EXPECT_FAIL(REF, CD_ERR_INPUT, cd_cage_create(E, v, m.nv, t2, m.nt + 1, &cage, NULL));
        free(t2);
    }
    CHECK(cage == NULL);
    /* an inward cage is flipped, and the warning goes to the log callback only */
    RESET();
    for (int32_t i = 0; i < m.nt; i++) {
        int32_t s = t[3 * i + 1];
        t[3 * i + 1] = t[3 * i + 2];
        t[3 * i + 2] = s;
    }
    int logged = 0;
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = REF;
    o.log = log_collect;
    o.log_user = &logged;
    cd_context *ctx;
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
    cd_cage_report rep;
    memset(&rep, 0, sizeof rep); /* a report without its struct_size is refused, and nothing is made */
    CHECK(cd_cage_create(ctx, v, m.nv, t, m.nt, &cage, &rep) == CD_ERR_ARGUMENT && cage == NULL);
    CHECK(strstr(cd_last_error(ctx), "struct_size") != NULL);
    rep.struct_size = sizeof rep + 8; /* from a newer header */
    CHECK(cd_cage_create(ctx, v, m.nv, t, m.nt, &cage, &rep) == CD_ERR_ARGUMENT && cage == NULL);
    rep.struct_size = sizeof rep;
    CHECK(cd_cage_create(ctx, v, m.nv, t, m.nt, &cage, &rep) == CD_OK);
    CHECK(rep.flipped == 1 && rep.volume > 0 && rep.diagonal > 0 && rep.min_edge > 0);
    CHECK(logged >= 1);
    /* the cage copied its input */
    memset(v, 0, vb);
    memset(t, 0, tb);
    CHECK(cd_cage_vertex_count(cage) == m.nv && cd_cage_triangle_count(cage) == m.nt);
    CHECK(memcmp(cd_cage_vertices(cage), m.v, vb) == 0);
    CHECK(cd_cage_triangles(cage)[1] == m.t[1] && cd_cage_triangles(cage)[2] == m.t[2]);
    /* winding */
    double pts[6] = {0, 0, 0, 3, 0, 0}, w[2];
    int64_t outside = -1;
    CHECK(cd_cage_winding(ctx, cage, pts, 2, w, &outside) == CD_OK);
    CHECK(outside == 1 && w[0] > 0.99 && fabs(w[1]) < 0.01);
    CHECK(cd_cage_winding(ctx, cage, pts, 2, NULL, NULL) == CD_OK);
    CHECK(cd_cage_winding(ctx, cage, NULL, 0, NULL, &outside) == CD_OK && outside == 0);
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_cage_winding(E, NULL, pts, 2, w, &outside));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_cage_winding(E, cage, NULL, 2, w, &outside));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_cage_winding(E, cage, pts, -1, w, &outside));
    CHECK(cd_cage_winding(NULL, cage, pts, 2, w, &outside) == CD_ERR_ARGUMENT);
    /* getters on NULL */
    CHECK(cd_cage_vertex_count(NULL) == 0 && cd_cage_triangle_count(NULL) == 0);
    CHECK(cd_cage_vertices(NULL) == NULL && cd_cage_triangles(NULL) == NULL);
    cd_cage_destroy(cage);
    cd_cage_destroy(NULL);
    cd_context_destroy(ctx);
    free(v);
    free(t);
    geom_free(&m);
#undef RESET
    CHECK(capture_end(&cap) == 0);
}

/* ------------------------------------------------------------------ */
/* bindings                                                             */

static void test_binding_errors(void)
{
    capture cap;
    capture_begin(&cap, "binding");
    test_mesh m = geom_icosphere(1);
    cd_context *ctx = new_context(REF, CD_PRECISION_DOUBLE);
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    const int n = 21;
    double *p = points_in_ball(n, 0.7, 3);
    float pf[3] = {0, 0, 0};
    cd_binding *b = (cd_binding *)p; /* overwritten with NULL on failure */
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_bind(E, cage, p, n, NULL));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_bind(E, NULL, p, n, &b));
    CHECK(b == NULL);
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_bind(E, cage, NULL, n, &b));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_bind(E, cage, p, 0, &b));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_bind(E, cage, p, -4, &b));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_bind(E, cage, p, (int64_t)1 << 40, &b));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_bind_f(E, cage, NULL, 1, &b));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_bind_f(E, NULL, pf, 1, &b));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_bind_f(E, cage, pf, 1, NULL));
    EXPECT_FAIL(OCL, CD_ERR_ARGUMENT, cd_bind(E, cage, p, 0, &b));
    CHECK(cd_bind(NULL, cage, p, n, &b) == CD_ERR_ARGUMENT && b == NULL);
    p[4] = NAN;
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_bind(E, cage, p, n, &b));
    p[4] = 0.1;
    pf[1] = INFINITY;
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_bind_f(E, cage, pf, 1, &b));
    CHECK(b == NULL);
    { /* a memory limit below the weights: refused with the bytes needed */
        cd_context_options o;
        cd_context_options_init(&o);
        o.backend = REF;
        o.memory_limit = 1000;
        cd_context *small;
        CHECK(cd_context_create(&o, &small, NULL, 0) == CD_OK);
        CHECK(cd_bind(small, cage, p, n, &b) == CD_ERR_MEMORY && b == NULL);
        CHECK(strstr(cd_last_error(small), "GiB") != NULL);
        cd_context_destroy(small);
    }
    { /* cancellation from the progress callback, both backends */
        for (int be = 0; be < 2; be++) {
            if (be == 1 && !opencl_available()) break;
            int calls = 0;
            cd_context_options o;
            cd_context_options_init(&o);
            o.backend = be ? OCL : REF;
            o.progress = cancel_now;
            o.progress_user = &calls;
            cd_context *c;
            CHECK(cd_context_create(&o, &c, NULL, 0) == CD_OK);
            CHECK(cd_bind(c, cage, p, n, &b) == CD_ERR_CANCELLED && b == NULL);
            CHECK(calls >= 1 && cd_last_error(c)[0]);
            cd_context_destroy(c);
        }
    }
    CHECK(cd_bind(ctx, cage, p, n, &b) == CD_OK);
    /* the binding copied the points */
    double keep = p[0];
    p[0] = 99;
    CHECK(cd_binding_rest_points(b)[0] == keep);
    p[0] = keep;
    /* queries */
    CHECK(cd_binding_point_count(b) == n && cd_binding_cage_vertex_count(b) == m.nv);
    CHECK(cd_binding_cage_triangle_count(b) == m.nt && cd_binding_precision(b) == CD_PRECISION_DOUBLE);
    CHECK(cd_binding_rest_cage(b) && cd_binding_cage_triangles(b));
    CHECK(cd_binding_bytes(n, m.nv, CD_PRECISION_DOUBLE) >= (uint64_t)n * (uint64_t)m.nv * 8);
    CHECK(cd_binding_bytes(n, m.nv, CD_PRECISION_SINGLE) >= (uint64_t)n * (uint64_t)m.nv * 4);
    CHECK(cd_binding_bytes(-1, m.nv, CD_PRECISION_SINGLE) == 0);
    CHECK(cd_binding_point_count(NULL) == 0 && cd_binding_cage_vertex_count(NULL) == 0);
    CHECK(cd_binding_cage_triangle_count(NULL) == 0);
    CHECK(cd_binding_rest_cage(NULL) == NULL && cd_binding_cage_triangles(NULL) == NULL);
    CHECK(cd_binding_rest_points(NULL) == NULL);
    int64_t tc = -1;
    CHECK(cd_binding_triangles(b, &tc) == NULL && tc == 0);
    CHECK(cd_binding_triangles(NULL, &tc) == NULL && tc == 0);
    CHECK(cd_binding_triangles(NULL, NULL) == NULL);
    /* weights rows: too small a row is refused; rows sum to 1 */
    double *row = malloc(sizeof(double) * (size_t)m.nv);
    CHECK(cd_binding_weights(NULL, b, 0, row, (size_t)m.nv) == CD_OK);
    double sum = 0;
    for (int i = 0; i < m.nv; i++) sum += row[i];
    CHECK_NEAR(sum, 1, 1e-12);
    double *short_row = malloc(sizeof(double) * (size_t)(m.nv - 1));
    CHECK(cd_binding_weights(NULL, b, 0, short_row, (size_t)m.nv - 1) == CD_ERR_ARGUMENT);
    CHECK(cd_binding_weights(NULL, b, -1, row, (size_t)m.nv) == CD_ERR_ARGUMENT);
    CHECK(cd_binding_weights(NULL, b, n, row, (size_t)m.nv) == CD_ERR_ARGUMENT);
    CHECK(cd_binding_weights(NULL, b, 0, NULL, (size_t)m.nv) == CD_ERR_ARGUMENT);
    CHECK(cd_binding_weights(NULL, NULL, 0, row, (size_t)m.nv) == CD_ERR_ARGUMENT);
    free(short_row);
    /* model triangles */
    int32_t tris[6] = {0, 1, 2, 3, 4, 5};
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_set_triangles(E, NULL, tris, 2));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_set_triangles(E, b, NULL, 2));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_set_triangles(E, b, tris, -1));
    tris[4] = n;
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_set_triangles(E, b, tris, 2));
    tris[4] = -1;
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_set_triangles(E, b, tris, 2));
    tris[4] = 4;
    CHECK(cd_binding_set_triangles(ctx, b, tris, 2) == CD_OK);
    tris[0] = 7;
    CHECK(cd_binding_triangles(b, &tc) != NULL && tc == 2 && cd_binding_triangles(b, NULL)[0] == 0);
    /* deformed-cage checks */
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_check_cage(E, NULL, m.v, m.nv, m.t, m.nt));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_check_cage(E, b, NULL, m.nv, m.t, m.nt));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_check_cage(E, b, m.v, m.nv - 1, NULL, 0));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_check_cage(E, b, m.v, m.nv, m.t, m.nt - 1));
    {
        int32_t *t2 = malloc(sizeof(int32_t) * 3 * (size_t)m.nt);
        memcpy(t2, m.t, sizeof(int32_t) * 3 * (size_t)m.nt);
        t2[3 * 5] = t2[3 * 6];
        EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_check_cage(E, b, m.v, m.nv, t2, m.nt));
        free(t2);
    }
    double *dc = malloc(sizeof(double) * 3 * (size_t)m.nv);
    memcpy(dc, m.v, sizeof(double) * 3 * (size_t)m.nv);
    dc[5] = INFINITY;
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_check_cage(E, b, dc, m.nv, m.t, m.nt));
    CHECK(cd_binding_check_cage(ctx, b, m.v, m.nv, m.t, m.nt) == CD_OK);
    /* evaluation: NULLs, an output one value too small, a non-finite cage */
    double *out = malloc(sizeof(double) * 3 * (size_t)n);
    double *out_short = malloc(sizeof(double) * (3 * (size_t)n - 1));
    float *outf = malloc(sizeof(float) * 3 * (size_t)n);
    for (int be = 0; be < 2; be++) {
        cd_backend B = be ? OCL : REF;
        if (be == 1 && !opencl_available()) break;
        EXPECT_FAIL(B, CD_ERR_ARGUMENT, cd_evaluate(E, NULL, m.v, CAGE_LEN(NULL), out, 3 * (size_t)n));
        EXPECT_FAIL(B, CD_ERR_ARGUMENT, cd_evaluate(E, b, NULL, CAGE_LEN(b), out, 3 * (size_t)n));
        EXPECT_FAIL(B, CD_ERR_ARGUMENT, cd_evaluate(E, b, m.v, CAGE_LEN(b), NULL, 3 * (size_t)n));
        EXPECT_FAIL(B, CD_ERR_ARGUMENT, cd_evaluate(E, b, m.v, CAGE_LEN(b), out_short, 3 * (size_t)n - 1));
        EXPECT_FAIL(B, CD_ERR_ARGUMENT, cd_evaluate(E, b, m.v, CAGE_LEN(b), out, 0));
        EXPECT_FAIL(B, CD_ERR_ARGUMENT, cd_evaluate_f(E, b, m.v, CAGE_LEN(b), NULL, 3 * (size_t)n));
        EXPECT_FAIL(B, CD_ERR_ARGUMENT, cd_evaluate_f(E, b, m.v, CAGE_LEN(b), outf, 3 * (size_t)n - 1));
        EXPECT_FAIL(B, CD_ERR_INPUT, cd_evaluate(E, b, dc, CAGE_LEN(b), out, 3 * (size_t)n));
        EXPECT_FAIL(B, CD_ERR_INPUT, cd_evaluate_f(E, b, dc, CAGE_LEN(b), outf, 3 * (size_t)n));
        CHECK(cd_evaluate(NULL, b, m.v, CAGE_LEN(b), out, 3 * (size_t)n) == CD_ERR_ARGUMENT);
        {
            float *batch = malloc(sizeof(float) * 6 * (size_t)n);
            double *cages = malloc(sizeof(double) * 6 * (size_t)m.nv);
            memcpy(cages, m.v, sizeof(double) * 3 * (size_t)m.nv);
            memcpy(cages + 3 * m.nv, m.v, sizeof(double) * 3 * (size_t)m.nv);
            EXPECT_FAIL(B, CD_ERR_ARGUMENT,
                        cd_evaluate_batch(E, NULL, 2, cages, (size_t)2 * CAGE_LEN(NULL), batch, 6 * (size_t)n));
            EXPECT_FAIL(B, CD_ERR_ARGUMENT,
                        cd_evaluate_batch(E, b, 2, NULL, (size_t)2 * CAGE_LEN(b), batch, 6 * (size_t)n));
            EXPECT_FAIL(B, CD_ERR_ARGUMENT,
                        cd_evaluate_batch(E, b, 2, cages, (size_t)2 * CAGE_LEN(b), NULL, 6 * (size_t)n));
            EXPECT_FAIL(B, CD_ERR_ARGUMENT,
                        cd_evaluate_batch(E, b, 2, cages, (size_t)2 * CAGE_LEN(b), batch, 6 * (size_t)n - 1));
            EXPECT_FAIL(B, CD_ERR_ARGUMENT,
                        cd_evaluate_batch(E, b, -1, cages, (size_t)1 * CAGE_LEN(b), batch, 6 * (size_t)n));
            cages[3 * m.nv + 4] = NAN;
            EXPECT_FAIL(B, CD_ERR_INPUT,
                        cd_evaluate_batch(E, b, 2, cages, (size_t)2 * CAGE_LEN(b), batch, 6 * (size_t)n));
            free(batch);
            free(cages);
        }
    }
    /* the rest cage reproduces the points (into the caller's float and double buffers) */
    CHECK(cd_evaluate(ctx, b, m.v, CAGE_LEN(b), out, 3 * (size_t)n) == CD_OK);
    CHECK(cd_evaluate_f(ctx, b, m.v, CAGE_LEN(b), outf, 3 * (size_t)n) == CD_OK);
    double err = 0, errf = 0;
    for (int i = 0; i < 3 * n; i++) {
        err = fmax(err, fabs(out[i] - p[i]));
        errf = fmax(errf, fabs(outf[i] - p[i]));
    }
    CHECK(err < 1e-12);
    CHECK(errf < 1e-6);
    free(out);
    free(out_short);
    free(outf);
    free(dc);
    free(row);
    cd_binding_destroy(b);
    cd_binding_destroy(NULL);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    free(p);
    geom_free(&m);
    CHECK(capture_end(&cap) == 0);
}

/* Float points and double points bind alike; float weights. */
static void test_bind_float_points(void)
{
    test_mesh m = geom_icosphere(1);
    cd_context *ctx = new_context(REF, CD_PRECISION_SINGLE);
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    const int n = 40;
    double *p = points_in_ball(n, 0.8, 11);
    float *pf = malloc(sizeof(float) * 3 * n);
    for (int i = 0; i < 3 * n; i++) {
        pf[i] = (float)p[i];
        p[i] = (double)pf[i];
    }
    cd_binding *a, *b;
    CHECK(cd_bind(ctx, cage, p, n, &a) == CD_OK);
    CHECK(cd_bind_f(ctx, cage, pf, n, &b) == CD_OK);
    CHECK(cd_binding_precision(b) == CD_PRECISION_SINGLE);
    uint64_t size = cd_binding_serialized_size(a);
    CHECK(size == cd_binding_serialized_size(b) && size > 64);
    void *ba = malloc(size), *bb = malloc(size);
    CHECK(cd_binding_serialize(ctx, a, ba, size) == CD_OK);
    CHECK(cd_binding_serialize(ctx, b, bb, size) == CD_OK);
    CHECK(memcmp(ba, bb, size) == 0);
    free(ba);
    free(bb);
    cd_binding_destroy(a);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    free(p);
    free(pf);
    geom_free(&m);
}

/* ------------------------------------------------------------------ */
/* bind files                                                           */

static void test_bindfile_errors(void)
{
    capture cap;
    capture_begin(&cap, "bindfile");
    test_mesh m = geom_icosphere(1);
    cd_context *ctx = new_context(REF, CD_PRECISION_SINGLE);
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double *p = points_in_ball(17, 0.6, 5);
    cd_binding *b, *c = (cd_binding *)p;
    CHECK(cd_bind(ctx, cage, p, 17, &b) == CD_OK);
    /* size query, then serialize into exactly that many bytes */
    uint64_t size = cd_binding_serialized_size(b);
    CHECK(cd_binding_serialized_size(NULL) == 0);
    unsigned char *buf = malloc((size_t)size + 16);
    memset(buf, 0xAB, (size_t)size + 16);
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_serialize(E, b, buf, (size_t)size - 1));
    CHECK(buf[0] == 0xAB && buf[size - 1] == 0xAB && buf[size] == 0xAB); /* nothing written */
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_serialize(E, b, buf, 0));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_serialize(E, NULL, buf, (size_t)size));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_serialize(E, b, NULL, (size_t)size));
    CHECK(cd_binding_serialize(ctx, b, buf, (size_t)size + 16) == CD_OK);
    CHECK(buf[size] == 0xAB);
    CHECK(cd_binding_serialize(ctx, b, buf, (size_t)size) == CD_OK);
    /* deserialize: NULLs, short, trailing, corrupted, foreign version, garbage */
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_deserialize(E, buf, (size_t)size, NULL));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_deserialize(E, NULL, (size_t)size, &c));
    CHECK(c == NULL);
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_deserialize(E, buf, 0, &c));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_deserialize(E, buf, 5, &c));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_deserialize(E, buf, 63, &c));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_deserialize(E, buf, (size_t)size - 1, &c));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_deserialize(E, buf, (size_t)size + 8, &c));
    unsigned char *bad = malloc((size_t)size);
    memcpy(bad, buf, (size_t)size);
    bad[size / 2] ^= 0x40;
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_deserialize(E, bad, (size_t)size, &c));
    memcpy(bad, buf, (size_t)size);
    bad[8] = 9; /* version */
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_deserialize(E, bad, (size_t)size, &c));
    memcpy(bad, buf, (size_t)size);
    bad[16] = 0xFF, bad[17] = 0xFF; /* point count no longer matches the payload */
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_deserialize(E, bad, (size_t)size, &c));
    memset(bad, 'x', (size_t)size);
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_deserialize(E, bad, (size_t)size, &c));
    CHECK(c == NULL);
    /* the same through files */
    const char *good = tmp_path("good.cgb"), *trunc = tmp_path("trunc.cgb"), *junk = tmp_path("junk.cgb");
    CHECK(cd_binding_save(ctx, b, good) == CD_OK);
    write_file(trunc, buf, (size_t)size - 9);
    write_file(junk, "v 0 0 0\n", 8);
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_save(E, NULL, good));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_save(E, b, NULL));
    EXPECT_FAIL(REF, CD_ERR_IO, cd_binding_save(E, b, tmp_path("no/such/dir/x.cgb")));
    EXPECT_FAIL(REF, CD_ERR_IO, cd_binding_save(E, b, test_tmpdir())); /* a directory */
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_load(E, good, NULL));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_binding_load(E, NULL, &c));
    EXPECT_FAIL(REF, CD_ERR_IO, cd_binding_load(E, tmp_path("missing.cgb"), &c));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_load(E, trunc, &c));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_binding_load(E, junk, &c));
    CHECK(c == NULL);
    /* round trips: file and buffer agree byte for byte */
    {
        unsigned char *file = malloc((size_t)size + 1);
        FILE *f = fopen(good, "rb");
        CHECK(f && fread(file, 1, (size_t)size + 1, f) == (size_t)size);
        if (f) fclose(f);
        CHECK(memcmp(file, buf, (size_t)size) == 0);
        free(file);
    }
    CHECK(cd_binding_load(ctx, good, &c) == CD_OK);
    unsigned char *again = malloc((size_t)size);
    CHECK(c && cd_binding_serialized_size(c) == size);
    CHECK(cd_binding_serialize(ctx, c, again, (size_t)size) == CD_OK);
    CHECK(memcmp(again, buf, (size_t)size) == 0);
    cd_binding_destroy(c);
    CHECK(cd_binding_deserialize(ctx, buf, (size_t)size, &c) == CD_OK);
    CHECK(cd_binding_serialize(ctx, c, again, (size_t)size) == CD_OK);
    CHECK(memcmp(again, buf, (size_t)size) == 0);
    cd_binding_destroy(c);
    free(again);
    free(bad);
    free(buf);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    free(p);
    geom_free(&m);
    CHECK(capture_end(&cap) == 0);
}

/* ------------------------------------------------------------------ */
/* cage solver                                                          */

static void test_solver_errors(void)
{
    capture cap;
    capture_begin(&cap, "solver");
    test_mesh m = geom_icosphere(1);
    cd_context *ctx = new_context(REF, CD_PRECISION_SINGLE);
    cd_cage *cage;
    CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    int32_t h[3] = {0, 5, 9};
    cd_solver *s = (cd_solver *)h;
    cd_solver_options o;
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, cage, h, 3, NULL, NULL));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, NULL, h, 3, NULL, &s));
    CHECK(s == NULL);
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, cage, NULL, 3, NULL, &s));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, cage, h, 0, NULL, &s));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, cage, h, -2, NULL, &s));
    int32_t out_of_range[2] = {0, m.nv}, negative[2] = {-1, 3}, repeated[3] = {4, 2, 4};
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_solver_create(E, cage, out_of_range, 2, NULL, &s));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_solver_create(E, cage, negative, 2, NULL, &s));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_solver_create(E, cage, repeated, 3, NULL, &s));
    cd_solver_options_init(&o);
    o.method = (cd_method)5;
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, cage, h, 3, &o, &s));
    cd_solver_options_init(&o);
    o.laplacian = (cd_laplacian)5;
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, cage, h, 3, &o, &s));
    cd_solver_options_init(&o);
    o.weight = 0;
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, cage, h, 3, &o, &s));
    o.weight = NAN;
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, cage, h, 3, &o, &s));
    cd_solver_options_init(&o);
    o.exact = 2;
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, cage, h, 3, &o, &s));
    cd_solver_options_init(&o);
    o.arap_iterations = -1;
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, cage, h, 3, &o, &s));
    cd_solver_options_init(&o);
    o.arap_tolerance = -1;
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_create(E, cage, h, 3, &o, &s));
    CHECK(s == NULL);
    { /* two separate cubes, handles on one only: singular */
        test_mesh q = geom_cube();
        double v2[48];
        int32_t t2[72];
        for (int i = 0; i < 24; i++) v2[i] = q.v[i], v2[24 + i] = q.v[i] + (i % 3 == 0 ? 5 : 0);
        for (int i = 0; i < 36; i++) t2[i] = q.t[i], t2[36 + i] = q.t[i] + 8;
        cd_cage *two;
        CHECK(cd_cage_create(ctx, v2, 16, t2, 24, &two, NULL) == CD_OK);
        int32_t first[2] = {0, 7};
        EXPECT_FAIL(REF, CD_ERR_INPUT, cd_solver_create(E, two, first, 2, NULL, &s));
        CHECK(s == NULL);
        cd_cage_destroy(two);
        geom_free(&q);
    }
    CHECK(cd_solver_create(ctx, cage, h, 3, NULL, &s) == CD_OK);
    double targets[9] = {0, 0, 0, 1, 1, 1, 2, 2, 2};
    double *out = malloc(sizeof(double) * 3 * (size_t)m.nv);
    double *out_short = malloc(sizeof(double) * (3 * (size_t)m.nv - 1));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_solve(E, NULL, targets, TARGETS_LEN(NULL), out, 3 * (size_t)m.nv));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_solve(E, s, NULL, TARGETS_LEN(s), out, 3 * (size_t)m.nv));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_solve(E, s, targets, TARGETS_LEN(s), NULL, 3 * (size_t)m.nv));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_solve(E, s, targets, TARGETS_LEN(s), out_short, 3 * (size_t)m.nv - 1));
    targets[4] = INFINITY;
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_solver_solve(E, s, targets, TARGETS_LEN(s), out, 3 * (size_t)m.nv));
    targets[4] = 1;
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_set_handles(E, NULL, h, 3));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_set_handles(E, s, NULL, 3));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_solver_set_handles(E, s, h, 0));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_solver_set_handles(E, s, repeated, 3));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_solver_set_handles(E, s, out_of_range, 2));
    /* a failed set_handles leaves the solver usable with its old handles */
    CHECK(cd_solver_solve(ctx, s, targets, TARGETS_LEN(s), out, 3 * (size_t)m.nv) == CD_OK);
    for (int k = 0; k < 3; k++) CHECK(isfinite(out[3 * h[k]]) && isfinite(out[3 * h[k] + 2]));
    CHECK(cd_solver_factorization_count(s) >= 1 && cd_solver_analysis_count(s) >= 1);
    CHECK(cd_solver_factorization_count(NULL) == 0 && cd_solver_analysis_count(NULL) == 0);
    CHECK(cd_solver_last_iterations(NULL) == 0);
    cd_solver_destroy(s);
    cd_solver_destroy(NULL);
    free(out);
    free(out_short);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
    CHECK(capture_end(&cap) == 0);
}

/* ------------------------------------------------------------------ */
/* meshes                                                               */

static void test_mesh_errors(void)
{
    capture cap;
    capture_begin(&cap, "mesh");
    cd_mesh *mesh = (cd_mesh *)&cap;
    const char *bad = tmp_path("bad.obj"), *ok = tmp_path("ok.obj");
    write_file(bad, "v 0 0 0\nv 1 0 0\nf 1 2 7\n", 24);
    write_file(ok, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", 32);
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_mesh_load_obj(E, ok, NULL));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_mesh_load_obj(E, NULL, &mesh));
    CHECK(mesh == NULL);
    EXPECT_FAIL(REF, CD_ERR_IO, cd_mesh_load_obj(E, tmp_path("missing.obj"), &mesh));
    EXPECT_FAIL(REF, CD_ERR_INPUT, cd_mesh_load_obj(E, bad, &mesh));
    CHECK(mesh == NULL);
    cd_context *ctx = new_context(REF, CD_PRECISION_SINGLE);
    CHECK(cd_mesh_load_obj(ctx, ok, &mesh) == CD_OK);
    CHECK(cd_mesh_vertex_count(mesh) == 3 && cd_mesh_triangle_count(mesh) == 1);
    CHECK(cd_mesh_vertices(mesh) && cd_mesh_triangles(mesh));
    CHECK(cd_mesh_vertex_count(NULL) == 0 && cd_mesh_triangle_count(NULL) == 0);
    CHECK(cd_mesh_vertices(NULL) == NULL && cd_mesh_triangles(NULL) == NULL);
    double pos[9] = {0, 0, 0, 1, 0, 0, 0, NAN, 0};
    int32_t tri[3] = {0, 1, 2};
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_mesh_save_obj(E, NULL, NULL, 0, tmp_path("o.obj")));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_mesh_save_obj(E, mesh, NULL, 0, NULL));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_mesh_save_obj(E, mesh, pos, MESH_LEN(mesh), tmp_path("o.obj")));
    EXPECT_FAIL(REF, CD_ERR_IO, cd_mesh_save_obj(E, mesh, NULL, 0, tmp_path("no/dir/o.obj")));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_write_obj(E, NULL, pos, 3, tri, 1));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_write_obj(E, tmp_path("w.obj"), NULL, 3, tri, 1));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_write_obj(E, tmp_path("w.obj"), pos, 3, NULL, 1));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_write_obj(E, tmp_path("w.obj"), pos, -1, tri, 1));
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_write_obj(E, tmp_path("w.obj"), pos, 3, tri, 1)); /* NaN */
    pos[7] = 1;
    tri[2] = 3;
    EXPECT_FAIL(REF, CD_ERR_ARGUMENT, cd_write_obj(E, tmp_path("w.obj"), pos, 3, tri, 1));
    tri[2] = 2;
    EXPECT_FAIL(REF, CD_ERR_IO, cd_write_obj(E, tmp_path("no/dir/w.obj"), pos, 3, tri, 1));
    CHECK(access(tmp_path("w.obj"), F_OK) != 0 && access(tmp_path("o.obj"), F_OK) != 0);
    CHECK(cd_write_obj(ctx, tmp_path("w.obj"), pos, 3, tri, 1) == CD_OK);
    CHECK(cd_mesh_save_obj(ctx, mesh, pos, MESH_LEN(mesh), tmp_path("o.obj")) == CD_OK);
    cd_mesh_destroy(mesh);
    cd_mesh_destroy(NULL);
    cd_context_destroy(ctx);
    CHECK(capture_end(&cap) == 0);
}

/* NULL context where the call has other valid arguments: a status, no crash. */
static void test_null_context(void)
{
    capture cap;
    capture_begin(&cap, "nullctx");
    test_mesh m = geom_cube();
    cd_cage *cage = NULL;
    cd_status st = cd_cage_create(NULL, m.v, m.nv, m.t, m.nt, &cage, NULL);
    CHECK(st == CD_OK || st == CD_ERR_ARGUMENT);
    CHECK((st == CD_OK) == (cage != NULL));
    cd_context *ctx = new_context(REF, CD_PRECISION_SINGLE);
    if (!cage) CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double pt[3] = {0.1, 0.2, 0.3}, out[3];
    cd_binding *b = NULL, *c = NULL;
    CHECK(cd_bind(ctx, cage, pt, 1, &b) == CD_OK);
    CHECK(cd_bind_f(NULL, cage, (const float[]){0, 0, 0}, 1, &c) == CD_ERR_ARGUMENT && c == NULL);
    CHECK(cd_evaluate_f(NULL, b, m.v, CAGE_LEN(b), (float[3]){0}, 3) == CD_ERR_ARGUMENT);
    st = cd_binding_check_cage(NULL, b, m.v, m.nv, m.t, m.nt);
    CHECK(st == CD_OK || st == CD_ERR_ARGUMENT);
    CHECK(cd_binding_check_cage(NULL, b, m.v, 3, NULL, 0) != CD_OK);
    CHECK(cd_binding_set_triangles(NULL, b, NULL, -1) != CD_OK);
    CHECK(cd_binding_save(NULL, b, tmp_path("no/dir/x.cgb")) != CD_OK);
    CHECK(cd_binding_load(NULL, tmp_path("missing.cgb"), &c) != CD_OK && c == NULL);
    CHECK(cd_binding_deserialize(NULL, "junk", 4, &c) != CD_OK && c == NULL);
    CHECK(cd_binding_serialize(NULL, b, out, 3) != CD_OK);
    int32_t h = 0;
    cd_solver *s = NULL;
    st = cd_solver_create(NULL, cage, &h, 1, NULL, &s);
    CHECK(st == CD_OK || st == CD_ERR_ARGUMENT);
    if (s) CHECK(cd_solver_solve(NULL, s, pt, TARGETS_LEN(s), out, 3) != CD_OK); /* output too small */
    CHECK(cd_solver_set_handles(NULL, s, NULL, 0) != CD_OK);
    cd_solver_destroy(s);
    CHECK(cd_solver_create(NULL, cage, &h, 0, NULL, &s) != CD_OK && s == NULL);
    cd_mesh *mesh = NULL;
    CHECK(cd_mesh_load_obj(NULL, tmp_path("missing.obj"), &mesh) != CD_OK && mesh == NULL);
    CHECK(cd_mesh_save_obj(NULL, NULL, NULL, 0, tmp_path("x.obj")) != CD_OK);
    CHECK(cd_write_obj(NULL, tmp_path("no/dir/x.obj"), m.v, m.nv, m.t, m.nt) != CD_OK);
    CHECK(cd_evaluate_batch(NULL, b, 1, m.v, (size_t)1 * CAGE_LEN(b), (float[3]){0}, 3) != CD_OK);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&m);
    CHECK(capture_end(&cap) == 0);
}

/* ------------------------------------------------------------------ */
/* threads                                                              */

typedef struct job {
    cd_backend backend;
    cd_precision precision;
    const test_mesh *cage;
    const double *points;
    int n;
    const double *deformed;
    /* results */
    cd_status status;
    char message[256];
    unsigned char *serialized;
    uint64_t size;
    double *evaluated;
    double *solved; /* cage from the solver, cage vertex count x 3 */
} job;

/* Everything from one context: create, cage, bind, evaluate, serialize,
 * cage solver. */
static void *run_job(void *arg)
{
    job *j = arg;
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = j->backend;
    o.precision = j->precision;
    cd_context *ctx = NULL;
    cd_cage *cage = NULL;
    cd_binding *b = NULL;
    cd_solver *solver = NULL;
    j->serialized = NULL;
    j->evaluated = malloc(sizeof(double) * 3 * (size_t)j->n);
    j->solved = malloc(sizeof(double) * 3 * (size_t)j->cage->nv);
    j->status = cd_context_create(&o, &ctx, j->message, sizeof j->message);
    if (j->status == CD_OK)
        j->status = cd_cage_create(ctx, j->cage->v, j->cage->nv, j->cage->t, j->cage->nt, &cage, NULL);
    if (j->status == CD_OK) j->status = cd_bind(ctx, cage, j->points, j->n, &b);
    if (j->status == CD_OK) j->status = cd_evaluate(ctx, b, j->deformed, CAGE_LEN(b), j->evaluated, 3 * (size_t)j->n);
    if (j->status == CD_OK) {
        j->size = cd_binding_serialized_size(b);
        j->serialized = malloc((size_t)j->size);
        j->status = j->serialized ? cd_binding_serialize(ctx, b, j->serialized, (size_t)j->size) : CD_ERR_MEMORY;
    }
    /* and the cage solver (CHOLMOD), ARAP: a few handles on the twisted cage */
    int32_t handles[4] = {0, 3, 7, 11};
    double targets[12];
    for (int k = 0; k < 4; k++) memcpy(targets + 3 * k, j->deformed + 3 * handles[k], sizeof(double) * 3);
    cd_solver_options so;
    cd_solver_options_init(&so);
    so.method = CD_METHOD_ARAP;
    if (j->status == CD_OK) j->status = cd_solver_create(ctx, cage, handles, 4, &so, &solver);
    if (j->status == CD_OK)
        j->status = cd_solver_solve(ctx, solver, targets, TARGETS_LEN(solver), j->solved, 3 * (size_t)j->cage->nv);
    if (j->status != CD_OK && ctx) snprintf(j->message, sizeof j->message, "%s", cd_last_error(ctx));
    cd_solver_destroy(solver);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    return NULL;
}

static void job_free(job *j)
{
    free(j->serialized);
    free(j->evaluated);
    free(j->solved);
    j->serialized = NULL;
    j->evaluated = NULL;
    j->solved = NULL;
}

static int same_results(const job *a, const job *b)
{
    return a->status == CD_OK && b->status == CD_OK && a->size == b->size &&
           memcmp(a->serialized, b->serialized, (size_t)a->size) == 0 &&
           memcmp(a->evaluated, b->evaluated, sizeof(double) * 3 * (size_t)a->n) == 0 &&
           memcmp(a->solved, b->solved, sizeof(double) * 3 * (size_t)a->cage->nv) == 0;
}

static void threads_case(cd_backend backend, cd_precision precision)
{
    test_mesh cage = geom_icosphere(2);
    double *deformed = malloc(sizeof(double) * 3 * (size_t)cage.nv);
    twist(cage.v, cage.nv, 0.7, deformed);
    const int na = backend == REF ? 300 : 3000, nb = backend == REF ? 250 : 2500;
    double *pa = points_in_ball(na, 0.9, 21), *pb = points_in_ball(nb, 0.95, 22);
    /* a few points exactly on the cage take the careful host path */
    memcpy(pa, cage.v, sizeof(double) * 3 * 5);
    job seq[2] = {{backend, precision, &cage, pa, na, deformed, 0, "", NULL, 0, NULL, NULL},
                  {backend, precision, &cage, pb, nb, deformed, 0, "", NULL, 0, NULL, NULL}};
    run_job(&seq[0]);
    run_job(&seq[1]);
    for (int k = 0; k < 2; k++) {
        if (seq[k].status != CD_OK) fprintf(stderr, "    sequential job %d: %s\n", k, seq[k].message);
        CHECK(seq[k].status == CD_OK);
    }
    for (int round = 0; round < 3; round++) {
        job par[2] = {seq[0], seq[1]};
        pthread_t th[2];
        for (int k = 0; k < 2; k++) CHECK(pthread_create(&th[k], NULL, run_job, &par[k]) == 0);
        for (int k = 0; k < 2; k++) pthread_join(th[k], NULL);
        for (int k = 0; k < 2; k++) {
            if (par[k].status != CD_OK) fprintf(stderr, "    thread %d: %s\n", k, par[k].message);
            int same = same_results(&par[k], &seq[k]);
            if (!same) fprintf(stderr, "    round %d: thread %d differs from the sequential run\n", round, k);
            CHECK(same);
            job_free(&par[k]);
        }
    }
    job_free(&seq[0]);
    job_free(&seq[1]);
    free(pa);
    free(pb);
    free(deformed);
    geom_free(&cage);
}

static void test_threads_reference(void) { threads_case(REF, CD_PRECISION_DOUBLE); }

static void test_threads_opencl(void)
{
    if (!opencl_available()) {
        test_skip("no OpenCL device");
        return;
    }
    threads_case(OCL, CD_PRECISION_SINGLE);
}

typedef struct {
    cd_backend backend;
    const cd_cage *cage;
    const double *points;
    const cd_binding *binding;
    const double *deformed;
    double *out;
    size_t cap;
    unsigned char *serialized; /* of a binding made from the shared cage */
    cd_status status;
} eval_job;

static void *run_eval(void *arg)
{
    eval_job *j = arg;
    cd_context *ctx = new_context(j->backend, CD_PRECISION_SINGLE);
    j->status = ctx ? CD_OK : CD_ERR_MEMORY;
    for (int r = 0; r < 5 && j->status == CD_OK; r++)
        j->status = cd_evaluate(ctx, j->binding, j->deformed, CAGE_LEN(j->binding), j->out, j->cap);
    cd_binding *b = NULL;
    if (j->status == CD_OK) j->status = cd_bind(ctx, j->cage, j->points, cd_binding_point_count(j->binding), &b);
    if (j->status == CD_OK) {
        j->serialized = malloc((size_t)cd_binding_serialized_size(b));
        j->status = cd_binding_serialize(ctx, b, j->serialized, (size_t)cd_binding_serialized_size(b));
    }
    cd_binding_destroy(b);
    cd_context_destroy(ctx);
    return NULL;
}

/* One cage and one binding, used by two threads at once (each with its own
 * context): evaluations, and binds from the shared cage. */
static void test_threads_shared_binding(void)
{
    test_mesh cage = geom_icosphere(1);
    double *deformed = malloc(sizeof(double) * 3 * (size_t)cage.nv);
    twist(cage.v, cage.nv, -0.5, deformed);
    const int n = 2000;
    double *p = points_in_ball(n, 0.9, 31);
    for (int be = 0; be < 2; be++) {
        cd_backend B = be ? OCL : REF;
        if (be == 1 && !opencl_available()) break;
        cd_context *ctx = new_context(B, CD_PRECISION_SINGLE);
        cd_cage *c;
        cd_binding *b;
        CHECK(cd_cage_create(ctx, cage.v, cage.nv, cage.t, cage.nt, &c, NULL) == CD_OK);
        CHECK(cd_bind(ctx, c, p, n, &b) == CD_OK);
        double *want = malloc(sizeof(double) * 3 * n);
        CHECK(cd_evaluate(ctx, b, deformed, CAGE_LEN(b), want, 3 * (size_t)n) == CD_OK);
        size_t size = (size_t)cd_binding_serialized_size(b);
        unsigned char *want_bytes = malloc(size);
        CHECK(cd_binding_serialize(ctx, b, want_bytes, size) == CD_OK);
        eval_job j[2];
        pthread_t th[2];
        for (int k = 0; k < 2; k++) {
            j[k] = (eval_job){B, c, p, b, deformed, malloc(sizeof(double) * 3 * n), 3 * (size_t)n, NULL, CD_OK};
            CHECK(pthread_create(&th[k], NULL, run_eval, &j[k]) == 0);
        }
        for (int k = 0; k < 2; k++) {
            pthread_join(th[k], NULL);
            CHECK(j[k].status == CD_OK);
            CHECK(memcmp(j[k].out, want, sizeof(double) * 3 * n) == 0);
            CHECK(j[k].serialized && memcmp(j[k].serialized, want_bytes, size) == 0);
            free(j[k].out);
            free(j[k].serialized);
        }
        free(want);
        free(want_bytes);
        cd_binding_destroy(b);
        cd_cage_destroy(c);
        cd_context_destroy(ctx);
    }
    free(p);
    free(deformed);
    geom_free(&cage);
}

void register_api_tests(void)
{
    test_register("api/version_and_status", test_version_and_status);
    test_register("api/context_errors", test_context_errors);
    test_register("api/cage_errors", test_cage_errors);
    test_register("api/binding_errors", test_binding_errors);
    test_register("api/bind_float_points", test_bind_float_points);
    test_register("api/bindfile_errors", test_bindfile_errors);
    test_register("api/solver_errors", test_solver_errors);
    test_register("api/mesh_errors", test_mesh_errors);
    test_register("api/null_context", test_null_context);
    test_register("api/threads_reference", test_threads_reference);
    test_register("api/threads_opencl", test_threads_opencl);
    test_register("api/threads_shared_binding", test_threads_shared_binding);
}
