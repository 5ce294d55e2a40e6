/* Page-cache bypassing writes through two buffers and a writer thread (see
 * direct_write.h). */
#define _GNU_SOURCE 1 /* O_DIRECT */
#include "core/direct_write.h"
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* 4096: the largest logical block size O_DIRECT asks alignment to on the
 * disks in use; 8 MB buffers: long enough requests for the device */
#define ALIGN 4096
#define BUFFER_BYTES ((size_t)8 << 20)

struct cd_direct_writer {
    int fd, flags; /* flags: the descriptor's own, restored at the end */
    int direct;    /* O_DIRECT is set */
    int bypassed;
    unsigned char *buf[2];
    int cur;
    size_t fill; /* bytes in buf[cur] */
    pthread_t thread;
    pthread_mutex_t lock;
    pthread_cond_t cond;
    const unsigned char *job; /* the buffer the thread writes, job_len bytes */
    size_t job_len;
    int busy, quit;
    int err; /* the first write error */
};

/* Leaves direct I/O (a refused or unaligned request): plain writes from here. */
static void leave_direct(cd_direct_writer *w)
{
    if (w->direct) (void)fcntl(w->fd, F_SETFL, w->flags);
    w->direct = 0;
}

/* Writes all of p; where direct I/O refuses a request (EINVAL: the file
 * system or the device wants another alignment) it goes on with plain
 * writes.  Only the thread that owns the descriptor at the time calls it. */
static int write_all(cd_direct_writer *w, const unsigned char *p, size_t len)
{
    while (len > 0) {
        ssize_t n = write(w->fd, p, len);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0 && errno == EINVAL && w->direct) {
            leave_direct(w);
            continue;
        }
        if (n <= 0) return n < 0 ? errno : EIO;
        if (w->direct) w->bypassed = 1;
        p += n, len -= (size_t)n;
        if (len % ALIGN) leave_direct(w); /* a short write: the rest is not aligned */
    }
    return 0;
}

static void *writer_thread(void *arg)
{
    cd_direct_writer *w = arg;
    pthread_mutex_lock(&w->lock);
    for (;;) {
        while (!w->busy && !w->quit) pthread_cond_wait(&w->cond, &w->lock);
        if (!w->busy) break;
        const unsigned char *p = w->job;
        const size_t len = w->job_len;
        const int failed = w->err != 0;
        pthread_mutex_unlock(&w->lock);
        const int err = failed ? 0 : write_all(w, p, len);
        pthread_mutex_lock(&w->lock);
        if (err && !w->err) w->err = err;
        w->busy = 0;
        pthread_cond_broadcast(&w->cond);
    }
    pthread_mutex_unlock(&w->lock);
    return NULL;
}

/* Waits until the thread has written its buffer; returns the first error. */
static int wait_idle(cd_direct_writer *w)
{
    pthread_mutex_lock(&w->lock);
    while (w->busy) pthread_cond_wait(&w->cond, &w->lock);
    const int err = w->err;
    pthread_mutex_unlock(&w->lock);
    return err;
}

cd_direct_writer *cd_direct_open(int fd)
{
    cd_direct_writer *w = calloc(1, sizeof *w);
    if (!w) return NULL;
    w->fd = fd;
    w->flags = fcntl(fd, F_GETFL);
    void *a = NULL, *b = NULL;
    if (w->flags < 0 || posix_memalign(&a, ALIGN, BUFFER_BYTES) != 0 || posix_memalign(&b, ALIGN, BUFFER_BYTES) != 0) {
        free(a);
        free(w);
        return NULL;
    }
    w->buf[0] = a, w->buf[1] = b;
    pthread_mutex_init(&w->lock, NULL);
    pthread_cond_init(&w->cond, NULL);
    if (pthread_create(&w->thread, NULL, writer_thread, w) != 0) {
        pthread_mutex_destroy(&w->lock);
        pthread_cond_destroy(&w->cond);
        free(a), free(b), free(w);
        return NULL;
    }
    /* refused where the file system cannot (tmpfs, some network file systems): plain writes */
    w->direct = lseek(fd, 0, SEEK_CUR) == 0 && fcntl(fd, F_SETFL, w->flags | O_DIRECT) == 0;
    return w;
}

/* Hands the full current buffer to the thread and fills the other. */
static void hand_over(cd_direct_writer *w)
{
    if (wait_idle(w)) { /* a write failed: nothing more is written, close reports it */
        w->fill = 0;
        return;
    }
    pthread_mutex_lock(&w->lock);
    w->job = w->buf[w->cur];
    w->job_len = w->fill;
    w->busy = 1;
    pthread_cond_broadcast(&w->cond);
    pthread_mutex_unlock(&w->lock);
    w->cur ^= 1;
    w->fill = 0;
}

void cd_direct_put(cd_direct_writer *w, const void *data, size_t len)
{
    const unsigned char *p = data;
    while (len > 0) {
        const size_t n = BUFFER_BYTES - w->fill < len ? BUFFER_BYTES - w->fill : len;
        memcpy(w->buf[w->cur] + w->fill, p, n);
        w->fill += n, p += n, len -= n;
        if (w->fill == BUFFER_BYTES) hand_over(w);
    }
}

void *cd_direct_reserve(cd_direct_writer *w, size_t len)
{
    return BUFFER_BYTES - w->fill >= len ? w->buf[w->cur] + w->fill : NULL;
}

void cd_direct_commit(cd_direct_writer *w, size_t len)
{
    w->fill += len;
    if (w->fill == BUFFER_BYTES) hand_over(w);
}

int cd_direct_close(cd_direct_writer *w, int *bypassed)
{
    int err = wait_idle(w);
    pthread_mutex_lock(&w->lock);
    w->quit = 1;
    pthread_cond_broadcast(&w->cond);
    pthread_mutex_unlock(&w->lock);
    pthread_join(w->thread, NULL);
    /* the tail: its aligned part directly, the rest (under a block) plainly */
    const size_t aligned = w->direct ? w->fill / ALIGN * ALIGN : 0;
    if (!err && aligned) err = write_all(w, w->buf[w->cur], aligned);
    leave_direct(w);
    if (!err) err = write_all(w, w->buf[w->cur] + aligned, w->fill - aligned);
    if (bypassed) *bypassed = w->bypassed;
    pthread_mutex_destroy(&w->lock);
    pthread_cond_destroy(&w->cond);
    free(w->buf[0]), free(w->buf[1]), free(w);
    return err;
}
