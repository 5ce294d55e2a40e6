/* Large arrays written once, fresh, by the kernels' threads (weights,
 * packed points): from 4 MB up, 2 MB aligned and backed by transparent huge
 * pages where the kernel offers them (madvise mode).  First touch then
 * costs a fault per 2 MB instead of per 4 KB (2-5 us each on the virtual
 * machines this is developed on): the packing of dragon-44's points took
 * 1.25 ms against 2.0.  Streaming reads miss the TLB less.  (The copy of
 * the points in double stays on malloc: with huge pages its two threads
 * queue on the same 2 MB faults, 2.4-3.1 ms against 1.3-1.4.) */
#define _DEFAULT_SOURCE 1 /* madvise */
#include "internal.h"
#include <stdlib.h>
#include <sys/mman.h>

void *cd_malloc_large(size_t count, size_t size)
{
    if (size && count > (size_t)-1 / size) return NULL;
    const size_t bytes = count * size, huge = (size_t)2 << 20;
    void *p = NULL;
    if (bytes >= 2 * huge) {
        if (bytes > (size_t)-1 - huge) return NULL;
        const size_t rounded = (bytes + huge - 1) / huge * huge;
        if (posix_memalign(&p, huge, rounded) != 0) return NULL;
#ifdef MADV_HUGEPAGE
        madvise(p, rounded, MADV_HUGEPAGE);
#endif
        return p;
    }
    return posix_memalign(&p, 128, bytes ? bytes : 128) == 0 ? p : NULL;
}
