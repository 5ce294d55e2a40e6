/* Thread count and the parallel-for of the host kernels (on a context's
 * pool, pool.c, or on threads of its own). */
#define _GNU_SOURCE 1 /* sched_getaffinity, CPU_COUNT */
#include "host/host.h"
#include <pthread.h>
#include <sched.h>
#include <stdlib.h>
#include <unistd.h>

/* The cores this process may run on: its CPU affinity (taskset, cpusets),
 * one system call.  sysconf(_SC_NPROCESSORS_ONLN) reads sysfs, 15 us a call
 * on the development VM: 4% of a 0.38 ms frame, asked for by every call. */
static long usable_cores(void)
{
    cpu_set_t set;
    if (sched_getaffinity(0, sizeof set, &set) == 0 && CPU_COUNT(&set) > 0) return CPU_COUNT(&set);
    return sysconf(_SC_NPROCESSORS_ONLN);
}

int cd_host_threads(void)
{
    const char *e = getenv("POCL_MAX_PTHREAD_COUNT");
    long n = e ? strtol(e, NULL, 10) : 0;
    if (n < 1) n = usable_cores();
    if (n < 1) n = 1;
    return n > 64 ? 64 : (int)n;
}

typedef struct {
    void (*fn)(void *, int, int);
    void *arg;
    int count, stride, first;
} parallel_job;

static void *run_job(void *p)
{
    parallel_job *j = p;
    for (int i = j->first; i < j->count; i += j->stride) j->fn(j->arg, i, j->first);
    return NULL;
}

void cd_host_parallel(cd_host_pool *pool, int count, void (*fn)(void *arg, int index, int thread), void *arg)
{
    int threads = cd_host_threads();
    if (threads > count) threads = count;
    if (threads < 1) threads = 1;
    if (threads > 1 && cd_host_pool_run(pool, threads, count, fn, arg) == 0) return;
    pthread_t tid[64];
    parallel_job jobs[64];
    int started = 0;
    for (int t = 0; t < threads; t++) jobs[t] = (parallel_job){fn, arg, count, threads, t};
    for (int t = 1; t < threads; t++) {
        if (pthread_create(&tid[t], NULL, run_job, &jobs[t]) != 0) break;
        started = t;
    }
    /* indices of threads that did not start run here */
    for (int t = started + 1; t < threads; t++) run_job(&jobs[t]);
    run_job(&jobs[0]);
    for (int t = 1; t <= started; t++) pthread_join(tid[t], NULL);
}

typedef struct {
    char *p;
    size_t bytes;
} prefault_job;

#define PREFAULT_CHUNK ((size_t)8 << 20) /* whole 2 MB pages, many chunks a thread */

static void prefault_chunk(void *arg, int index, int thread)
{
    const prefault_job *j = arg;
    (void)thread;
    const size_t start = (size_t)index * PREFAULT_CHUNK;
    const size_t end = j->bytes - start < PREFAULT_CHUNK ? j->bytes : start + PREFAULT_CHUNK;
    for (size_t at = start; at < end; at += 4096) j->p[at] = 0;
}

void cd_host_prefault(cd_host_pool *pool, void *p, size_t bytes)
{
    prefault_job j = {p, bytes};
    const size_t chunks = (bytes + PREFAULT_CHUNK - 1) / PREFAULT_CHUNK;
    if (chunks > 1) cd_host_parallel(pool, chunks < INT32_MAX ? (int)chunks : INT32_MAX, prefault_chunk, &j);
}
