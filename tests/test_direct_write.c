/* Page-cache bypassing writes (src/core/direct_write.c) and the large bind
 * files written through them: the same bytes on every path. */
#define _GNU_SOURCE 1 /* O_DIRECT in the failure test */
#include "cagedeform.h"
#include "core/direct_write.h"
#include "geometry.h"
#include "test.h"
#include <fcntl.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static char *tmp_file(const char *name)
{
    static char buf[2][512];
    static int k;
    char *p = buf[k++ % 2];
    snprintf(p, 512, "%s/%s", test_tmpdir(), name);
    return p;
}

/* The file's len bytes from offset, compared with want. */
static int file_holds(const char *path, long offset, const unsigned char *want, size_t len)
{
    FILE *f = fopen(path, "rb");
    if (!f) return 0;
    unsigned char *got = malloc(len);
    int ok = got && fseek(f, offset, SEEK_SET) == 0 && fread(got, 1, len, f) == len && !memcmp(got, want, len);
    free(got);
    fclose(f);
    return ok;
}

/* A pattern in pieces of awkward sizes (1 byte, a block and one, more than
 * a buffer), every other piece written in place (cd_direct_reserve and
 * commit) where the buffer has room for it, else put: both paths and the
 * fallback where a piece would straddle the buffer's end (8 MB). */
static size_t put_pattern(cd_direct_writer *w, unsigned char *data, size_t total)
{
    static const size_t pieces[] = {1, 4097, 3, 8u << 20, 12345, (8u << 20) + 7, 5000000};
    unsigned seed = 7;
    for (size_t i = 0; i < total; i++) data[i] = (unsigned char)(geom_random(&seed, 0, 256));
    size_t at = 0, in_place = 0, refused = 0;
    for (int k = 0; at < total; k = (k + 1) % 7) {
        size_t n = pieces[k] < total - at ? pieces[k] : total - at;
        void *room = k % 2 ? cd_direct_reserve(w, n) : NULL;
        if (room) memcpy(room, data + at, n), cd_direct_commit(w, n), in_place++;
        else cd_direct_put(w, data + at, n), refused += k % 2;
        at += n;
    }
    CHECK(in_place > 0 && (total < ((size_t)8 << 20) || refused > 0));
    CHECK(cd_direct_reserve(w, ((size_t)8 << 20) + 1) == NULL); /* more than a buffer never fits */
    return at;
}

/* 1 if the test directory's file system takes O_DIRECT (ext4, xfs, tmpfs from Linux 6.6). */
static int direct_supported(void)
{
    const char *path = tmp_file("probe.bin");
    int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC | O_DIRECT, 0644);
    if (fd < 0) return 0;
    void *block = NULL;
    int ok = posix_memalign(&block, 4096, 4096) == 0;
    if (ok) memset(block, 0, 4096);
    ok = ok && write(fd, block, 4096) == 4096;
    free(block);
    close(fd);
    unlink(path);
    return ok;
}

static void test_same_bytes(void)
{
    const int direct = direct_supported();
    /* a tail under a block, a tail of whole blocks, exactly two buffers */
    static const size_t totals[] = {(size_t)20 << 20 | 777, (size_t)19 << 20, (size_t)16 << 20, 10};
    unsigned char *data = malloc((size_t)21 << 20);
    for (int k = 0; k < 4; k++) {
        const char *path = tmp_file("direct.bin");
        int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        CHECK(fd >= 0);
        cd_direct_writer *w = cd_direct_open(fd);
        CHECK(w != NULL);
        if (!w) break;
        size_t n = put_pattern(w, data, totals[k]);
        int bypassed = -1;
        CHECK(cd_direct_close(w, &bypassed) == 0);
        CHECK(bypassed == (direct && totals[k] >= 4096)); /* whole blocks went around the page cache */
        /* the descriptor works as before: plain writes at the end */
        CHECK(write(fd, "end", 3) == 3);
        CHECK((fcntl(fd, F_GETFL) & O_DIRECT) == 0);
        close(fd);
        CHECK(test_file_size(path) == (long)n + 3);
        CHECK(file_holds(path, 0, data, n));
        CHECK(file_holds(path, (long)n, (const unsigned char *)"end", 3));
    }
    free(data);
}

/* Not at offset 0 (or where O_DIRECT is refused): plain writes, the same bytes. */
static void test_plain_path(void)
{
    const char *path = tmp_file("plain.bin");
    int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    CHECK(fd >= 0 && write(fd, "x", 1) == 1);
    cd_direct_writer *w = cd_direct_open(fd);
    CHECK(w != NULL);
    if (!w) return;
    const size_t total = ((size_t)9 << 20) + 5;
    unsigned char *data = malloc(total);
    put_pattern(w, data, total);
    int bypassed = -1;
    CHECK(cd_direct_close(w, &bypassed) == 0);
    CHECK(bypassed == 0);
    close(fd);
    CHECK(test_file_size(path) == (long)total + 1);
    CHECK(file_holds(path, 1, data, total));
    free(data);
}

/* A descriptor that cannot be written: the error comes back from close. */
static void test_write_error(void)
{
    const char *path = tmp_file("readonly.bin");
    int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) close(fd);
    fd = open(path, O_RDONLY);
    CHECK(fd >= 0);
    cd_direct_writer *w = cd_direct_open(fd);
    CHECK(w != NULL);
    if (!w) return;
    unsigned char *data = malloc((size_t)17 << 20);
    put_pattern(w, data, (size_t)17 << 20);
    CHECK(cd_direct_close(w, NULL) != 0);
    close(fd);
    free(data);
}

/* A bind file above the direct-write threshold (64 MB): the file holds the
 * bytes cd_binding_serialize makes, and loads back to the same weights. */
static void test_large_bind_file(void)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = CD_BACKEND_REFERENCE;
    o.precision = CD_PRECISION_SINGLE;
    cd_context *ctx = NULL;
    CHECK(cd_context_create(&o, &ctx, NULL, 0) == CD_OK);
    test_mesh c = geom_icosphere(2); /* 162 vertices */
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ctx, c.v, c.nv, c.t, c.nt, &cage, NULL) == CD_OK);
    const int n = 110000; /* 110,000 x 162 floats: 71 MB */
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    unsigned seed = 3;
    for (int i = 0; i < 3 * n; i++) p[i] = geom_random(&seed, -0.5, 0.5);
    cd_binding *b = NULL;
    CHECK(cd_bind(ctx, cage, p, n, &b) == CD_OK);
    if (b) {
        const uint64_t size = cd_binding_serialized_size(b);
        CHECK(size > ((uint64_t)64 << 20));
        unsigned char *mem = malloc(size);
        CHECK(cd_binding_serialize(ctx, b, mem, size) == CD_OK);
        const char *path = tmp_file("large.cgb");
        CHECK(cd_binding_save(ctx, b, path) == CD_OK);
        CHECK(test_file_size(path) == (long)size);
        CHECK(file_holds(path, 0, mem, size));
        cd_binding *back = NULL;
        CHECK(cd_binding_load(ctx, path, &back) == CD_OK);
        CHECK(back && cd_binding_point_count(back) == n);
        unlink(path);
        cd_binding_destroy(back);
        free(mem);
    }
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    geom_free(&c);
    free(p);
    cd_context_destroy(ctx);
}

void register_direct_write_tests(void)
{
    test_register("direct_write/same_bytes", test_same_bytes);
    test_register("direct_write/plain_path", test_plain_path);
    test_register("direct_write/write_error", test_write_error);
    test_register("direct_write/large_bind_file", test_large_bind_file);
}
