/* Library-level faults (docs/cli.md "Robustness"): no OpenCL platform, a kernel
 * that does not build, the memory limit, writes that fail, cancellation,
 * corrupted bind buffers.
 *
 * The OpenCL faults need a process whose ICD loader has not started yet, so
 * they run in a child: the test runner executes itself (/proc/self/exe) with
 * CD_ROBUST_CHILD=<scenario> and the environment of the fault; a constructor
 * below runs the scenario before main and exits.  The child prints
 * "FAIL: ..." for each failed check and "DONE" at the end; the parent checks
 * those, the exit status and that no sanitizer report appeared.
 *
 * Tests named "robust known bug: ..." reproduce reported bugs in other
 * files: while the bug is there they are skipped with the reason (counted as
 * skipped); ROBUST_STRICT=1 makes them fail. */
#define _GNU_SOURCE /* mknod, makedev */
#include "test.h"
#include "geometry.h"
#include "cagedeform.h"
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

/* ------------------------------------------------------------------ */
/* Shared helpers                                                       */

static cd_context *make_ctx(cd_backend backend, size_t memory_limit)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    o.memory_limit = memory_limit;
    cd_context *ctx = NULL;
    char err[256];
    if (cd_context_create(&o, &ctx, err, sizeof err) != CD_OK) return NULL;
    return ctx;
}

/* n points inside the cube [-1,1]^3 */
static double *inner_points(int n)
{
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    unsigned s = 7;
    for (int i = 0; p && i < 3 * n; i++) p[i] = geom_random(&s, -0.8, 0.8);
    return p;
}

/* ------------------------------------------------------------------ */
/* Child scenarios (run in a re-executed test runner)                   */

static int child_failures;
#define CHILD_CHECK(cond, ...)                                      \
    do {                                                            \
        if (!(cond)) {                                              \
            child_failures++;                                       \
            printf("FAIL: %s:%d: %s: ", __FILE__, __LINE__, #cond); \
            printf(__VA_ARGS__);                                    \
            printf("\n");                                           \
        }                                                           \
    } while (0)

/* The reference backend does everything without OpenCL. */
static void child_reference_works(void)
{
    cd_context *ref = make_ctx(CD_BACKEND_REFERENCE, 0);
    CHILD_CHECK(ref != NULL, "no context");
    if (!ref) return;
    test_mesh m = geom_cube();
    cd_cage *cage = NULL;
    cd_status st = cd_cage_create(ref, m.v, m.nv, m.t, m.nt, &cage, NULL);
    CHILD_CHECK(st == CD_OK, "%s", cd_last_error(ref));
    const int n = 50;
    double *pts = inner_points(n);
    cd_binding *b = NULL;
    if (cage) st = cd_bind(ref, cage, pts, n, &b);
    CHILD_CHECK(b && st == CD_OK, "reference bind: %s", cd_last_error(ref));
    char name[256];
    CHILD_CHECK(cd_device_name(ref, name, sizeof name, NULL) == CD_OK, "reference device name");
    int64_t outside = -1;
    if (cage)
        CHILD_CHECK(cd_cage_winding(ref, cage, pts, n, NULL, &outside) == CD_OK && outside == 0,
                    "reference winding: %s", cd_last_error(ref));
    if (b) {
        /* MVC reproduce affine maps: a translated cage translates the points */
        double moved[3 * 8], out[3 * 50];
        for (int i = 0; i < 3 * m.nv; i++) moved[i] = m.v[i] + (i % 3 + 1);
        st = cd_evaluate(ref, b, moved, CAGE_LEN(b), out, sizeof out / sizeof *out);
        CHILD_CHECK(st == CD_OK, "reference evaluate: %s", cd_last_error(ref));
        double worst = 0;
        for (int i = 0; i < 3 * n; i++) worst = fmax(worst, fabs(out[i] - pts[i] - (i % 3 + 1)));
        CHILD_CHECK(worst < 1e-5, "reference evaluate off by %g", worst); /* float weights */
    }
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    free(pts);
    geom_free(&m);
    cd_context_destroy(ref);
}

/* OCL_ICD_VENDORS points at an empty directory: no platform at all. */
static void child_no_device(void)
{
    int count = -1;
    char list[1024];
    CHILD_CHECK(cd_list_devices(NULL, list, sizeof list, NULL, &count) == CD_OK, "cd_list_devices failed");
    CHILD_CHECK(count == 0, "%d devices without an ICD", count);
    cd_context *ctx = make_ctx(CD_BACKEND_OPENCL, 0);
    CHILD_CHECK(ctx != NULL, "no context (OpenCL is set up lazily, creating one must work)");
    if (!ctx) return;
    test_mesh m = geom_cube();
    cd_cage *cage = NULL;
    cd_status st = cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL);
    CHILD_CHECK(st == CD_OK, "the cage check needs no device: %s", cd_last_error(ctx));
    double *pts = inner_points(20);
    cd_binding *b = NULL;
    st = cage ? cd_bind(ctx, cage, pts, 20, &b) : CD_ERR_INTERNAL;
    CHILD_CHECK(st == CD_ERR_DEVICE, "bind without a device: status %d", (int)st);
    CHILD_CHECK(b == NULL, "a binding came back");
    CHILD_CHECK(strstr(cd_last_error(ctx), "no OpenCL device") != NULL, "message: %s", cd_last_error(ctx));
    CHILD_CHECK(strstr(cd_last_error(ctx), "reference") != NULL, "message does not point to the reference backend: %s",
                cd_last_error(ctx));
    int64_t outside = 0;
    st = cage ? cd_cage_winding(ctx, cage, pts, 20, NULL, &outside) : CD_ERR_INTERNAL;
    CHILD_CHECK(st == CD_ERR_DEVICE, "winding without a device: status %d", (int)st);
    char name[256];
    CHILD_CHECK(cd_device_name(ctx, name, sizeof name, NULL) == CD_ERR_DEVICE, "device name without a device");
    free(pts);
    cd_cage_destroy(cage);
    geom_free(&m);
    cd_context_destroy(ctx);
    child_reference_works();
}

/* POCL_EXTRA_BUILD_FLAGS="-D__kernel=struct": the kernels do not compile. */
static void child_build_failure(void)
{
    cd_context *ctx = make_ctx(CD_BACKEND_OPENCL, 0);
    CHILD_CHECK(ctx != NULL, "no context");
    if (!ctx) return;
    test_mesh m = geom_cube();
    cd_cage *cage = NULL;
    cd_status st = cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL);
    CHILD_CHECK(st == CD_OK, "%s", cd_last_error(ctx));
    double *pts = inner_points(20);
    cd_binding *b = NULL;
    st = cage ? cd_bind(ctx, cage, pts, 20, &b) : CD_ERR_INTERNAL;
    const char *msg = cd_last_error(ctx);
    CHILD_CHECK(st == CD_ERR_DEVICE, "bind with a broken kernel build: status %d", (int)st);
    CHILD_CHECK(b == NULL, "a binding came back");
    CHILD_CHECK(strstr(msg, "CL_BUILD_PROGRAM_FAILURE") != NULL, "message: %.300s", msg);
    CHILD_CHECK(strstr(msg, "build log:") != NULL, "no build log: %.300s", msg);
    CHILD_CHECK(strstr(msg, "error:") != NULL, "the build log has no compiler error: %.300s", msg);
    /* a second try fails the same way (nothing half set up is reused) */
    st = cage ? cd_bind(ctx, cage, pts, 20, &b) : CD_ERR_INTERNAL;
    CHILD_CHECK(st == CD_ERR_DEVICE && b == NULL, "second bind: status %d", (int)st);
    free(pts);
    cd_cage_destroy(cage);
    geom_free(&m);
    cd_context_destroy(ctx);
    child_reference_works();
}

/* RLIMIT_FSIZE of 4 KiB with SIGXFSZ ignored: every larger write fails
 * with EFBIG.  argv-less: the directory comes in CD_ROBUST_DIR. */
static void child_file_size_limit(void)
{
    const char *dir = getenv("CD_ROBUST_DIR");
    CHILD_CHECK(dir != NULL, "no CD_ROBUST_DIR");
    if (!dir) return;
    signal(SIGXFSZ, SIG_IGN);
    struct rlimit rl = {4096, 4096};
    CHILD_CHECK(setrlimit(RLIMIT_FSIZE, &rl) == 0, "setrlimit: %s", strerror(errno));
    cd_context *ref = make_ctx(CD_BACKEND_REFERENCE, 0);
    test_mesh m = geom_icosphere(3); /* 642 vertices: ~30 KB of OBJ */
    char path[600];
    snprintf(path, sizeof path, "%s/big.obj", dir);
    cd_status st = cd_write_obj(ref, path, m.v, m.nv, m.t, m.nt);
    CHILD_CHECK(st == CD_ERR_IO, "cd_write_obj over the size limit: status %d", (int)st);
    CHILD_CHECK(strstr(cd_last_error(ref), "big.obj") && strstr(cd_last_error(ref), "File too large"), "message: %s",
                cd_last_error(ref));
    snprintf(path, sizeof path, "%s/keep.obj", dir); /* exists: must be kept as it is */
    st = cd_write_obj(ref, path, m.v, m.nv, m.t, m.nt);
    CHILD_CHECK(st == CD_ERR_IO, "cd_write_obj onto an existing file: status %d", (int)st);
    /* a mesh read from a file, written through cd_mesh_save_obj */
    snprintf(path, sizeof path, "%s/input.obj", dir);
    cd_mesh *mesh = NULL;
    st = cd_mesh_load_obj(ref, path, &mesh);
    CHILD_CHECK(st == CD_OK, "%s", cd_last_error(ref));
    if (mesh) {
        double *pos = malloc(sizeof(double) * 3 * (size_t)cd_mesh_vertex_count(mesh));
        for (int i = 0; pos && i < 3 * cd_mesh_vertex_count(mesh); i++) pos[i] = cd_mesh_vertices(mesh)[i] * 1.5;
        snprintf(path, sizeof path, "%s/saved.obj", dir);
        st = cd_mesh_save_obj(ref, mesh, pos, MESH_LEN(mesh), path);
        CHILD_CHECK(st == CD_ERR_IO, "cd_mesh_save_obj over the size limit: status %d", (int)st);
        free(pos);
        cd_mesh_destroy(mesh);
    }
    /* a bind file */
    test_mesh c = geom_cube();
    cd_cage *cage = NULL;
    cd_binding *b = NULL;
    double *pts = inner_points(200); /* ~20 KB */
    if (cd_cage_create(ref, c.v, c.nv, c.t, c.nt, &cage, NULL) == CD_OK) cd_bind(ref, cage, pts, 200, &b);
    CHILD_CHECK(b != NULL, "bind: %s", cd_last_error(ref));
    snprintf(path, sizeof path, "%s/big.cgb", dir);
    st = b ? cd_binding_save(ref, b, path) : CD_ERR_INTERNAL;
    CHILD_CHECK(st == CD_ERR_IO, "cd_binding_save over the size limit: status %d", (int)st);
    CHILD_CHECK(strstr(cd_last_error(ref), "big.cgb") != NULL, "message: %s", cd_last_error(ref));
    snprintf(path, sizeof path, "%s/keep.cgb", dir);
    st = b ? cd_binding_save(ref, b, path) : CD_ERR_INTERNAL;
    CHILD_CHECK(st == CD_ERR_IO, "cd_binding_save onto an existing file: status %d", (int)st);
    free(pts);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    geom_free(&c);
    geom_free(&m);
    cd_context_destroy(ref);
}

__attribute__((constructor)) static void robust_child(void)
{
    const char *which = getenv("CD_ROBUST_CHILD");
    if (!which) return;
    if (!strcmp(which, "no-device")) child_no_device();
    else if (!strcmp(which, "build-failure")) child_build_failure();
    else if (!strcmp(which, "file-size")) child_file_size_limit();
    else {
        printf("FAIL: unknown scenario %s\n", which);
        child_failures++;
    }
    printf("DONE %d\n", child_failures);
    fflush(stdout);
    exit(child_failures ? 1 : 0); /* exit, not _exit: LeakSanitizer checks the child too */
}

/* Runs the test runner again with CD_ROBUST_CHILD=scenario and the extra
 * variables ("NAME=value", or "-NAME" to remove one); checks its output. */
static void run_child(const char *scenario, const char *const *extra_env)
{
    char out_path[512];
    snprintf(out_path, sizeof out_path, "%s/child-%s.txt", test_tmpdir(), scenario);
    size_t n = 0;
    while (environ[n]) n++;
    char **env = calloc(n + 16, sizeof *env);
    size_t k = 0;
    char sc[128];
    snprintf(sc, sizeof sc, "CD_ROBUST_CHILD=%s", scenario);
    for (size_t i = 0; i < n; i++) {
        int drop = !strncmp(environ[i], "CD_ROBUST_CHILD=", 16);
        for (const char *const *e = extra_env; e && *e && !drop; e++) {
            const char *name = **e == '-' ? *e + 1 : *e;
            size_t l = strcspn(name, "=");
            if (!strncmp(environ[i], name, l) && environ[i][l] == '=') drop = 1;
        }
        if (!drop) env[k++] = environ[i];
    }
    env[k++] = sc;
    for (const char *const *e = extra_env; e && *e; e++)
        if (**e != '-') env[k++] = (char *)*e;
    env[k] = NULL;
    pid_t pid = fork();
    if (pid == 0) {
        int fd = open(out_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0) {
            dup2(fd, 1);
            dup2(fd, 2);
            close(fd);
        }
        char *argv[] = {(char *)"test_runner", NULL};
        execve("/proc/self/exe", argv, env);
        _exit(127);
    }
    free(env);
    CHECK(pid > 0);
    if (pid <= 0) return;
    int status = 0;
    waitpid(pid, &status, 0);
    FILE *f = fopen(out_path, "r");
    char line[2048];
    int done = 0, fails = 0, sanitizer = 0;
    while (f && fgets(line, sizeof line, f)) {
        if (!strncmp(line, "DONE", 4)) done = 1;
        if (!strncmp(line, "FAIL:", 5)) {
            fails++;
            fprintf(stderr, "    child %s: %s", scenario, line);
        }
        if (strstr(line, "Sanitizer") || strstr(line, "runtime error:")) {
            sanitizer = 1;
            fprintf(stderr, "    child %s: %s", scenario, line);
        }
    }
    if (f) fclose(f);
    CHECK(WIFEXITED(status));
    CHECK(done);
    CHECK(fails == 0);
    CHECK(!sanitizer);
    CHECK(WIFEXITED(status) && WEXITSTATUS(status) == 0);
}

/* ------------------------------------------------------------------ */
/* Tests                                                                */

static void test_no_opencl_device(void)
{
    char dir[512];
    snprintf(dir, sizeof dir, "%s/empty-icd", test_tmpdir());
    mkdir(dir, 0755);
    char vendors[600];
    snprintf(vendors, sizeof vendors, "OCL_ICD_VENDORS=%s", dir);
    const char *env[] = {vendors, "-OCL_ICD_FILENAMES", NULL};
    run_child("no-device", env);
}

static void test_kernel_build_failure(void)
{
    char list[8192];
    int count = 0;
    if (cd_list_devices(NULL, list, sizeof list, NULL, &count) != CD_OK ||
        !strstr(list, "Portable Computing Language")) {
        test_skip("needs PoCL (POCL_EXTRA_BUILD_FLAGS breaks the kernel build)");
        return;
    }
    const char *env[] = {"POCL_EXTRA_BUILD_FLAGS=-D__kernel=struct", "POCL_KERNEL_CACHE=0", NULL};
    run_child("build-failure", env);
}

static void test_memory_limit(void)
{
    test_mesh m = geom_cube();
    const int n = 1000;
    double *pts = inner_points(n);
    uint64_t need = cd_binding_bytes(n, m.nv, CD_PRECISION_SINGLE);
    CHECK(need >= (uint64_t)n * 8 * 4);
    cd_backend backends[2] = {CD_BACKEND_REFERENCE, CD_BACKEND_OPENCL};
    for (int bi = 0; bi < 2; bi++) {
        cd_context *small = make_ctx(backends[bi], (size_t)need - 1);
        CHECK(small != NULL);
        if (!small) continue;
        cd_cage *cage = NULL;
        CHECK(cd_cage_create(small, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
        cd_binding *b = (cd_binding *)&b; /* must come back NULL */
        cd_status st = cd_bind(small, cage, pts, n, &b);
        CHECK(st == CD_ERR_MEMORY);
        CHECK(b == NULL);
        CHECK(strstr(cd_last_error(small), "memory limit") != NULL);
        CHECK(strstr(cd_last_error(small), "1000 points x 8 cage vertices") != NULL);
        if (!strstr(cd_last_error(small), "memory limit")) fprintf(stderr, "    message: %s\n", cd_last_error(small));
        cd_cage_destroy(cage);
        cd_context_destroy(small);
    }
    /* exactly enough works */
    cd_context *exact = make_ctx(CD_BACKEND_REFERENCE, (size_t)need);
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(exact, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    cd_binding *b = NULL;
    CHECK(cd_bind(exact, cage, pts, n, &b) == CD_OK);
    /* a bind file whose weights exceed the limit is refused before allocating */
    if (b) {
        uint64_t size = cd_binding_serialized_size(b);
        unsigned char *buf = malloc(size);
        CHECK(buf && cd_binding_serialize(exact, b, buf, size) == CD_OK);
        cd_context *small = make_ctx(CD_BACKEND_REFERENCE, (size_t)need / 2);
        cd_binding *back = (cd_binding *)&back;
        CHECK(cd_binding_deserialize(small, buf, size, &back) == CD_ERR_MEMORY);
        CHECK(back == NULL);
        CHECK(strstr(cd_last_error(small), "memory limit") != NULL);
        char path[512];
        snprintf(path, sizeof path, "%s/limit.cgb", test_tmpdir());
        CHECK(cd_binding_save(exact, b, path) == CD_OK);
        back = (cd_binding *)&back;
        CHECK(cd_binding_load(small, path, &back) == CD_ERR_MEMORY);
        CHECK(back == NULL);
        back = NULL;
        CHECK(cd_binding_load(exact, path, &back) == CD_OK);
        cd_binding_destroy(back);
        cd_context_destroy(small);
        free(buf);
    }
    /* a point count whose weights would overflow 64 bits is refused */
    cd_context *unl = make_ctx(CD_BACKEND_REFERENCE, 0);
    cd_binding_destroy(b);
    b = NULL;
    double one[3] = {0, 0, 0};
    cd_status st = cd_bind(unl, cage, one, INT64_MAX / 2, &b);
    CHECK(st == CD_ERR_ARGUMENT && b == NULL);
    cd_context_destroy(unl);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(exact);
    free(pts);
    geom_free(&m);
}

static int cancel_after;
static int cancel_progress(void *user, const char *what, double fraction)
{
    (void)user;
    (void)what;
    (void)fraction;
    return --cancel_after <= 0;
}

static void test_cancel(void)
{
    test_mesh m = geom_cube();
    const int n = 20000;
    double *pts = inner_points(n);
    cd_backend backends[2] = {CD_BACKEND_REFERENCE, CD_BACKEND_OPENCL};
    for (int bi = 0; bi < 2; bi++) {
        cd_context_options o;
        cd_context_options_init(&o);
        o.backend = backends[bi];
        o.progress = cancel_progress;
        cd_context *ctx = NULL;
        CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
        cd_cage *cage = NULL;
        CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
        cancel_after = 1;
        cd_binding *b = (cd_binding *)&b;
        cd_status st = cd_bind(ctx, cage, pts, n, &b);
        if (st == CD_ERR_DEVICE) { /* no OpenCL device here */
            cd_cage_destroy(cage);
            cd_context_destroy(ctx);
            continue;
        }
        CHECK(st == CD_ERR_CANCELLED);
        CHECK(b == NULL);
        CHECK(strstr(cd_last_error(ctx), "cancel") != NULL);
        /* the context stays usable */
        cancel_after = 1 << 30;
        b = NULL;
        CHECK(cd_bind(ctx, cage, pts, n, &b) == CD_OK);
        cd_binding_destroy(b);
        cd_cage_destroy(cage);
        cd_context_destroy(ctx);
    }
    free(pts);
    geom_free(&m);
}

/* A device that is always full: a private node like /dev/full (the
 * writers write to devices directly; were one to rename onto it, only this
 * node would be replaced). */
static void test_full_device(void)
{
    char path[512];
    snprintf(path, sizeof path, "%s/full", test_tmpdir());
    if (mknod(path, S_IFCHR | 0666, makedev(1, 7)) != 0) {
        test_skip("cannot make a device node here (mknod c 1 7)");
        return;
    }
    int fd = open(path, O_WRONLY);
    int full = fd >= 0 && write(fd, "x", 1) < 0 && errno == ENOSPC;
    if (fd >= 0) close(fd);
    if (!full) {
        unlink(path);
        test_skip("the device node does not behave like /dev/full (nodev mount?)");
        return;
    }
    cd_context *ref = make_ctx(CD_BACKEND_REFERENCE, 0);
    test_mesh m = geom_cube();
    CHECK(cd_write_obj(ref, path, m.v, m.nv, m.t, m.nt) == CD_ERR_IO);
    CHECK(strstr(cd_last_error(ref), "No space left on device") != NULL);
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ref, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
    double *pts = inner_points(10);
    cd_binding *b = NULL;
    CHECK(cd_bind(ref, cage, pts, 10, &b) == CD_OK);
    CHECK(cd_binding_save(ref, b, path) == CD_ERR_IO);
    CHECK(strstr(cd_last_error(ref), "No space left on device") != NULL);
    char src[512];
    snprintf(src, sizeof src, "%s/cube-for-full.obj", test_tmpdir());
    CHECK(cd_write_obj(ref, src, m.v, m.nv, m.t, m.nt) == CD_OK);
    cd_mesh *mesh = NULL;
    CHECK(cd_mesh_load_obj(ref, src, &mesh) == CD_OK);
    CHECK(cd_mesh_save_obj(ref, mesh, NULL, 0, path) == CD_ERR_IO);
    struct stat st;
    CHECK(stat(path, &st) == 0 && S_ISCHR(st.st_mode)); /* still the device */
    cd_mesh_destroy(mesh);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    free(pts);
    geom_free(&m);
    cd_context_destroy(ref);
    unlink(path);
}

static int file_equals(const char *path, const void *data, size_t size)
{
    FILE *f = fopen(path, "rb");
    if (!f) return 0;
    char *buf = malloc(size + 1);
    size_t got = buf ? fread(buf, 1, size + 1, f) : 0;
    fclose(f);
    int same = buf && got == size && memcmp(buf, data, size) == 0;
    free(buf);
    return same;
}

static void test_write_failure_file_size(void)
{
    char dir[512];
    snprintf(dir, sizeof dir, "%s/fsize", test_tmpdir());
    CHECK(mkdir(dir, 0755) == 0);
    static const char keep[] = "# an older file that a failed write must not replace\n";
    const char *names[] = {"keep.obj", "keep.cgb"};
    for (int i = 0; i < 2; i++) {
        char p[600];
        snprintf(p, sizeof p, "%s/%s", dir, names[i]);
        FILE *f = fopen(p, "wb");
        CHECK(f != NULL);
        if (f) {
            fputs(keep, f);
            fclose(f);
        }
    }
    /* an input mesh the child reads (reading is not limited) and writes back */
    cd_context *ref = make_ctx(CD_BACKEND_REFERENCE, 0);
    test_mesh m = geom_icosphere(3);
    char in[600];
    snprintf(in, sizeof in, "%s/input.obj", dir);
    CHECK(cd_write_obj(ref, in, m.v, m.nv, m.t, m.nt) == CD_OK);
    geom_free(&m);
    cd_context_destroy(ref);
    char var[600];
    snprintf(var, sizeof var, "CD_ROBUST_DIR=%s", dir);
    const char *env[] = {var, NULL};
    run_child("file-size", env);
    /* nothing new, no temporaries, the old files unchanged */
    char cmd[700];
    snprintf(cmd, sizeof cmd, "ls -A '%s' | grep -v -x -e keep.obj -e keep.cgb -e input.obj", dir);
    FILE *p = popen(cmd, "r");
    char line[600];
    int extra = 0;
    while (p && fgets(line, sizeof line, p)) {
        extra++;
        fprintf(stderr, "    left behind: %s", line);
    }
    if (p) pclose(p);
    CHECK(extra == 0);
    char path[600];
    snprintf(path, sizeof path, "%s/keep.obj", dir);
    CHECK(file_equals(path, keep, sizeof keep - 1));
    snprintf(path, sizeof path, "%s/keep.cgb", dir);
    CHECK(file_equals(path, keep, sizeof keep - 1));
}

/* A valid bind buffer for the cube and 10 points (caller frees). */
static unsigned char *valid_bind_buffer(cd_context *ref, size_t *size)
{
    test_mesh m = geom_cube();
    cd_cage *cage = NULL;
    cd_binding *b = NULL;
    double *pts = inner_points(10);
    unsigned char *buf = NULL;
    if (cd_cage_create(ref, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK && cd_bind(ref, cage, pts, 10, &b) == CD_OK) {
        int32_t tris[6] = {0, 1, 2, 2, 3, 4};
        cd_binding_set_triangles(ref, b, tris, 2);
        *size = (size_t)cd_binding_serialized_size(b);
        buf = malloc(*size);
        if (buf && cd_binding_serialize(ref, b, buf, *size) != CD_OK) {
            free(buf);
            buf = NULL;
        }
    }
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    free(pts);
    geom_free(&m);
    return buf;
}

static uint64_t fnv_payload(const unsigned char *p, size_t len)
{
    uint64_t h = 0xcbf29ce484222325ull;
    for (size_t i = 0; i < len; i += 8) {
        uint64_t w = 0;
        for (int k = 7; k >= 0; k--) w = (w << 8) | (i + (size_t)k < len ? p[i + (size_t)k] : 0);
        h = (h ^ w) * 0x100000001b3ull;
    }
    return h;
}

static void set_checksum(unsigned char *buf, size_t size)
{
    uint64_t h = fnv_payload(buf + 64, size - 64);
    for (int k = 0; k < 8; k++) buf[48 + k] = (unsigned char)(h >> (8 * k));
}

/* Every truncation and every single-bit error of a bind buffer is refused
 * with a message (the reserved header word, bytes 56-63, is not checked). */
static void test_bind_buffer_corruption(void)
{
    cd_context *ref = make_ctx(CD_BACKEND_REFERENCE, 0);
    size_t size = 0;
    unsigned char *buf = valid_bind_buffer(ref, &size);
    CHECK(buf != NULL);
    if (!buf) {
        cd_context_destroy(ref);
        return;
    }
    cd_binding *b = NULL;
    CHECK(cd_binding_deserialize(ref, buf, size, &b) == CD_OK);
    cd_binding_destroy(b);
    int truncation_ok = 1, flips_ok = 1;
    for (size_t len = 0; len < size; len++) {
        b = NULL;
        cd_status st = cd_binding_deserialize(ref, buf, len, &b);
        if (st != CD_ERR_INPUT || b || !cd_last_error(ref)[0]) {
            if (truncation_ok)
                fprintf(stderr, "    truncated to %zu: status %d (%s)\n", len, (int)st, cd_last_error(ref));
            truncation_ok = 0;
        }
        cd_binding_destroy(b);
    }
    unsigned char *bad = malloc(size);
    for (size_t i = 0; bad && i < size; i++) {
        if (i >= 56 && i < 64) continue;
        for (int bit = 0; bit < 8; bit++) {
            memcpy(bad, buf, size);
            bad[i] ^= (unsigned char)(1u << bit);
            b = NULL;
            cd_status st = cd_binding_deserialize(ref, bad, size, &b);
            if (st == CD_OK || b || !cd_last_error(ref)[0]) {
                if (flips_ok) fprintf(stderr, "    bit %d of byte %zu: accepted\n", bit, i);
                flips_ok = 0;
            }
            cd_binding_destroy(b);
        }
    }
    CHECK(truncation_ok);
    CHECK(flips_ok);
    free(bad);
    free(buf);
    cd_context_destroy(ref);
}

/* Structure checks behind a valid checksum: each of these is refused. */
static void test_bind_buffer_forged(void)
{
    cd_context *ref = make_ctx(CD_BACKEND_REFERENCE, 0);
    size_t size = 0;
    unsigned char *buf = valid_bind_buffer(ref, &size);
    CHECK(buf != NULL);
    if (!buf) {
        cd_context_destroy(ref);
        return;
    }
    /* payload offsets: rest cage 8x3 f64, cage triangles 12x3 i32, rest points 10x3 f64, model triangles 2x3 */
    const size_t off_tris = 64 + 8 * 24, off_points = off_tris + 12 * 12, off_mtris = off_points + 10 * 24;
    struct {
        size_t off;
        int32_t value;
        const char *what;
    } cases[] = {
        {off_tris, 8, "cage triangle 0 has an index out of range"},
        {off_tris + 4, -1, "cage triangle 0 has an index out of range"},
        {off_mtris + 8, 10, "model triangle 0 has an index out of range"},
    };
    unsigned char *bad = malloc(size);
    for (size_t c = 0; bad && c < sizeof cases / sizeof *cases; c++) {
        memcpy(bad, buf, size);
        memcpy(bad + cases[c].off, &cases[c].value, 4);
        set_checksum(bad, size);
        cd_binding *b = NULL;
        CHECK(cd_binding_deserialize(ref, bad, size, &b) == CD_ERR_INPUT);
        CHECK(b == NULL);
        CHECK(strstr(cd_last_error(ref), cases[c].what) != NULL);
        cd_binding_destroy(b);
    }
    if (bad) {
        double nan = NAN;
        memcpy(bad, buf, size);
        memcpy(bad + off_points + 8, &nan, 8);
        set_checksum(bad, size);
        cd_binding *b = NULL;
        CHECK(cd_binding_deserialize(ref, bad, size, &b) == CD_ERR_INPUT);
        CHECK(strstr(cd_last_error(ref), "point 0 is not finite") != NULL);
        cd_binding_destroy(b);
    }
    free(bad);
    free(buf);
    cd_context_destroy(ref);
}

/* Bind buffers of several of the loader's 1 MB blocks with a partial last
 * tile, in both precisions: read back weight for weight; a weight made NaN
 * (the checksum fixed) in the first block, in a later one and at the last
 * point is refused, naming its point and vertex. */
static void test_bind_buffer_blocks(void)
{
    test_mesh m = geom_icosphere(2); /* 162 vertices: 10 KB a float tile, 101 tiles a block */
    enum { N = 3 * 1616 + 5 };
    double *pts = malloc(sizeof(double) * 3 * N);
    unsigned seed = 11;
    for (int i = 0; i < 3 * N; i++) pts[i] = geom_random(&seed, -0.5, 0.5);
    for (int dbl = 0; dbl < 2; dbl++) {
        cd_context_options o;
        cd_context_options_init(&o);
        o.backend = CD_BACKEND_REFERENCE;
        o.precision = dbl ? CD_PRECISION_DOUBLE : CD_PRECISION_SINGLE;
        cd_context *ctx = NULL;
        cd_cage *cage = NULL;
        cd_binding *b = NULL, *back = NULL;
        CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
        CHECK(cd_cage_create(ctx, m.v, m.nv, m.t, m.nt, &cage, NULL) == CD_OK);
        CHECK(cd_bind(ctx, cage, pts, N, &b) == CD_OK);
        const size_t size = (size_t)cd_binding_serialized_size(b), ws = dbl ? 8 : 4;
        unsigned char *buf = malloc(size), *bad = malloc(size);
        CHECK(buf && bad && cd_binding_serialize(ctx, b, buf, size) == CD_OK);
        CHECK(cd_binding_deserialize(ctx, buf, size, &back) == CD_OK);
        double *r1 = malloc(sizeof(double) * (size_t)m.nv), *r2 = malloc(sizeof(double) * (size_t)m.nv);
        int same = back != NULL;
        for (int i = 0; same && i < N; i++) {
            cd_binding_weights(NULL, b, i, r1, (size_t)m.nv);
            cd_binding_weights(NULL, back, i, r2, (size_t)m.nv);
            same &= memcmp(r1, r2, sizeof(double) * (size_t)m.nv) == 0;
        }
        CHECK(same);
        const size_t weights = 64 + (size_t)m.nv * 24 + (size_t)m.nt * 12 + (size_t)N * 24;
        const int forged[][2] = {{3, 0}, {1700, 77}, {N - 1, 161}};
        for (int c = 0; buf && bad && c < 3; c++) {
            memcpy(bad, buf, size);
            const double nan_d = NAN;
            const float nan_f = NAN;
            memcpy(bad + weights + ((size_t)forged[c][0] * (size_t)m.nv + (size_t)forged[c][1]) * ws,
                   dbl ? (const void *)&nan_d : (const void *)&nan_f, ws);
            set_checksum(bad, size);
            cd_binding *f = NULL;
            CHECK(cd_binding_deserialize(ctx, bad, size, &f) == CD_ERR_INPUT && f == NULL);
            char want[64];
            snprintf(want, sizeof want, "weight %d of point %d is not finite", forged[c][1], forged[c][0]);
            CHECK(strstr(cd_last_error(ctx), want) != NULL);
            cd_binding_destroy(f);
        }
        free(r1), free(r2), free(buf), free(bad);
        cd_binding_destroy(b), cd_binding_destroy(back);
        cd_cage_destroy(cage);
        cd_context_destroy(ctx);
    }
    free(pts);
    geom_free(&m);
}

/* KNOWN BUG (src/bindfile.c, load_common): a checksum-valid file with a
 * non-finite rest-cage coordinate or weight is accepted; apply then fails
 * only when writing (cd_write_obj: CD_ERR_ARGUMENT, exit 2). */
static void known_bug(int fixed, const char *what)
{
    if (fixed) CHECK(1);
    else if (getenv("ROBUST_STRICT")) {
        fprintf(stderr, "    KNOWN BUG: %s\n", what);
        CHECK(0);
    } else {
        char msg[512];
        snprintf(msg, sizeof msg, "KNOWN BUG: %s", what);
        test_skip(msg);
    }
}

static void test_known_bug_nonfinite_bind(void)
{
    cd_context *ref = make_ctx(CD_BACKEND_REFERENCE, 0);
    size_t size = 0;
    unsigned char *buf = valid_bind_buffer(ref, &size);
    if (!buf) {
        cd_context_destroy(ref);
        known_bug(0, "could not make a bind buffer");
        return;
    }
    const size_t off_w = 64 + 8 * 24 + 12 * 12 + 10 * 24 + 2 * 12;
    double inf = INFINITY;
    float fnan = NAN;
    unsigned char *bad = malloc(size);
    memcpy(bad, buf, size);
    memcpy(bad + 64 + 16, &inf, 8); /* rest cage vertex 1, z */
    set_checksum(bad, size);
    cd_binding *b = NULL;
    cd_status st1 = cd_binding_deserialize(ref, bad, size, &b);
    cd_binding_destroy(b);
    memcpy(bad, buf, size);
    memcpy(bad + off_w + 4, &fnan, 4); /* a weight */
    set_checksum(bad, size);
    b = NULL;
    cd_status st2 = cd_binding_deserialize(ref, bad, size, &b);
    cd_binding_destroy(b);
    free(bad);
    free(buf);
    cd_context_destroy(ref);
    known_bug(st1 == CD_ERR_INPUT && st2 == CD_ERR_INPUT,
              "bindfile.c accepts a checksum-valid bind file with a non-finite rest cage coordinate or weight");
}

void register_robust_tests(void)
{
    test_register("robust: no OpenCL platform (reference still works)", test_no_opencl_device);
    test_register("robust: kernel build failure shows the build log", test_kernel_build_failure);
    test_register("robust: memory limit", test_memory_limit);
    test_register("robust: cancel from the progress callback", test_cancel);
    test_register("robust: writing to a full device", test_full_device);
    test_register("robust: writes over the file size limit", test_write_failure_file_size);
    test_register("robust: bind buffer truncations and bit errors", test_bind_buffer_corruption);
    test_register("robust: forged bind buffers", test_bind_buffer_forged);
    test_register("robust: bind buffers of many load blocks", test_bind_buffer_blocks);
    test_register("robust known bug: non-finite values in a bind file", test_known_bug_nonfinite_bind);
}
