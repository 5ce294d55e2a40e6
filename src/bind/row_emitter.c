/* The row-emitting thread of streamed bind files (see row_emitter.h). */
#include "bind/row_emitter.h"
#include <pthread.h>
#include <stdlib.h>

struct cd_row_emitter {
    cd_bind_sink *sink;
    void *rows; /* CD_TILE rows */
    pthread_t thread;
    pthread_mutex_t lock;
    pthread_cond_t cond;
    const cd_binding *tile; /* posted, not yet written */
    int quit;
};

static void *emitter_thread(void *arg)
{
    cd_row_emitter *e = arg;
    pthread_mutex_lock(&e->lock);
    for (;;) {
        while (!e->tile && !e->quit) pthread_cond_wait(&e->cond, &e->lock);
        if (!e->tile) break;
        const cd_binding *tile = e->tile;
        pthread_mutex_unlock(&e->lock);
        cd_binding_emit_rows(tile, e->sink, e->rows);
        pthread_mutex_lock(&e->lock);
        e->tile = NULL;
        pthread_cond_broadcast(&e->cond);
    }
    pthread_mutex_unlock(&e->lock);
    return NULL;
}

cd_row_emitter *cd_row_emitter_start(cd_bind_sink *s, int32_t m, int double_precision)
{
    cd_row_emitter *e = calloc(1, sizeof *e);
    if (!e) return NULL;
    e->sink = s;
    e->rows = cd_malloc_array((size_t)m * CD_TILE, double_precision ? sizeof(double) : sizeof(float));
    pthread_mutex_init(&e->lock, NULL);
    pthread_cond_init(&e->cond, NULL);
    if (!e->rows || pthread_create(&e->thread, NULL, emitter_thread, e) != 0) {
        pthread_mutex_destroy(&e->lock);
        pthread_cond_destroy(&e->cond);
        free(e->rows);
        free(e);
        return NULL;
    }
    return e;
}

/* Waits until the posted tile is written (the lock held). */
static void wait_written(cd_row_emitter *e)
{
    while (e->tile) pthread_cond_wait(&e->cond, &e->lock);
}

int cd_row_emitter_post(cd_row_emitter *e, const cd_binding *tile)
{
    pthread_mutex_lock(&e->lock);
    wait_written(e);
    const int failed = e->sink->failed; /* the thread is idle: its writes are visible */
    if (!failed) e->tile = tile;
    pthread_cond_broadcast(&e->cond);
    pthread_mutex_unlock(&e->lock);
    return failed;
}

void cd_row_emitter_stop(cd_row_emitter *e)
{
    pthread_mutex_lock(&e->lock);
    wait_written(e);
    e->quit = 1;
    pthread_cond_broadcast(&e->cond);
    pthread_mutex_unlock(&e->lock);
    pthread_join(e->thread, NULL);
    pthread_mutex_destroy(&e->lock);
    pthread_cond_destroy(&e->cond);
    free(e->rows);
    free(e);
}
