/* libFuzzer harness for the bind-file reader (src/bindfile.c):
 * cd_binding_deserialize on the buffer and cd_binding_load on the same
 * bytes as a file (a memfd seen as /proc/self/fd/N).
 *
 * Most mutations break the FNV-1a checksum, so every input is tried twice:
 * as it is, and with the checksum field (offset 48) recomputed over the
 * payload, which lets the structural checks after the checksum be reached.
 * Findings besides sanitizer reports and crashes (abort()):
 *  - the buffer and the file reader disagree (one accepts, or the statuses
 *    differ);
 *  - a refusal without a message, or with a status other than bad input,
 *    memory or (file reader only) i/o;
 *  - an accepted binding with indices out of range, or that
 *    cd_binding_check_cage refuses against its own rest cage, or whose
 *    re-serialisation differs from the input (header fields and payload);
 *  - cd_evaluate (reference backend) failing on an accepted binding. */
#define _GNU_SOURCE
#include "cagedeform.h"
#define CAGE_LEN(b) (3 * (size_t)cd_binding_cage_vertex_count(b))
/* the same for solver targets and mesh positions */
#define TARGETS_LEN(s) (3 * (size_t)cd_solver_handle_count(s))
#define MESH_LEN(m) (3 * (size_t)cd_mesh_vertex_count(m))
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

static int memfd = -1;
static char in_path[64];
static cd_context *ctx;

static void finding(const char *what, const char *detail)
{
    fprintf(stderr, "fuzz_bindfile: FINDING: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    abort();
}

static void setup(void)
{
    memfd = memfd_create("fuzz_bindfile_input", 0);
    if (memfd < 0) {
        perror("memfd_create");
        exit(1);
    }
    snprintf(in_path, sizeof in_path, "/proc/self/fd/%d", memfd);
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = CD_BACKEND_REFERENCE;
    o.memory_limit = (size_t)256 << 20; /* a valid header may ask for this much, no more */
    char err[256];
    if (cd_context_create(&o, &ctx, err, sizeof err) != CD_OK) {
        fprintf(stderr, "%s\n", err);
        exit(1);
    }
}

static int write_input(const uint8_t *data, size_t size)
{
    if (ftruncate(memfd, 0) != 0) return 0;
    size_t off = 0;
    while (off < size) {
        ssize_t w = pwrite(memfd, data + off, size - off, (off_t)off);
        if (w <= 0) return 0;
        off += (size_t)w;
    }
    return 1;
}

/* FNV-1a 64 over the payload read as little-endian 64-bit words (zero
 * padded), as docs/formats.md "Bind file" defines it. */
static uint64_t payload_checksum(const uint8_t *p, size_t len)
{
    uint64_t h = 0xcbf29ce484222325ull;
    for (size_t i = 0; i < len; i += 8) {
        uint8_t w8[8] = {0};
        memcpy(w8, p + i, len - i < 8 ? len - i : 8);
        uint64_t w = 0;
        for (int k = 7; k >= 0; k--) w = (w << 8) | w8[k];
        h = (h ^ w) * 0x100000001b3ull;
    }
    return h;
}

static void check_binding(const cd_binding *b, const uint8_t *data, size_t size)
{
    int64_t n = cd_binding_point_count(b);
    int32_t m = cd_binding_cage_vertex_count(b), t = cd_binding_cage_triangle_count(b);
    if (n < 1 || m < 4 || t < 4) finding("accepted binding with implausible counts", NULL);
    const int32_t *ct = cd_binding_cage_triangles(b);
    for (int64_t i = 0; i < 3 * (int64_t)t; i++)
        if (ct[i] < 0 || ct[i] >= m) finding("accepted cage triangle index out of range", NULL);
    int64_t f = 0;
    const int32_t *mt = cd_binding_triangles(b, &f);
    for (int64_t i = 0; i < 3 * f; i++)
        if (mt[i] < 0 || mt[i] >= n) finding("accepted model triangle index out of range", NULL);
    const double *rp = cd_binding_rest_points(b);
    for (int64_t i = 0; i < 3 * n; i++)
        if (!isfinite(rp[i])) finding("accepted non-finite rest point", NULL);
    const double *rc = cd_binding_rest_cage(b);
    int rest_finite = 1;
    for (int64_t i = 0; i < 3 * (int64_t)m; i++) rest_finite &= isfinite(rc[i]) != 0;
    cd_status st = cd_binding_check_cage(ctx, b, rc, m, ct, t);
    if (rest_finite && st != CD_OK) finding("cd_binding_check_cage refuses the binding's own cage", cd_last_error(ctx));
    if (!rest_finite && st != CD_ERR_INPUT) finding("cd_binding_check_cage accepts a non-finite cage", NULL);

    /* re-serialise: same counts, same payload, same checksum */
    uint64_t need = cd_binding_serialized_size(b);
    if (need != size) finding("serialized size differs from the input size", NULL);
    uint8_t *again = malloc(need);
    if (!again) abort();
    st = cd_binding_serialize(ctx, b, again, need);
    if (st != CD_OK) finding("cd_binding_serialize failed", cd_last_error(ctx));
    /* bytes 56..63 are reserved (not checked by the reader); the padding
     * after the weights is covered by the checksum */
    if (memcmp(again, data, 56) != 0 || memcmp(again + 64, data + 64, size - 64) != 0) {
        /* only the zero padding may differ, and then the checksum with it */
        size_t used = 64 + (size_t)m * 24 + (size_t)t * 12 + (size_t)n * 24 + (size_t)f * 12 +
                      (size_t)n * (size_t)m * (cd_binding_precision(b) == CD_PRECISION_DOUBLE ? 8 : 4);
        if (memcmp(again, data, 48) != 0 || used > size || memcmp(again + 64, data + 64, used - 64) != 0)
            finding("re-serialised binding differs from the input", NULL);
    }
    free(again);

    if ((uint64_t)n * (uint64_t)m <= 100000 && rest_finite) {
        double *out = malloc(sizeof(double) * 3 * (size_t)n);
        if (!out) abort();
        st = cd_evaluate(ctx, b, rc, CAGE_LEN(b), out, 3 * (size_t)n);
        if (st != CD_OK) finding("cd_evaluate failed on an accepted binding", cd_last_error(ctx));
        free(out);
    }
}

static void one(const uint8_t *data, size_t size)
{
    cd_binding *b = NULL;
    cd_status st = cd_binding_deserialize(ctx, data, size, &b);
    char msg[2048];
    snprintf(msg, sizeof msg, "%s", cd_last_error(ctx));
    if (st != CD_OK) {
        if (b) finding("deserialize set *out on failure", NULL);
        if (st != CD_ERR_INPUT && st != CD_ERR_MEMORY) finding("deserialize: unexpected status", msg);
        if (!msg[0]) finding("deserialize refused without a message", NULL);
    } else {
        check_binding(b, data, size);
    }
    if (write_input(data, size)) {
        cd_binding *fb = NULL;
        cd_status fst = cd_binding_load(ctx, in_path, &fb);
        if (fst != st) {
            char both[4200];
            snprintf(both, sizeof both, "buffer: %s (%s); file: %s (%s)", cd_status_name(st), msg, cd_status_name(fst),
                     cd_last_error(ctx));
            finding("cd_binding_load and cd_binding_deserialize disagree", both);
        }
        if (fst != CD_OK && !strstr(cd_last_error(ctx), in_path))
            finding("cd_binding_load refusal without the file name", cd_last_error(ctx));
        cd_binding_destroy(fb);
    }
    cd_binding_destroy(b);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (memfd < 0) setup();
    one(data, size);
    if (size >= 64) {
        uint8_t *fixed = malloc(size);
        if (!fixed) abort();
        memcpy(fixed, data, size);
        uint64_t h = payload_checksum(fixed + 64, size - 64);
        for (int k = 0; k < 8; k++) fixed[48 + k] = (uint8_t)(h >> (8 * k));
        if (memcmp(fixed + 48, data + 48, 8) != 0) one(fixed, size);
        free(fixed);
    }
    return 0;
}
