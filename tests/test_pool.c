/* The context's worker pool (src/host/pool.c) and the parallel-for on it:
 * every index once on its thread, call after call; a call made while the
 * pool is busy, and one in a forked child, run on threads of their own;
 * contexts made before a fork() keep working in the child. */
#include "cagedeform.h"
#include "geometry.h"
#include "host/host.h"
#include "test.h"
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define MAX_COUNT 64

typedef struct {
    int threads;
    int runs[MAX_COUNT];  /* times each index ran */
    int wrong_thread;     /* indices that ran on another thread than index % threads */
    cd_host_pool *nested; /* if set, each index also runs a nested parallel-for on it */
    int nested_runs[MAX_COUNT];
} count_job;

static void count_nested(void *arg, int index, int thread)
{
    count_job *j = arg;
    (void)thread;
    __atomic_add_fetch(&j->nested_runs[index], 1, __ATOMIC_RELAXED);
}

static void count_index(void *arg, int index, int thread)
{
    count_job *j = arg;
    __atomic_add_fetch(&j->runs[index], 1, __ATOMIC_RELAXED);
    if (thread != index % j->threads) __atomic_add_fetch(&j->wrong_thread, 1, __ATOMIC_RELAXED);
    if (j->nested) cd_host_parallel(j->nested, MAX_COUNT, count_nested, j);
}

/* Runs count indices on pool through cd_host_pool_run; returns 1 if each ran once on its thread. */
static int pool_runs_each_once(cd_host_pool *pool, int threads, int count)
{
    count_job j;
    memset(&j, 0, sizeof j);
    j.threads = threads;
    if (cd_host_pool_run(pool, threads, count, count_index, &j) != 0) return 0;
    int ok = j.wrong_thread == 0;
    for (int i = 0; i < MAX_COUNT; i++) ok &= j.runs[i] == (i < count);
    return ok;
}

static void test_every_index_once(void)
{
    CHECK(cd_host_pool_create(1) == NULL);       /* one thread: no workers to keep */
    cd_host_pool *pool = cd_host_pool_create(3); /* more threads than cores is allowed */
    CHECK(pool != NULL);
    int ok = 1;
    /* back to back (the workers still spinning) and after a pause (asleep) */
    for (int call = 0; call < 3000 && ok; call++) {
        if (call % 500 == 499) {
            struct timespec pause = {0, 2000000};
            nanosleep(&pause, NULL);
        }
        const int threads = 1 + call % 3, count = 1 + (call * 7) % MAX_COUNT;
        ok = pool_runs_each_once(pool, threads, count);
    }
    CHECK(ok);
    CHECK(cd_host_pool_run(pool, 4, 8, count_index, NULL) == -1); /* more threads than it has */
    cd_host_pool_destroy(pool);
    cd_host_pool_destroy(NULL);
}

/* A parallel-for called from inside one on the same pool (busy) runs on
 * threads of its own, completely. */
static void test_nested_call(void)
{
    cd_host_pool *pool = cd_host_pool_create(2);
    CHECK(pool != NULL);
    count_job j;
    memset(&j, 0, sizeof j);
    j.threads = 2;
    j.nested = pool;
    CHECK(cd_host_pool_run(pool, 2, 4, count_index, &j) == 0);
    for (int i = 0; i < MAX_COUNT; i++) CHECK(j.nested_runs[i] == 4); /* each of the 4 outer indices ran all 64 */
    for (int i = 0; i < 4; i++) CHECK(j.runs[i] == 1);
    cd_host_pool_destroy(pool);
}

/* Waits up to 60 s for the child; kills it and returns -1 if it hangs. */
static int child_status(pid_t child)
{
    for (int waited = 0; waited < 6000; waited++) {
        int st;
        pid_t r = waitpid(child, &st, WNOHANG);
        if (r == child) return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
        if (r < 0) return -1;
        struct timespec pause = {0, 10000000};
        nanosleep(&pause, NULL);
    }
    kill(child, SIGKILL);
    waitpid(child, NULL, 0);
    fprintf(stderr, "    the forked child hung\n");
    return -1;
}

/* In a forked child the pool's threads are gone: the pool declines, the
 * parallel-for still runs every index, and destroying it returns. */
static void test_pool_after_fork(void)
{
    cd_host_pool *pool = cd_host_pool_create(2);
    CHECK(pool != NULL && pool_runs_each_once(pool, 2, 9));
    fflush(NULL);
    pid_t child = fork();
    CHECK(child >= 0);
    if (child == 0) {
        count_job j;
        memset(&j, 0, sizeof j);
        j.threads = cd_host_threads() < MAX_COUNT ? cd_host_threads() : MAX_COUNT;
        int ok = cd_host_pool_run(pool, 2, 9, count_index, &j) == -1;
        cd_host_parallel(pool, MAX_COUNT, count_index, &j);
        for (int i = 0; i < MAX_COUNT; i++) ok &= j.runs[i] == 1;
        cd_host_pool_destroy(pool);
        _exit(ok ? 0 : 1);
    }
    CHECK(child_status(child) == 0);
    CHECK(pool_runs_each_once(pool, 2, 33)); /* the parent's pool is untouched */
    cd_host_pool_destroy(pool);
}

/* Notes whether the bind ran the host kernel (its log line). */
static void note_host_kernel(void *user, cd_log_level level, const char *message)
{
    (void)level;
    if (!strncmp(message, "bind: host kernel", 17)) *(int *)user = 1;
}

/* A context that bound on the host kernels (so started its workers) before
 * a fork() binds and evaluates in the child, with the parent's results.
 * (OpenCL work in such a child is not supported: where the bind ran on an
 * OpenCL kernel the test stops before the fork.) */
static void test_context_after_fork(void)
{
    cd_context *ctx = NULL;
    int host_kernel = 0;
    cd_context_options options;
    cd_context_options_init(&options);
    options.log = note_host_kernel;
    options.log_user = &host_kernel;
    CHECK(cd_context_create(&options, &ctx, NULL, 0) == CD_OK);
    test_mesh cage = geom_icosphere(1);
    const int n = 12000; /* 2 MB of weights: the frame runs on every thread */
    double *points = malloc(sizeof(double) * 3 * n), *deformed = malloc(sizeof(double) * 3 * (size_t)cage.nv);
    double *want = malloc(sizeof(double) * 3 * n);
    unsigned seed = 5;
    for (int i = 0; i < 3 * n; i++) points[i] = geom_random(&seed, -0.55, 0.55);
    for (int i = 0; i < 3 * cage.nv; i++) deformed[i] = cage.v[i] * (1.0 + 0.1 * (i % 3)) + 0.02 * (i % 5);
    cd_cage *c = NULL;
    cd_binding *b = NULL;
    cd_status st = cd_cage_create(ctx, cage.v, cage.nv, cage.t, cage.nt, &c, NULL);
    if (st == CD_OK) st = cd_bind(ctx, c, points, n, &b);
    if (st == CD_ERR_DEVICE) {
        test_skip("no OpenCL device");
    } else if (st == CD_OK && !host_kernel) {
        test_skip("the bind ran on an OpenCL kernel: OpenCL after fork() is not supported");
    } else {
        CHECK(st == CD_OK);
        CHECK(cd_evaluate(ctx, b, deformed, CAGE_LEN(b), want, 3 * (size_t)n) == CD_OK);
        fflush(NULL);
        pid_t child = fork();
        CHECK(child >= 0);
        if (child == 0) {
            double *got = malloc(sizeof(double) * 3 * n);
            cd_binding *b2 = NULL;
            int ok = got && cd_bind(ctx, c, points, n, &b2) == CD_OK &&
                     cd_evaluate(ctx, b2, deformed, CAGE_LEN(b2), got, 3 * (size_t)n) == CD_OK &&
                     memcmp(got, want, sizeof(double) * 3 * n) == 0;
            cd_binding_destroy(b2);
            cd_context_destroy(ctx);
            _exit(ok ? 0 : 1);
        }
        CHECK(child_status(child) == 0);
    }
    cd_binding_destroy(b);
    cd_cage_destroy(c);
    cd_context_destroy(ctx);
    free(points);
    free(deformed);
    free(want);
    geom_free(&cage);
}

void register_pool_tests(void)
{
    test_register("pool/every_index_once", test_every_index_once);
    test_register("pool/nested_call", test_nested_call);
    test_register("pool/pool_after_fork", test_pool_after_fork);
    test_register("pool/context_after_fork", test_context_after_fork);
}
