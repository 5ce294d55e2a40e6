/* Large arrays written once by the kernels' threads (weights, packed
 * points): 128-byte aligned (OpenCL zero-copy), the whole 2 MB pages inside
 * them from 4 MB up marked for transparent huge pages (madvise mode): a
 * first touch then faults per 2 MB instead of per 4 KB (2-5 us each on the
 * virtual machines this is developed on; the packing of dragon-44's points
 * took 1.25 ms against 2.0), and streaming reads miss the TLB less.
 *
 * Not 2 MB aligned: glibc serves an allocation below its mmap threshold
 * (raised, up to 32 MB, to the size of the last mapped block freed) from
 * its heap, so a bind after a freed binding of the same size reuses its
 * pages.  A 2 MB alignment asks for 2 MB more than the block it frees, so
 * every bind mapped fresh pages, which this guest faults in at 1-2 GB/s.
 * Medians of 15 binds in one process (2 alternating rounds): horse-98
 * 13.3-13.9 -> 9.0-9.5 ms, cactus-68 10.8 -> 5.6-5.8, smpl-woman-704
 * 10.0-10.4 -> 5.6-6.6, animal-808 41-42 -> 34-35.
 * (The copy of the points in double stays on malloc: with huge pages its
 * two threads queue on the same 2 MB faults, 2.4-3.1 ms against 1.3-1.4.) */
#define _DEFAULT_SOURCE 1 /* madvise */
#include "internal.h"
#include <stdint.h>
#include <stdlib.h>
#include <sys/mman.h>

void *cd_malloc_large(size_t count, size_t size)
{
    if (size && count > (size_t)-1 / size) return NULL;
    const size_t bytes = count * size, huge = (size_t)2 << 20;
    void *p = NULL;
    /* from 4 MB up, 512 bytes short of whole 4 KB pages: what glibc adds for
     * the alignment then stays inside the block's last page, so the freed
     * block raises the threshold above the next request of the same size
     * (without it, 3% of sizes were mapped afresh every time) */
    const size_t asked = bytes >= 2 * huge ? (bytes + 512 + 4095) / 4096 * 4096 - 512 : bytes;
    if (asked < bytes || posix_memalign(&p, 128, asked ? asked : 128) != 0) return NULL;
#ifdef MADV_HUGEPAGE
    if (bytes >= 2 * huge) { /* the whole 2 MB pages inside it */
        const uintptr_t first = ((uintptr_t)p + huge - 1) / huge * huge, end = ((uintptr_t)p + bytes) / huge * huge;
        if (end > first) madvise((void *)first, end - first, MADV_HUGEPAGE);
    }
#endif
    return p;
}
