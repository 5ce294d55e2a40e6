/* A context's worker threads for the host kernels (pool.c). */
#ifndef CD_HOST_POOL_H
#define CD_HOST_POOL_H

typedef struct cd_host_pool cd_host_pool;

/* Starts threads - 1 parked workers (the caller is the first thread).  NULL
 * if threads < 2 or they could not all be started: the calls then start
 * their own threads. */
cd_host_pool *cd_host_pool_create(int threads);
/* Stops and joins the workers (in a forked child only frees).  NULL is accepted. */
void cd_host_pool_destroy(cd_host_pool *pool);
/* fn(arg, i, i % threads) for i = 0 .. count-1 on the caller and threads - 1
 * workers; returns once all are done.  Returns -1 without running anything
 * if the pool cannot take the call (NULL, busy with another, fewer workers,
 * or made before a fork()). */
int cd_host_pool_run(cd_host_pool *pool, int threads, int count, void (*fn)(void *arg, int index, int thread),
                     void *arg);

#endif
