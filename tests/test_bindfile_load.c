/* Loading bind files of 64 MB of weights and more, whose checksum a thread of
 * its own computes behind the reader (src/bind/hash_behind.c): the same
 * weights and the same verdicts as the one-thread load, from a file and from
 * memory. */
#include "cagedeform.h"
#include "geometry.h"
#include "test.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define POINTS 410000 /* x 42 cage vertices x 4 bytes: 68.9 MB of weights, over the 64 MiB threshold */

static const char *large_path(void)
{
    static char path[512];
    snprintf(path, sizeof path, "%s/large_load.cgb", test_tmpdir());
    return path;
}

static int write_file(const char *path, const unsigned char *bytes, size_t size)
{
    FILE *f = fopen(path, "wb");
    if (!f) return 0;
    const int ok = fwrite(bytes, 1, size, f) == size;
    return fclose(f) == 0 && ok;
}

/* Every 997th point's weights and the last point's, bit for bit. */
static int same_weights(const cd_binding *a, const cd_binding *b, int m)
{
    double *ra = malloc(sizeof(double) * (size_t)m), *rb = malloc(sizeof(double) * (size_t)m);
    int same = ra && rb && cd_binding_point_count(b) == POINTS;
    for (int64_t i = 0; same && i < POINTS + 997; i += 997) {
        const int64_t point = i < POINTS ? i : POINTS - 1;
        same = cd_binding_weights(NULL, a, point, ra, (size_t)m) == CD_OK &&
               cd_binding_weights(NULL, b, point, rb, (size_t)m) == CD_OK &&
               memcmp(ra, rb, sizeof(double) * (size_t)m) == 0;
    }
    free(ra);
    free(rb);
    return same;
}

/* Loads bytes from a file and from memory: both CD_OK with b's weights, or
 * both refused with want in the message. */
static void expect_load(cd_context *ctx, const cd_binding *b, int m, const unsigned char *bytes, size_t size,
                        const char *want)
{
    CHECK(write_file(large_path(), bytes, size));
    cd_binding *from_file = NULL, *from_memory = NULL;
    const cd_status file_status = cd_binding_load(ctx, large_path(), &from_file);
    const int file_says = !want || strstr(cd_last_error(ctx), want) != NULL;
    const cd_status memory_status = cd_binding_deserialize(ctx, bytes, size, &from_memory);
    const int memory_says = !want || strstr(cd_last_error(ctx), want) != NULL;
    if (!want) {
        CHECK(file_status == CD_OK && memory_status == CD_OK);
        CHECK(from_file && same_weights(b, from_file, m));
        CHECK(from_memory && same_weights(b, from_memory, m));
    } else {
        CHECK(file_status == CD_ERR_INPUT && from_file == NULL && file_says);
        CHECK(memory_status == CD_ERR_INPUT && from_memory == NULL && memory_says);
    }
    cd_binding_destroy(from_file);
    cd_binding_destroy(from_memory);
}

static void set_threads(const char *count)
{
    if (count) setenv("POCL_MAX_PTHREAD_COUNT", count, 1);
    else unsetenv("POCL_MAX_PTHREAD_COUNT");
}

static void test_large_load(void)
{
    cd_context *ctx = NULL;
    CHECK(cd_context_create(NULL, &ctx, NULL, 0) == CD_OK);
    test_mesh c = geom_icosphere(1); /* 42 vertices */
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ctx, c.v, c.nv, c.t, c.nt, &cage, NULL) == CD_OK);
    unsigned seed = 11;
    double *p = malloc(sizeof(double) * 3 * POINTS);
    for (int i = 0; p && i < 3 * POINTS; i++) p[i] = geom_random(&seed, -0.5, 0.5);
    cd_binding *b = NULL;
    cd_status st = p && cage ? cd_bind(ctx, cage, p, POINTS, &b) : CD_ERR_MEMORY;
    if (st == CD_ERR_DEVICE) test_skip(cd_last_error(ctx));
    else CHECK(st == CD_OK);
    const size_t size = b ? (size_t)cd_binding_serialized_size(b) : 0;
    unsigned char *good = size ? malloc(size) : NULL, *bad = size ? malloc(size) : NULL;
    if (b && good && bad && cd_binding_serialize(ctx, b, good, size) == CD_OK) {
        const char *old = getenv("POCL_MAX_PTHREAD_COUNT");
        char *saved = old ? strdup(old) : NULL;
        const char *counts[] = {"1", "2", "3"}; /* hashed as read; behind the reader */
        for (int k = 0; k < 3; k++) {
            set_threads(counts[k]);
            expect_load(ctx, b, c.nv, good, size, NULL);
            /* a bit flipped in the first block of weights, and in the last (no padding: 42 x 4 bytes a point) */
            const size_t weights_start = size - (size_t)POINTS * (size_t)c.nv * 4, at[] = {weights_start + 5, size - 9};
            for (int j = 0; j < 2; j++) {
                memcpy(bad, good, size);
                bad[at[j]] ^= 0x04;
                expect_load(ctx, b, c.nv, bad, size, "corrupted");
            }
        }
        set_threads(saved);
        free(saved);
    }
    remove(large_path());
    free(good);
    free(bad);
    free(p);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    geom_free(&c);
    cd_context_destroy(ctx);
}

void register_bindfile_load_tests(void) { test_register("bindfile_load/large_hashed_behind", test_large_load); }
