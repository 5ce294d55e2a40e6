/* libFuzzer harness for handle-space bind files (format version 2,
 * src/bind/handle_file.c): cd_handle_binding_load on the bytes as a file (a
 * memfd seen as /proc/self/fd/N, as fuzz_bindfile.c), beside
 * cd_bind_file_kind and cd_binding_load on the same file; an accepted binding
 * is posed and saved again.
 *
 * Most mutations break the FNV-1a checksum, so every input is tried twice:
 * as it is, and with the checksum field (offset 48) recomputed over the
 * payload, which lets the structural checks after the checksum be reached.
 * Findings besides sanitizer reports and crashes (abort()):
 *  - a refusal without a message, without the file name, with *out set, or
 *    with a status other than bad input, memory or i/o;
 *  - cd_bind_file_kind disagreeing with the loaders (an accepted file that is
 *    not of kind handles; a weights file refused without naming
 *    cd_binding_load), or both loaders accepting one file;
 *  - an accepted binding with implausible counts, indices out of range or
 *    repeated handles, non-finite points, or a solver other than a valid
 *    Laplacian;
 *  - a pose for the rest targets other than the base positions exactly; a
 *    pose for moved targets, given in reverse order, failing or not finite,
 *    or differing from the same pose in bind order; a pose for another
 *    handle set or too few targets accepted;
 *  - a saved copy that differs from the input (header and payload; only
 *    the zero padding, and with it the checksum, may differ), or that loads
 *    into a binding posing differently. */
#define _GNU_SOURCE
#include "cagedeform.h"
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

static int memfd = -1;
static char in_path[64];
static char out_dir[64];
static char out_path[96];
static cd_context *ctx;

static void finding(const char *what, const char *detail)
{
    fprintf(stderr, "fuzz_handle_bindfile: FINDING: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    abort();
}

static void cleanup(void)
{
    unlink(out_path);
    rmdir(out_dir);
}

static void setup(void)
{
    memfd = memfd_create("fuzz_handle_bindfile_input", 0);
    if (memfd < 0) {
        perror("memfd_create");
        exit(1);
    }
    snprintf(in_path, sizeof in_path, "/proc/self/fd/%d", memfd);
    snprintf(out_dir, sizeof out_dir, "%s/fuzz_hb_XXXXXX", access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp");
    if (!mkdtemp(out_dir)) {
        perror("mkdtemp");
        exit(1);
    }
    snprintf(out_path, sizeof out_path, "%s/again.cgb", out_dir);
    atexit(cleanup);
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = CD_BACKEND_REFERENCE;
    o.memory_limit = (size_t)256 << 20;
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

static void check_structure(const cd_handle_binding *hb)
{
    int64_t n = cd_handle_binding_point_count(hb), h = cd_handle_binding_handle_count(hb);
    int64_t m = cd_handle_binding_cage_vertex_count(hb), t = cd_handle_binding_cage_triangle_count(hb);
    if (n < 1 || m < 4 || t < 4 || h < 1 || h > m) finding("accepted binding with implausible counts", NULL);
    const int32_t *ct = cd_handle_binding_cage_triangles(hb);
    for (int64_t i = 0; i < 3 * t; i++)
        if (ct[i] < 0 || ct[i] >= m) finding("accepted cage triangle index out of range", NULL);
    int64_t f = 0;
    const int32_t *mt = cd_handle_binding_triangles(hb, &f);
    for (int64_t i = 0; i < 3 * f; i++)
        if (mt[i] < 0 || mt[i] >= n) finding("accepted model triangle index out of range", NULL);
    const int32_t *hs = cd_handle_binding_handles(hb);
    unsigned char *seen = calloc((size_t)m, 1);
    if (!seen) abort();
    for (int64_t i = 0; i < h; i++) {
        if (hs[i] < 0 || hs[i] >= m || seen[hs[i]]) finding("accepted handle out of range or repeated", NULL);
        seen[hs[i]] = 1;
    }
    free(seen);
    const double *rp = cd_handle_binding_rest_points(hb), *rc = cd_handle_binding_rest_cage(hb), *base = NULL;
    for (int64_t i = 0; i < 3 * n; i++)
        if (!isfinite(rp[i])) finding("accepted non-finite rest point", NULL);
    for (int64_t i = 0; i < 3 * m; i++)
        if (!isfinite(rc[i])) finding("accepted non-finite rest cage", NULL);
    const float *r = cd_handle_binding_responses(hb, &base);
    int64_t fields = cd_handle_binding_separable(hb) ? h : 9 * h;
    for (int64_t i = 0; i < n * fields; i++)
        if (!isfinite(r[i])) finding("accepted non-finite response", NULL);
    for (int64_t i = 0; i < 3 * n; i++)
        if (!isfinite(base[i])) finding("accepted non-finite base position", NULL);
    cd_solver_options so;
    cd_handle_binding_solver(hb, &so);
    if (so.method != CD_METHOD_LAPLACIAN ||
        (so.laplacian != CD_LAPLACIAN_UNIFORM && so.laplacian != CD_LAPLACIAN_COTAN) ||
        (so.exact != 0 && so.exact != 1) || !isfinite(so.weight) || so.weight <= 0)
        finding("accepted binding with an invalid solver", NULL);
}

/* The moved targets' offset from the rest targets. */
static double offset(int64_t handle, int c) { return 0.25 * (double)(c + 1) - 0.1 * (double)(handle % 5); }

/* Poses: rest targets give the base exactly; moved targets in reverse order equal bind order. */
static void check_poses(const cd_handle_binding *hb, double **posed)
{
    int64_t n = cd_handle_binding_point_count(hb), h = cd_handle_binding_handle_count(hb);
    const int32_t *hs = cd_handle_binding_handles(hb);
    const double *rc = cd_handle_binding_rest_cage(hb), *base = NULL;
    cd_handle_binding_responses(hb, &base);
    double *t = malloc(sizeof(double) * 3 * (size_t)h), *rt = malloc(sizeof(double) * 3 * (size_t)h);
    int32_t *rh = malloc(sizeof(int32_t) * (size_t)h);
    double *a = malloc(sizeof(double) * 3 * (size_t)n), *b = malloc(sizeof(double) * 3 * (size_t)n);
    float *af = malloc(sizeof(float) * 3 * (size_t)n);
    if (!t || !rt || !rh || !a || !b || !af) abort();
    for (int64_t i = 0; i < h; i++)
        for (int c = 0; c < 3; c++) t[3 * i + c] = rc[3 * (size_t)hs[i] + (size_t)c];
    if (cd_handle_binding_pose(ctx, hb, hs, t, h, a, 3 * (size_t)n) != CD_OK)
        finding("pose for the rest targets failed", cd_last_error(ctx));
    for (int64_t i = 0; i < 3 * n; i++) /* == rather than bytes: base -0 plus a zero offset is +0 */
        if (a[i] != base[i]) finding("pose for the rest targets is not the base", NULL);
    for (int64_t i = 0; i < h; i++) {
        rh[i] = hs[h - 1 - i];
        for (int c = 0; c < 3; c++) {
            t[3 * i + c] += offset(i, c);
            rt[3 * (h - 1 - i) + c] = t[3 * i + c];
        }
    }
    if (cd_handle_binding_pose(ctx, hb, hs, t, h, a, 3 * (size_t)n) != CD_OK)
        finding("pose for moved targets failed", cd_last_error(ctx));
    if (cd_handle_binding_pose(ctx, hb, rh, rt, h, b, 3 * (size_t)n) != CD_OK)
        finding("pose for moved targets in reverse order failed", cd_last_error(ctx));
    if (memcmp(a, b, sizeof(double) * 3 * (size_t)n) != 0) finding("pose depends on the order of the targets", NULL);
    for (int64_t i = 0; i < 3 * n; i++)
        if (!isfinite(a[i])) finding("pose of finite targets is not finite", NULL);
    if (cd_handle_binding_pose_f(ctx, hb, hs, t, h, af, 3 * (size_t)n) != CD_OK)
        finding("pose_f for moved targets failed", cd_last_error(ctx));
    if (h > 1 && cd_handle_binding_pose(ctx, hb, hs, t, h - 1, b, 3 * (size_t)n) != CD_ERR_INPUT)
        finding("pose with too few targets not refused as bad input", NULL);
    int32_t keep = rh[0];
    rh[0] = -1; /* not a cage vertex, so not a handle */
    if (cd_handle_binding_pose(ctx, hb, rh, rt, h, b, 3 * (size_t)n) != CD_ERR_INPUT || !cd_last_error(ctx)[0])
        finding("pose for another handle set not refused with a message", NULL);
    rh[0] = keep;
    free(t);
    free(rt);
    free(rh);
    free(b);
    free(af);
    *posed = a;
}

/* Saves hb and compares the bytes with the input and the reloaded binding's pose with posed. */
static void check_saved(const cd_handle_binding *hb, const uint8_t *data, size_t size, const double *posed)
{
    if (cd_handle_binding_save(ctx, hb, out_path) != CD_OK)
        finding("cd_handle_binding_save failed", cd_last_error(ctx));
    FILE *f = fopen(out_path, "rb");
    if (!f) abort();
    uint8_t *again = malloc(size + 1);
    if (!again) abort();
    size_t got = fread(again, 1, size + 1, f);
    fclose(f);
    if (got != size) finding("the saved copy's size differs from the input's", NULL);
    int64_t n = cd_handle_binding_point_count(hb), h = cd_handle_binding_handle_count(hb), f3 = 0;
    cd_handle_binding_triangles(hb, &f3);
    int64_t fields = cd_handle_binding_separable(hb) ? h : 9 * h;
    size_t used = 64 + 24 * (size_t)cd_handle_binding_cage_vertex_count(hb) +
                  12 * (size_t)cd_handle_binding_cage_triangle_count(hb) + 48 * (size_t)n + 12 * (size_t)f3 +
                  4 * (size_t)h + 16 + 4 * (size_t)n * (size_t)fields;
    /* bytes 48..55 are the checksum, which covers the padding after used */
    if (used > size || memcmp(again, data, 48) != 0 || memcmp(again + 56, data + 56, used - 56) != 0)
        finding("the saved copy differs from the input", NULL);
    free(again);
    cd_handle_binding *back = NULL;
    if (cd_handle_binding_load(ctx, out_path, &back) != CD_OK)
        finding("the saved copy does not load", cd_last_error(ctx));
    const double *rc = cd_handle_binding_rest_cage(back);
    const int32_t *hs = cd_handle_binding_handles(back);
    double *t = malloc(sizeof(double) * 3 * (size_t)h), *b = malloc(sizeof(double) * 3 * (size_t)n);
    if (!t || !b) abort();
    for (int64_t i = 0; i < h; i++)
        for (int c = 0; c < 3; c++) t[3 * i + c] = rc[3 * (size_t)hs[i] + (size_t)c] + offset(i, c);
    if (cd_handle_binding_pose(ctx, back, hs, t, h, b, 3 * (size_t)n) != CD_OK)
        finding("the reloaded copy does not pose", cd_last_error(ctx));
    if (memcmp(b, posed, sizeof(double) * 3 * (size_t)n) != 0) finding("the reloaded copy poses differently", NULL);
    free(t);
    free(b);
    cd_handle_binding_destroy(back);
}

static void check_refusal(cd_status st, const char *who)
{
    const char *msg = cd_last_error(ctx);
    if (st != CD_ERR_INPUT && st != CD_ERR_MEMORY && st != CD_ERR_IO) finding("unexpected status", who);
    if (!msg[0]) finding("refusal without a message", who);
    if (!strstr(msg, in_path)) finding("refusal without the file name", msg);
}

static void one(const uint8_t *data, size_t size)
{
    if (!write_input(data, size)) return;
    cd_bind_kind kind = 0;
    cd_status kst = cd_bind_file_kind(ctx, in_path, &kind);
    if (kst != CD_OK) check_refusal(kst, "cd_bind_file_kind");
    cd_handle_binding *hb = (cd_handle_binding *)&hb; /* must be set to NULL on failure */
    cd_status st = cd_handle_binding_load(ctx, in_path, &hb);
    if (st != CD_OK) {
        if (hb) finding("cd_handle_binding_load set *out on failure", NULL);
        check_refusal(st, "cd_handle_binding_load");
        if (kst == CD_OK && kind == CD_BIND_KIND_WEIGHTS && !strstr(cd_last_error(ctx), "cd_binding_load"))
            finding("a weights file refused without naming cd_binding_load", cd_last_error(ctx));
    } else {
        if (kst != CD_OK || kind != CD_BIND_KIND_HANDLES) finding("accepted file not of kind handles", NULL);
        check_structure(hb);
        double *posed = NULL;
        check_poses(hb, &posed);
        check_saved(hb, data, size, posed);
        free(posed);
        cd_handle_binding_destroy(hb);
    }
    cd_binding *b = NULL;
    cd_status wst = cd_binding_load(ctx, in_path, &b);
    if (wst == CD_OK && st == CD_OK) finding("both loaders accept one file", NULL);
    if (wst == CD_OK && (kst != CD_OK || kind != CD_BIND_KIND_WEIGHTS))
        finding("cd_binding_load accepts a file not of kind weights", NULL);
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
