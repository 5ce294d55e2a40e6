/* Bind files: a 64-byte header and a checksummed payload (docs/formats.md "Bind file").
 *
 *  0  char[8]  "CDBIND\r\n"        magic (the CR LF catches text-mode mangling)
 *  8  u32      format version (1; 2 is a handle-space binding: handle_file.c)
 * 12  u32      precision: 0 float32 weights, 1 float64
 * 16  i64      point count n
 * 24  i32      cage vertex count m
 * 28  i32      cage triangle count t
 * 32  i64      model triangle count f (0 if none)
 * 40  u64      payload bytes
 * 48  u64      checksum: FNV-1a (64-bit) over the payload as 64-bit words
 * 56  u64      reserved, 0
 * payload: rest cage m*3 f64, cage triangles t*3 i32, rest points n*3 f64,
 *          model triangles f*3 i32, weights n*m (row-major, point by point),
 *          zero padding to a multiple of 8 bytes.
 * All little-endian. */
#include "bind/binding.h"
#include "bind/bindfile_io.h"
#include "bind/hash_behind.h"
#include "host/host.h"
#ifdef __SSE__
#include <xmmintrin.h>
#endif
#ifdef __SSE2__
#include <emmintrin.h>
#endif
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CD_BIND_VERSION 1u

typedef cd_bind_header header; /* word12: the precision */

static uint64_t payload_bytes(int64_t n, int32_t m, int32_t t, int64_t f, uint32_t precision)
{
    uint64_t ws = precision ? 8 : 4;
    uint64_t b = (uint64_t)m * 24 + (uint64_t)t * 12 + (uint64_t)n * 24 + (uint64_t)f * 12 +
                 (uint64_t)n * (uint64_t)m * ws;
    return (b + 7) & ~(uint64_t)7;
}

cd_bind_header cd_binding_file_header(int64_t n, int32_t m, int32_t t, int64_t f, int double_precision)
{
    header h = {CD_BIND_VERSION, double_precision != 0, n, f, m, t, 0, 0, 0, 0};
    h.payload = payload_bytes(h.n, h.m, h.t, h.f, h.word12);
    return h;
}

static header header_of(const cd_binding *b)
{
    return cd_binding_file_header(b->point_count, b->cage_vertex_count, b->cage_triangle_count, b->model_triangle_count,
                                  b->precision == CD_PRECISION_DOUBLE);
}

/* A tile's weights (m cage vertices x 16 points) as its points' rows
 * (lanes x m); one function per element type, so that each element is one
 * load and one store (a copy of a run-time size per element cost a call). */
/* A tile's 16 lanes x m vertices into 16 rows of m: by 4 x 4 transposes
 * where SSE is there (every x86-64; 4x the scalar copy's speed), the rest
 * one by one. */
static void untile_float(const float *restrict tile, int32_t m, int lanes, float *restrict rows)
{
    int32_t v = 0;
#ifdef __SSE__
    if (lanes == CD_TILE)
        for (; v + 4 <= m; v += 4)
            for (int l = 0; l < CD_TILE; l += 4) {
                const float *t = tile + (size_t)v * CD_TILE + (size_t)l;
                __m128 r0 = _mm_loadu_ps(t), r1 = _mm_loadu_ps(t + CD_TILE);
                __m128 r2 = _mm_loadu_ps(t + 2 * CD_TILE), r3 = _mm_loadu_ps(t + 3 * CD_TILE);
                _MM_TRANSPOSE4_PS(r0, r1, r2, r3);
                float *o = rows + (size_t)l * (size_t)m + (size_t)v;
                _mm_storeu_ps(o, r0);
                _mm_storeu_ps(o + m, r1);
                _mm_storeu_ps(o + 2 * (size_t)m, r2);
                _mm_storeu_ps(o + 3 * (size_t)m, r3);
            }
#endif
    for (; v < m; v++)
        for (int l = 0; l < lanes; l++) rows[(size_t)l * (size_t)m + (size_t)v] = tile[(size_t)v * CD_TILE + (size_t)l];
}

static void untile_double(const double *restrict tile, int32_t m, int lanes, double *restrict rows)
{
    for (int32_t v = 0; v < m; v++)
        for (int l = 0; l < lanes; l++) rows[(size_t)l * (size_t)m + (size_t)v] = tile[(size_t)v * CD_TILE + (size_t)l];
}

/* The inverse of untile_float: 16 rows of m (the file's) into a tile's
 * 16 lanes x m vertices, lanes past `lanes` zero.  Returns non-zero if a
 * value is not finite (the exponent's bits all set), tested on the way. */
static int tile_float(const float *restrict rows, int32_t m, int lanes, float *restrict tile)
{
    int32_t v = 0;
    int bad = 0;
#ifdef __SSE2__
    if (lanes == CD_TILE) {
        const __m128i exponent = _mm_set1_epi32(0x7f800000);
        __m128i any = _mm_setzero_si128();
#define CD_NOT_FINITE(r) _mm_cmpeq_epi32(_mm_and_si128(_mm_castps_si128(r), exponent), exponent)
        for (; v + 4 <= m; v += 4)
            for (int l = 0; l < CD_TILE; l += 4) {
                const float *r = rows + (size_t)l * (size_t)m + (size_t)v;
                __m128 r0 = _mm_loadu_ps(r), r1 = _mm_loadu_ps(r + m);
                __m128 r2 = _mm_loadu_ps(r + 2 * (size_t)m), r3 = _mm_loadu_ps(r + 3 * (size_t)m);
                any = _mm_or_si128(any, _mm_or_si128(_mm_or_si128(CD_NOT_FINITE(r0), CD_NOT_FINITE(r1)),
                                                     _mm_or_si128(CD_NOT_FINITE(r2), CD_NOT_FINITE(r3))));
                _MM_TRANSPOSE4_PS(r0, r1, r2, r3);
                float *t = tile + (size_t)v * CD_TILE + (size_t)l;
                _mm_storeu_ps(t, r0);
                _mm_storeu_ps(t + CD_TILE, r1);
                _mm_storeu_ps(t + 2 * CD_TILE, r2);
                _mm_storeu_ps(t + 3 * CD_TILE, r3);
            }
#undef CD_NOT_FINITE
        bad = _mm_movemask_epi8(any) != 0;
    }
#endif
    for (; v < m; v++)
        for (int l = 0; l < CD_TILE; l++) {
            const float x = l < lanes ? rows[(size_t)l * (size_t)m + (size_t)v] : 0.0f;
            bad |= !isfinite(x);
            tile[(size_t)v * CD_TILE + (size_t)l] = x;
        }
    return bad;
}

static int tile_double(const double *restrict rows, int32_t m, int lanes, double *restrict tile)
{
    int bad = 0;
    for (int32_t v = 0; v < m; v++)
        for (int l = 0; l < CD_TILE; l++) {
            const double x = l < lanes ? rows[(size_t)l * (size_t)m + (size_t)v] : 0.0;
            bad |= !isfinite(x);
            tile[(size_t)v * CD_TILE + (size_t)l] = x;
        }
    return bad;
}

void cd_binding_emit_head(cd_bind_sink *s, const double *rest_cage, int32_t m, const int32_t *cage_triangles, int32_t t,
                          const double *rest_points, int64_t n, const int32_t *model_triangles, int64_t f)
{
    cd_bind_put(s, rest_cage, sizeof(double) * 3 * (size_t)m);
    cd_bind_put(s, cage_triangles, sizeof(int32_t) * 3 * (size_t)t);
    cd_bind_put(s, rest_points, sizeof(double) * 3 * (size_t)n);
    if (f) cd_bind_put(s, model_triangles, sizeof(int32_t) * 3 * (size_t)f);
}

void cd_binding_emit_rows(const cd_binding *b, cd_bind_sink *s, void *rows)
{
    const int32_t m = b->cage_vertex_count;
    const size_t ws = b->precision == CD_PRECISION_DOUBLE ? 8 : 4;
    /* the weights are tiled (16 points per cage vertex contiguous): a whole
     * tile is turned into its 16 rows at once, reading it in order */
    for (int64_t t = 0; t < b->tile_count && !s->failed; t++) {
        const int64_t first = t * CD_TILE;
        const int lanes = b->point_count - first < CD_TILE ? (int)(b->point_count - first) : CD_TILE;
        const size_t tile = (size_t)t * (size_t)m * CD_TILE, bytes = (size_t)lanes * (size_t)m * ws;
        /* the writer's buffer, when it has room and the rows land aligned
         * for their type there (the head before them may be 4 mod 8 bytes
         * long; a caller's serialisation buffer may have any alignment) */
        void *in_place = cd_bind_reserve(s, bytes);
        if ((uintptr_t)in_place % ws) in_place = NULL;
        void *out = in_place ? in_place : rows;
        if (ws == 4) untile_float((const float *)b->weights + tile, m, lanes, out);
        else untile_double((const double *)b->weights + tile, m, lanes, out);
        if (in_place) cd_bind_commit(s, in_place, bytes);
        else cd_bind_put(s, rows, bytes);
    }
}

cd_status cd_binding_emit_weights(cd_context *ctx, const cd_binding *b, cd_bind_sink *s)
{
    const size_t ws = b->precision == CD_PRECISION_DOUBLE ? 8 : 4;
    void *rows = cd_malloc_array((size_t)b->cage_vertex_count * CD_TILE, ws);
    if (!rows) return cd_fail_alloc(ctx, "a tile of weight rows", (size_t)b->cage_vertex_count * CD_TILE, ws);
    cd_binding_emit_rows(b, s, rows);
    free(rows);
    return CD_OK;
}

void cd_binding_emit_padding(cd_bind_sink *s, const cd_bind_header *h)
{
    const uint64_t written = (uint64_t)h->m * 24 + (uint64_t)h->t * 12 + (uint64_t)h->n * 24 + (uint64_t)h->f * 12 +
                             (uint64_t)h->n * (uint64_t)h->m * (h->word12 ? 8 : 4);
    static const unsigned char zeros[8] = {0};
    cd_bind_put(s, zeros, (size_t)(h->payload - written));
}

static cd_status emit_payload(cd_context *ctx, const cd_binding *b, cd_bind_sink *s)
{
    cd_binding_emit_head(s, b->rest_cage, b->cage_vertex_count, b->cage_triangles, b->cage_triangle_count,
                         b->rest_points, b->point_count, b->model_triangles, b->model_triangle_count);
    cd_status st = cd_binding_emit_weights(ctx, b, s);
    const header h = header_of(b);
    if (st == CD_OK) cd_binding_emit_padding(s, &h);
    return st;
}

uint64_t cd_binding_serialized_size(const cd_binding *b)
{
    if (!b) return 0;
    header h = header_of(b);
    return CD_HEADER_BYTES + h.payload;
}

cd_status cd_binding_serialize(cd_context *ctx, const cd_binding *b, void *buffer, size_t size)
{
    if (!b || !buffer) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_serialize: NULL argument");
    uint64_t need = cd_binding_serialized_size(b);
    if (size < need)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_serialize: buffer holds %zu bytes, %llu needed", size,
                       (unsigned long long)need);
    cd_bind_sink s = {NULL, (unsigned char *)buffer + CD_HEADER_BYTES, size - CD_HEADER_BYTES, 0, FNV_OFFSET, {0}, 0, 0,
                      NULL};
    cd_status st = emit_payload(ctx, b, &s);
    if (st != CD_OK) return st;
    if (s.failed) return cd_fail(ctx, CD_ERR_INTERNAL, "cd_binding_serialize: payload size mismatch");
    header h = header_of(b);
    h.checksum = s.hash;
    cd_bind_encode_header(buffer, &h);
    return CD_OK;
}

static cd_status emit_binding(cd_context *ctx, const void *b, cd_bind_sink *s) { return emit_payload(ctx, b, s); }

cd_status cd_binding_save(cd_context *ctx, const cd_binding *b, const char *path)
{
    if (!b || !path) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_save: NULL argument");
    const header h = header_of(b);
    return cd_bind_save_file(ctx, path, &h, emit_binding, b);
}

/* The header of a weight bind file: version, counts, size. */
static cd_status check_header(cd_context *ctx, const char *name, const unsigned char *hdr, uint64_t total, header *h)
{
    cd_status st = cd_bind_decode_header(ctx, name, hdr, total, h);
    if (st != CD_OK) return st;
    if (h->version == 2)
        return cd_fail(ctx, CD_ERR_INPUT,
                       "%s is a handle-space bind file (format version 2, from `bind --handles`): it holds the "
                       "model's response to its handles, not weights; pose it with `apply --handles` "
                       "(cd_handle_binding_load)",
                       name);
    if (h->version != CD_BIND_VERSION)
        return cd_fail(ctx, CD_ERR_INPUT,
                       "%s: bind file format version %u, this program reads versions 1 and 2: "
                       "bind again",
                       name, h->version);
    if (h->word12 > 1) return cd_fail(ctx, CD_ERR_INPUT, "%s: unknown precision code %u", name, h->word12);
    if (h->n < 1 || h->n > INT32_MAX - CD_TILE || h->m < 4 || h->m > (1 << 24) || h->t < 4 || h->t > (1 << 26) ||
        h->f < 0 || h->f > ((int64_t)1 << 32) || (uint64_t)h->n * (uint64_t)h->m > ((uint64_t)1 << 50))
        return cd_fail(ctx, CD_ERR_INPUT,
                       "%s: implausible counts (%lld points, %d cage vertices, %d cage triangles, %lld triangles)",
                       name, (long long)h->n, h->m, h->t, (long long)h->f);
    return cd_bind_check_size(ctx, name, h, payload_bytes(h->n, h->m, h->t, h->f, h->word12), total);
}

/* The first weight of rows (count rows of m, as in the file) that is not
 * finite: its row into *row, its vertex into *vertex. */
static void find_not_finite(const unsigned char *rows, int64_t count, int32_t m, size_t ws, int64_t *row,
                            int32_t *vertex)
{
    for (int64_t i = 0; i < count; i++)
        for (int32_t v = 0; v < m; v++) {
            const unsigned char *at = rows + ((size_t)i * (size_t)m + (size_t)v) * ws;
            double w;
            if (ws == 8) memcpy(&w, at, sizeof w);
            else {
                float f;
                memcpy(&f, at, sizeof f);
                w = f;
            }
            if (!isfinite(w)) {
                *row = i, *vertex = v;
                return;
            }
        }
    *row = 0, *vertex = 0;
}

/* The first weight read that is not finite (point -1: none). */
typedef struct {
    int64_t point;
    int32_t vertex;
} not_finite;

#define HASH_BEHIND_BYTES ((size_t)64 << 20) /* below, a thread's start costs more than it saves */

/* The weights, a block of whole tiles at a time (about 1 MB): read as the
 * file's rows, then each tile's rows checked finite and put in the
 * binding's tiled layout, while a thread of its own hashes the block before
 * (hash_behind.h; 3.0 GB: 0.5 core-seconds of hashing beside 0.5 of reading
 * and tiling).  (Row by row, with a copy and a scatter a weight and a second
 * pass to check them, a 3 GB file took 3 s of user time.)  The binding's
 * fresh pages are faulted in first on all cores. */
static cd_status read_weights(cd_context *ctx, const char *name, const header *h, cd_bind_source *src, cd_binding *b,
                              not_finite *bad)
{
    const size_t ws = h->word12 ? 8 : 4, tile_bytes = (size_t)CD_TILE * (size_t)h->m * ws;
    const int64_t block_tiles = tile_bytes >= ((size_t)1 << 20) ? 1 : (int64_t)(((size_t)1 << 20) / tile_bytes);
    const size_t weight_bytes = (size_t)h->n * (size_t)h->m * ws;
    cd_hash_behind *hasher = weight_bytes >= HASH_BEHIND_BYTES
                                 ? cd_hash_behind_start(&src->hash, (size_t)block_tiles * tile_bytes)
                                 : NULL;
    unsigned char *own_rows = hasher ? NULL : cd_malloc_array((size_t)block_tiles, tile_bytes);
    if (!hasher && !own_rows) return cd_fail_alloc(ctx, "a block of weight rows", (size_t)block_tiles, tile_bytes);
    cd_host_prefault(cd_context_pool(ctx), b->weights, (size_t)b->tile_count * tile_bytes);
    cd_status st = CD_OK;
    for (int64_t t0 = 0; t0 < b->tile_count && st == CD_OK; t0 += block_tiles) {
        const int64_t first = t0 * CD_TILE,
                      count = h->n - first < block_tiles * CD_TILE ? h->n - first : block_tiles * CD_TILE;
        const size_t block_bytes = (size_t)count * (size_t)h->m * ws;
        unsigned char *rows = hasher ? cd_hash_behind_buffer(hasher) : own_rows;
        if (!(hasher ? cd_bind_get_unhashed(src, rows, block_bytes) : cd_bind_get(src, rows, block_bytes))) {
            st = cd_fail(ctx, CD_ERR_IO, "%s: read error or unexpected end of file", name);
            break;
        }
        for (int64_t t = 0; t * CD_TILE < count; t++) {
            const int lanes = count - t * CD_TILE < CD_TILE ? (int)(count - t * CD_TILE) : CD_TILE;
            const unsigned char *r = rows + (size_t)t * tile_bytes;
            char *tile = (char *)b->weights + (size_t)(t0 + t) * tile_bytes;
            const int not_finite_found = ws == 8 ? tile_double((const double *)r, h->m, lanes, (double *)tile)
                                                 : tile_float((const float *)r, h->m, lanes, (float *)tile);
            if (not_finite_found && bad->point < 0) { /* told after the checksum and the other checks */
                int64_t row;
                find_not_finite(r, lanes, h->m, ws, &row, &bad->vertex);
                bad->point = first + t * CD_TILE + row;
            }
        }
        if (hasher) cd_hash_behind_submit(hasher, block_bytes);
    }
    cd_hash_behind_finish(hasher);
    free(own_rows);
    return st;
}

/* The payload into b, then the checksum. */
static cd_status read_payload(cd_context *ctx, const char *name, const header *h, cd_bind_source *src, cd_binding *b,
                              not_finite *bad)
{
    const size_t ws = h->word12 ? 8 : 4;
    if (h->f) b->model_triangles = cd_malloc_array((size_t)h->f * 3, sizeof(int32_t));
    b->model_triangle_count = h->f;
    if (h->f && !b->model_triangles)
        return cd_fail(ctx, CD_ERR_MEMORY, "%s: out of memory allocating %lld model triangles", name, (long long)h->f);
    int ok = cd_bind_get(src, b->rest_cage, sizeof(double) * 3 * (size_t)h->m) &&
             cd_bind_get(src, b->cage_triangles, sizeof(int32_t) * 3 * (size_t)h->t) &&
             cd_bind_get(src, b->rest_points, sizeof(double) * 3 * (size_t)h->n) &&
             (!h->f || cd_bind_get(src, b->model_triangles, sizeof(int32_t) * 3 * (size_t)h->f));
    if (!ok) return cd_fail(ctx, CD_ERR_IO, "%s: read error or unexpected end of file", name);
    cd_status st = read_weights(ctx, name, h, src, b, bad);
    if (st != CD_OK) return st;
    unsigned char pad[8];
    uint64_t used = (uint64_t)h->m * 24 + (uint64_t)h->t * 12 + (uint64_t)h->n * 24 + (uint64_t)h->f * 12 +
                    (uint64_t)h->n * (uint64_t)h->m * ws;
    if (!cd_bind_get(src, pad, (size_t)(h->payload - used)))
        return cd_fail(ctx, CD_ERR_IO, "%s: read error or unexpected end of file", name);
    uint64_t sum = cd_bind_source_checksum(src);
    if (sum != h->checksum)
        return cd_fail(ctx, CD_ERR_INPUT, "%s is corrupted: checksum %016llx, expected %016llx", name,
                       (unsigned long long)sum, (unsigned long long)h->checksum);
    return CD_OK;
}

/* Structural checks after the checksum (a valid checksum on bad data means a bad writer). */
static cd_status check_contents(cd_context *ctx, const char *name, const header *h, const cd_binding *b,
                                const not_finite *bad)
{
    for (int32_t i = 0; i < 3 * h->t; i++)
        if (b->cage_triangles[i] < 0 || b->cage_triangles[i] >= h->m)
            return cd_fail(ctx, CD_ERR_INPUT, "%s: cage triangle %d has an index out of range", name, i / 3);
    for (int64_t i = 0; i < 3 * h->f; i++)
        if (b->model_triangles[i] < 0 || b->model_triangles[i] >= h->n)
            return cd_fail(ctx, CD_ERR_INPUT, "%s: model triangle %lld has an index out of range", name,
                           (long long)(i / 3));
    for (int64_t i = 0; i < 3 * h->n; i++)
        if (!isfinite(b->rest_points[i]))
            return cd_fail(ctx, CD_ERR_INPUT, "%s: point %lld is not finite", name, (long long)(i / 3));
    for (int32_t i = 0; i < 3 * h->m; i++)
        if (!isfinite(b->rest_cage[i]))
            return cd_fail(ctx, CD_ERR_INPUT, "%s: cage vertex %d is not finite", name, i / 3);
    if (bad->point >= 0)
        return cd_fail(ctx, CD_ERR_INPUT, "%s: weight %d of point %lld is not finite", name, (int)bad->vertex,
                       (long long)bad->point);
    return CD_OK;
}

static cd_status load_common(cd_context *ctx, const char *name, const unsigned char *hdr, uint64_t total,
                             cd_bind_source *src, cd_binding **out)
{
    *out = NULL;
    header h;
    cd_status st = check_header(ctx, name, hdr, total, &h);
    if (st != CD_OK) return st;
    cd_binding *b;
    st = cd_binding_alloc(ctx, h.n, h.m, h.t, h.word12 ? CD_PRECISION_DOUBLE : CD_PRECISION_SINGLE, &b);
    if (st != CD_OK) return st;
    not_finite bad = {-1, 0};
    st = read_payload(ctx, name, &h, src, b, &bad);
    if (st == CD_OK) st = check_contents(ctx, name, &h, b, &bad);
    if (st != CD_OK) {
        cd_binding_destroy(b);
        return st;
    }
    *out = b;
    return CD_OK;
}

cd_status cd_binding_load(cd_context *ctx, const char *path, cd_binding **out)
{
    if (!out) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_load: out is NULL");
    *out = NULL;
    if (!path) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_load: path is NULL");
    cd_status st;
    FILE *f = cd_bind_open_input(ctx, path, &st);
    if (!f) return st;
    setvbuf(f, NULL, _IOFBF, 1 << 20);
    unsigned char hdr[CD_HEADER_BYTES] = {0};
    size_t got = fread(hdr, 1, sizeof hdr, f);
    uint64_t total = 0;
    if (fseek(f, 0, SEEK_END) == 0) {
        long end = ftell(f);
        total = end > 0 ? (uint64_t)end : 0;
    }
    if (got < sizeof hdr) total = got;
    if (fseek(f, CD_HEADER_BYTES, SEEK_SET) != 0 && total >= CD_HEADER_BYTES)
        st = cd_fail(ctx, CD_ERR_IO, "cannot read %s", path);
    else {
        cd_bind_source src = {f, NULL, 0, 0, {NULL, NULL, 0, 0, FNV_OFFSET, {0}, 0, 0, NULL}};
        st = load_common(ctx, path, hdr, total, &src, out);
    }
    fclose(f);
    return st;
}

cd_status cd_binding_deserialize(cd_context *ctx, const void *buffer, size_t size, cd_binding **out)
{
    if (!out) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_deserialize: out is NULL");
    *out = NULL;
    if (!buffer) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_deserialize: buffer is NULL");
    unsigned char hdr[CD_HEADER_BYTES] = {0};
    memcpy(hdr, buffer, size < CD_HEADER_BYTES ? size : CD_HEADER_BYTES);
    cd_bind_source src = {NULL, buffer, size, CD_HEADER_BYTES, {NULL, NULL, 0, 0, FNV_OFFSET, {0}, 0, 0, NULL}};
    return load_common(ctx, "bind buffer", hdr, size, &src, out);
}
