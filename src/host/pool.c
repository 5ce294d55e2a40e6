/* A context's worker threads for the host kernels: started on the context's
 * first parallel call, parked between calls, joined by cd_context_destroy.
 *
 * Why: starting and joining a thread for every call costs 13-50 us on the
 * 2-core virtual machines this is developed on (tp: 2000 empty calls), 5-10%
 * of a 0.5 ms in-cache frame, and the second thread starts its share late.
 * With parked workers a 19 MB frame (igea-44) took 0.39-0.40 ms against
 * 0.50-0.53 ms (median of 400 frames, same process, two runs each).
 *
 * A worker that finished a call spins for SPIN_SECONDS before it sleeps on a
 * condition variable: the wake-up of a sleeping thread costs about as much
 * as starting one here, and an animation's next frame usually comes sooner.
 * The spin is short and bounded (OpenBLAS's idle threads spin for
 * milliseconds), so an idle context takes no CPU.
 *
 * The pool runs one call at a time (a context is used by one thread at a
 * time); a call that finds it busy (misuse, or a kernel calling back into
 * cd_host_parallel), a pool from before a fork() (its threads are not in the
 * child: told by the process id, one system call; a child that is PID 1 of
 * a new PID namespace under a parent that was PID 1 would not be told) or
 * more threads than it has fall back to threads of their own.  Every
 * worker takes part in every call's hand-shake, those beyond its thread
 * count with nothing to do: so none can read a later call's fields. */
#include "host/pool.h"
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdlib.h>
#include <time.h>
#include <unistd.h>

#define SPIN_SECONDS 30e-6
#define MAX_THREADS 64

struct cd_host_pool {
    pthread_mutex_t mutex;
    pthread_cond_t wake, done;
    pid_t owner;      /* the process that started the workers */
    int worker_count; /* threads started (the caller is thread 0) */
    pthread_t tid[MAX_THREADS];
    int busy; /* a call is running */
    /* the call, published under the mutex with the generation */
    uint64_t generation; /* read without the mutex by spinning workers: atomics */
    int quit, threads, count, pending;
    void (*fn)(void *, int, int);
    void *arg;
};

typedef struct {
    cd_host_pool *pool;
    int thread;
} worker_start;

static double seconds_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void cpu_relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
}

/* Spins up to SPIN_SECONDS while *word == value; returns the last value read. */
static uint64_t spin_while_equal(const uint64_t *word, uint64_t value)
{
    const double until = seconds_now() + SPIN_SECONDS;
    uint64_t now = __atomic_load_n(word, __ATOMIC_ACQUIRE);
    while (now == value) {
        for (int i = 0; i < 16; i++) cpu_relax();
        now = __atomic_load_n(word, __ATOMIC_ACQUIRE);
        if (now == value && seconds_now() > until) break;
    }
    return now;
}

/* Indices thread, thread + threads, ... of the call (cd_host_parallel's split). */
static void run_share(const cd_host_pool *p, int thread)
{
    for (int i = thread; i < p->count; i += p->threads) p->fn(p->arg, i, thread);
}

static void *worker_main(void *arg)
{
    worker_start *start = arg;
    cd_host_pool *p = start->pool;
    const int thread = start->thread;
    free(start);
    uint64_t seen = 0;
    for (;;) {
        if (spin_while_equal(&p->generation, seen) == seen) {
            pthread_mutex_lock(&p->mutex);
            while (__atomic_load_n(&p->generation, __ATOMIC_ACQUIRE) == seen) pthread_cond_wait(&p->wake, &p->mutex);
            pthread_mutex_unlock(&p->mutex);
        }
        seen = __atomic_load_n(&p->generation, __ATOMIC_ACQUIRE);
        if (p->quit) return NULL;
        if (thread < p->threads) run_share(p, thread);
        if (__atomic_sub_fetch(&p->pending, 1, __ATOMIC_ACQ_REL) == 0) {
            pthread_mutex_lock(&p->mutex);
            pthread_cond_signal(&p->done);
            pthread_mutex_unlock(&p->mutex);
        }
    }
}

/* Publishes a new generation (the call's fields written before) and wakes the sleepers. */
static void publish(cd_host_pool *p)
{
    pthread_mutex_lock(&p->mutex);
    __atomic_store_n(&p->pending, p->worker_count, __ATOMIC_RELAXED);
    __atomic_store_n(&p->generation, p->generation + 1, __ATOMIC_RELEASE);
    pthread_cond_broadcast(&p->wake);
    pthread_mutex_unlock(&p->mutex);
}

/* Waits until every worker has finished the current generation. */
static void wait_for_workers(cd_host_pool *p)
{
    const double until = seconds_now() + SPIN_SECONDS;
    while (__atomic_load_n(&p->pending, __ATOMIC_ACQUIRE) && seconds_now() < until)
        for (int i = 0; i < 16; i++) cpu_relax();
    pthread_mutex_lock(&p->mutex);
    while (__atomic_load_n(&p->pending, __ATOMIC_ACQUIRE)) pthread_cond_wait(&p->done, &p->mutex);
    pthread_mutex_unlock(&p->mutex);
}

static void stop_workers(cd_host_pool *p)
{
    if (!p->worker_count) return;
    p->quit = 1;
    publish(p);
    for (int t = 1; t <= p->worker_count; t++) pthread_join(p->tid[t], NULL);
    p->worker_count = 0;
}

cd_host_pool *cd_host_pool_create(int threads)
{
    if (threads < 2) return NULL;
    if (threads > MAX_THREADS) threads = MAX_THREADS;
    cd_host_pool *p = calloc(1, sizeof *p);
    if (!p) return NULL;
    if (pthread_mutex_init(&p->mutex, NULL) != 0) goto no_mutex;
    if (pthread_cond_init(&p->wake, NULL) != 0) goto no_wake;
    if (pthread_cond_init(&p->done, NULL) != 0) goto no_done;
    p->owner = getpid();
    /* the workers take no asynchronous signals: the embedding program's
     * handlers run on its own threads.  The synchronous ones stay open, so
     * that a fault in a worker reaches the program's handler (a crash
     * reporter) instead of killing the process unseen. */
    sigset_t all, old;
    sigfillset(&all);
    const int synchronous[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGTRAP, SIGSYS};
    for (size_t i = 0; i < sizeof synchronous / sizeof *synchronous; i++) sigdelset(&all, synchronous[i]);
    pthread_sigmask(SIG_SETMASK, &all, &old);
    for (int t = 1; t < threads; t++) {
        worker_start *start = malloc(sizeof *start);
        if (start) *start = (worker_start){p, t};
        if (!start || pthread_create(&p->tid[t], NULL, worker_main, start) != 0) {
            free(start);
            break;
        }
        p->worker_count = t;
    }
    pthread_sigmask(SIG_SETMASK, &old, NULL);
    if (p->worker_count == threads - 1) return p;
    stop_workers(p); /* fewer threads than asked for: the calls start their own */
    pthread_cond_destroy(&p->done);
no_done:
    pthread_cond_destroy(&p->wake);
no_wake:
    pthread_mutex_destroy(&p->mutex);
no_mutex:
    free(p);
    return NULL;
}

void cd_host_pool_destroy(cd_host_pool *p)
{
    if (!p) return;
    /* in a forked child the workers do not exist and the mutex may be held by
     * a thread that does not exist either: only the memory is released */
    if (p->owner == getpid()) {
        stop_workers(p);
        pthread_cond_destroy(&p->done);
        pthread_cond_destroy(&p->wake);
        pthread_mutex_destroy(&p->mutex);
    }
    free(p);
}

int cd_host_pool_run(cd_host_pool *p, int threads, int count, void (*fn)(void *, int, int), void *arg)
{
    if (!p || threads > p->worker_count + 1 || p->owner != getpid()) return -1;
    int idle = 0;
    if (!__atomic_compare_exchange_n(&p->busy, &idle, 1, 0, __ATOMIC_ACQUIRE, __ATOMIC_RELAXED)) return -1;
    p->threads = threads, p->count = count, p->fn = fn, p->arg = arg;
    publish(p);
    run_share(p, 0);
    wait_for_workers(p);
    __atomic_store_n(&p->busy, 0, __ATOMIC_RELEASE);
    return 0;
}
