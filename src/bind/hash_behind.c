/* A thread that hashes a bind file's blocks behind its reader (hash_behind.h). */
#include "bind/hash_behind.h"
#include "host/host.h"
#include <pthread.h>
#include <stdlib.h>

#define SLOTS 3 /* one being filled, one being hashed, one spare for the slower side's jitter */

struct cd_hash_behind {
    cd_bind_sink *sink;
    unsigned char *buffer[SLOTS];
    size_t length[SLOTS];
    int64_t submitted, hashed; /* blocks, under the mutex */
    int closing;
    pthread_mutex_t mutex;
    pthread_cond_t changed;
    pthread_t thread;
};

static void *hash_blocks(void *arg)
{
    cd_hash_behind *h = arg;
    pthread_mutex_lock(&h->mutex);
    for (;;) {
        while (h->hashed == h->submitted && !h->closing) pthread_cond_wait(&h->changed, &h->mutex);
        if (h->hashed == h->submitted) break; /* closing, nothing left */
        const int slot = (int)(h->hashed % SLOTS);
        pthread_mutex_unlock(&h->mutex);
        cd_bind_hash(h->sink, h->buffer[slot], h->length[slot]);
        pthread_mutex_lock(&h->mutex);
        h->hashed++;
        pthread_cond_broadcast(&h->changed);
    }
    pthread_mutex_unlock(&h->mutex);
    return NULL;
}

static void free_buffers(cd_hash_behind *h)
{
    for (int i = 0; i < SLOTS; i++) free(h->buffer[i]);
    free(h);
}

cd_hash_behind *cd_hash_behind_start(cd_bind_sink *sink, size_t block_bytes)
{
    if (cd_host_threads() < 2) return NULL;
    cd_hash_behind *h = calloc(1, sizeof *h);
    if (!h) return NULL;
    h->sink = sink;
    for (int i = 0; i < SLOTS; i++)
        if (!(h->buffer[i] = malloc(block_bytes))) {
            free_buffers(h);
            return NULL;
        }
    if (pthread_mutex_init(&h->mutex, NULL) != 0) {
        free_buffers(h);
        return NULL;
    }
    if (pthread_cond_init(&h->changed, NULL) != 0) {
        pthread_mutex_destroy(&h->mutex);
        free_buffers(h);
        return NULL;
    }
    if (pthread_create(&h->thread, NULL, hash_blocks, h) != 0) {
        pthread_cond_destroy(&h->changed);
        pthread_mutex_destroy(&h->mutex);
        free_buffers(h);
        return NULL;
    }
    return h;
}

unsigned char *cd_hash_behind_buffer(cd_hash_behind *h)
{
    pthread_mutex_lock(&h->mutex);
    while (h->submitted - h->hashed >= SLOTS) pthread_cond_wait(&h->changed, &h->mutex);
    unsigned char *free_slot = h->buffer[h->submitted % SLOTS];
    pthread_mutex_unlock(&h->mutex);
    return free_slot;
}

void cd_hash_behind_submit(cd_hash_behind *h, size_t len)
{
    pthread_mutex_lock(&h->mutex);
    h->length[h->submitted % SLOTS] = len;
    h->submitted++;
    pthread_cond_broadcast(&h->changed);
    pthread_mutex_unlock(&h->mutex);
}

void cd_hash_behind_finish(cd_hash_behind *h)
{
    if (!h) return;
    pthread_mutex_lock(&h->mutex);
    h->closing = 1;
    pthread_cond_broadcast(&h->changed);
    pthread_mutex_unlock(&h->mutex);
    pthread_join(h->thread, NULL);
    pthread_cond_destroy(&h->changed);
    pthread_mutex_destroy(&h->mutex);
    free_buffers(h);
}
