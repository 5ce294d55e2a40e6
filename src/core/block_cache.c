/* A context's spare weight block (internal.h, cd_block_cache): the weights
 * of the last binding destroyed, kept for the context's next bind of about
 * the same size.
 *
 * Why: a bind writes every byte of its weights, and fresh pages cost the
 * kernel (and, on the virtual machines this is developed on, the host) a
 * fault and a zeroing each.  glibc gives a freed block from 32 MB up back
 * to the system at once, so a program that binds again (an edited cage, a
 * benchmark) paid for its weights' pages on every bind:
 * igea-11264's 378 MB of weights took 0.77 s a bind fresh and 0.29 s in
 * reused pages.  The kept block's pages are marked MADV_FREE: the system
 * takes them back if it runs short of memory (they then fault in again,
 * zeroed), and otherwise they are written again without a fault.  Only
 * blocks above 32 MB, which glibc would have handed back: it keeps smaller
 * ones in its heap as they are, and there the lazy free cost more than it
 * saved (igea-44's 13 MB: 7.8-7.9 ms a bind against 6.8).
 *
 * Lock-free (one atomic exchange of the kept block's record): a binding may
 * be destroyed on another thread than its context's, and the context's
 * child after fork() must not find a lock held.  Reference counted: a
 * binding may outlive its context; after cd_block_cache_close the blocks
 * given are freed at once. */
#define _DEFAULT_SOURCE 1 /* madvise */
#include "internal.h"
#include <stdint.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <unistd.h>

#define CD_GLIBC_MMAP_THRESHOLD_MAX ((size_t)32 << 20) /* its DEFAULT_MMAP_THRESHOLD_MAX on 64-bit */

typedef struct {
    void *block;
    size_t bytes;
} kept_block;

struct cd_block_cache {
    kept_block *kept; /* NULL: none */
    int refs, closed;
};

static void free_kept(kept_block *k)
{
    if (!k) return;
    free(k->block);
    free(k);
}

cd_block_cache *cd_block_cache_create(void)
{
    cd_block_cache *c = calloc(1, sizeof *c);
    if (c) c->refs = 1;
    return c;
}

cd_block_cache *cd_block_cache_ref(cd_block_cache *c)
{
    if (c) __atomic_add_fetch(&c->refs, 1, __ATOMIC_RELAXED);
    return c;
}

void cd_block_cache_unref(cd_block_cache *c)
{
    if (!c || __atomic_sub_fetch(&c->refs, 1, __ATOMIC_ACQ_REL) != 0) return;
    free_kept(c->kept);
    free(c);
}

void cd_block_cache_drop(cd_block_cache *c)
{
    if (c) free_kept(__atomic_exchange_n(&c->kept, NULL, __ATOMIC_ACQ_REL));
}

void cd_block_cache_close(cd_block_cache *c)
{
    if (!c) return;
    __atomic_store_n(&c->closed, 1, __ATOMIC_RELEASE);
    cd_block_cache_drop(c);
}

void *cd_block_cache_take(cd_block_cache *c, size_t bytes, size_t *capacity)
{
    kept_block *k = c ? __atomic_exchange_n(&c->kept, NULL, __ATOMIC_ACQ_REL) : NULL;
    if (!k) return NULL;
    /* big enough and at most a quarter more: a much larger block would
     * hold memory the binding does not use for as long as it lives */
    if (k->bytes < bytes || k->bytes - bytes > bytes / 4) {
        free_kept(k); /* before the caller allocates anew: one block at a time */
        return NULL;
    }
    void *block = k->block;
    *capacity = k->bytes;
    free(k);
    return block;
}

/* The whole pages inside block (glibc's records lie outside it). */
static void mark_free(void *block, size_t bytes)
{
#ifdef MADV_FREE
    const long size = sysconf(_SC_PAGESIZE);
    if (size <= 0) return;
    const uintptr_t page = (uintptr_t)size, first = ((uintptr_t)block + page - 1) / page * page;
    const uintptr_t end = ((uintptr_t)block + bytes) / page * page;
    if (end > first) madvise((void *)first, end - first, MADV_FREE);
#else
    (void)block, (void)bytes;
#endif
}

void cd_block_cache_give(cd_block_cache *c, void *block, size_t bytes)
{
    kept_block *k = NULL;
    if (!block) return;
    if (!c || bytes < CD_BLOCK_CACHE_MIN || __atomic_load_n(&c->closed, __ATOMIC_ACQUIRE) || !(k = malloc(sizeof *k))) {
        free(block);
        return;
    }
    if (bytes > CD_GLIBC_MMAP_THRESHOLD_MAX) mark_free(block, bytes);
    k->block = block;
    k->bytes = bytes;
    free_kept(__atomic_exchange_n(&c->kept, k, __ATOMIC_ACQ_REL));
    if (__atomic_load_n(&c->closed, __ATOMIC_ACQUIRE)) /* closed meanwhile: not kept after all */
        free_kept(__atomic_exchange_n(&c->kept, NULL, __ATOMIC_ACQ_REL));
}
