/* cd_malloc_large (src/core/large_alloc.c): 128-byte aligned blocks of any
 * size, NULL where the size overflows, and, on glibc's heap, a freed block
 * of a size taken again: the bind after a freed binding must not fault in
 * fresh pages (a 2 MB alignment had made glibc map every block afresh). */
#include "internal.h"
#include "test.h"
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#if defined(__SANITIZE_ADDRESS__)
#define SANITIZED_MALLOC 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SANITIZED_MALLOC 1
#endif
#endif

static void test_aligned_and_bounded(void)
{
    const size_t sizes[] = {0, 1, 4095, 4096, (size_t)4 << 20, ((size_t)4 << 20) - 1, ((size_t)9 << 20) + 12345};
    for (size_t i = 0; i < sizeof sizes / sizeof *sizes; i++) {
        unsigned char *p = cd_malloc_large(sizes[i], 1);
        CHECK(p != NULL);
        if (!p) continue;
        CHECK((uintptr_t)p % 128 == 0);
        if (sizes[i]) p[0] = 1, p[sizes[i] - 1] = 2; /* the whole block is the caller's */
        free(p);
    }
    CHECK(cd_malloc_large((size_t)-1 / 2, 4) == NULL);   /* count x size overflows */
    CHECK(cd_malloc_large((size_t)-1 - 100, 1) == NULL); /* rounded up, it would wrap */
}

static void test_reused_after_free(void)
{
#if defined(__GLIBC__) && (__GLIBC__ > 2 || __GLIBC_MINOR__ >= 33) && !defined(SANITIZED_MALLOC)
    int reused = 0, sizes = 0;
    for (size_t bytes = (size_t)4 << 20; bytes < ((size_t)30 << 20); bytes += 1234567 + 97 * (sizes % 41)) {
        sizes++;
        /* the first block of a size may be mapped; freeing it raises glibc's
         * threshold, so the next ones come from the heap (its mapped bytes,
         * hblkhd, do not grow), where the freed pages are taken again */
        free(cd_malloc_large(bytes, 1));
        free(cd_malloc_large(bytes, 1));
        const size_t mapped = mallinfo2().hblkhd;
        void *again = cd_malloc_large(bytes, 1);
        reused += again != NULL && mallinfo2().hblkhd == mapped;
        free(again);
    }
    fprintf(stderr, "    %d of %d sizes from 4 to 30 MB: taken again from the heap, not mapped afresh\n", reused,
            sizes);
    CHECK(reused == sizes);
#else
    test_skip("glibc 2.33 or later only (mallinfo2), not under a sanitizer's allocator");
#endif
}

void register_large_alloc_tests(void)
{
    test_register("large_alloc/aligned_and_bounded", test_aligned_and_bounded);
    test_register("large_alloc/reused_after_free", test_reused_after_free);
}
