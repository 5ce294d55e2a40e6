/* Bind files: a 64-byte header and a checksummed payload (docs/formats.md "Bind file").
 *
 *  0  char[8]  "CDBIND\r\n"        magic (the CR LF catches text-mode mangling)
 *  8  u32      format version (1)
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
#include "core/atomic_file.h"
#include "bind/binding.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define CD_BIND_MAGIC "CDBIND\r\n"
#define CD_BIND_VERSION 1u
#define CD_HEADER_BYTES 64
#define FNV_OFFSET 0xcbf29ce484222325ull
#define FNV_PRIME 0x100000001b3ull

typedef struct {
    uint32_t version, precision;
    int64_t n, f;
    int32_t m, t;
    uint64_t payload, checksum;
} header;

static uint64_t payload_bytes(int64_t n, int32_t m, int32_t t, int64_t f, uint32_t precision)
{
    uint64_t ws = precision ? 8 : 4;
    uint64_t b = (uint64_t)m * 24 + (uint64_t)t * 12 + (uint64_t)n * 24 + (uint64_t)f * 12 +
                 (uint64_t)n * (uint64_t)m * ws;
    return (b + 7) & ~(uint64_t)7;
}

/* Byte sink with running checksum over 64-bit words. */
typedef struct {
    FILE *file;           /* or */
    unsigned char *mem;
    size_t mem_size, pos;
    uint64_t hash;
    unsigned char pending[8];
    int npending;
    int failed;
} sink;

static void hash_bytes(sink *s, const unsigned char *p, size_t len)
{
    uint64_t h = s->hash;
    while (len > 0 && s->npending > 0 && s->npending < 8) { s->pending[s->npending++] = *p++; len--; }
    if (s->npending == 8) {
        uint64_t w;
        memcpy(&w, s->pending, 8);
        h = (h ^ w) * FNV_PRIME;
        s->npending = 0;
    }
    while (len >= 8) {
        uint64_t w;
        memcpy(&w, p, 8);
        h = (h ^ w) * FNV_PRIME;
        p += 8;
        len -= 8;
    }
    while (len > 0) { s->pending[s->npending++] = *p++; len--; }
    s->hash = h;
}

static void put(sink *s, const void *data, size_t len)
{
    if (s->failed || len == 0) return;
    hash_bytes(s, data, len);
    if (s->file) {
        if (fwrite(data, 1, len, s->file) != len) s->failed = 1;
    } else {
        if (s->pos + len > s->mem_size) { s->failed = 1; return; }
        memcpy(s->mem + s->pos, data, len);
        s->pos += len;
    }
}

static void encode_header(unsigned char out[CD_HEADER_BYTES], const header *h)
{
    memset(out, 0, CD_HEADER_BYTES);
    memcpy(out, CD_BIND_MAGIC, 8);
    memcpy(out + 8, &h->version, 4);
    memcpy(out + 12, &h->precision, 4);
    memcpy(out + 16, &h->n, 8);
    memcpy(out + 24, &h->m, 4);
    memcpy(out + 28, &h->t, 4);
    memcpy(out + 32, &h->f, 8);
    memcpy(out + 40, &h->payload, 8);
    memcpy(out + 48, &h->checksum, 8);
}

static header header_of(const cd_binding *b)
{
    header h = {CD_BIND_VERSION, b->precision == CD_PRECISION_DOUBLE, b->point_count,
                b->model_triangle_count, b->cage_vertex_count, b->cage_triangle_count, 0, 0};
    h.payload = payload_bytes(h.n, h.m, h.t, h.f, h.precision);
    return h;
}

static cd_status emit_payload(cd_context *ctx, const cd_binding *b, sink *s)
{
    put(s, b->rest_cage, sizeof(double) * 3 * (size_t)b->cage_vertex_count);
    put(s, b->cage_triangles, sizeof(int32_t) * 3 * (size_t)b->cage_triangle_count);
    put(s, b->rest_points, sizeof(double) * 3 * (size_t)b->point_count);
    if (b->model_triangle_count) put(s, b->model_triangles, sizeof(int32_t) * 3 * (size_t)b->model_triangle_count);
    const int32_t m = b->cage_vertex_count;
    const int dbl = b->precision == CD_PRECISION_DOUBLE;
    const size_t ws = dbl ? 8 : 4;
    unsigned char *row = cd_malloc_array((size_t)m, ws);
    if (!row) return cd_fail_alloc(ctx, "a row of weights", (size_t)m, ws);
    for (int64_t i = 0; i < b->point_count && !s->failed; i++) {
        for (int32_t v = 0; v < m; v++) {
            size_t k = cd_weight_index(i, v, m);
            memcpy(row + (size_t)v * ws, (const char *)b->weights + k * ws, ws);
        }
        put(s, row, (size_t)m * ws);
    }
    free(row);
    uint64_t written = (uint64_t)m * 24 + (uint64_t)b->cage_triangle_count * 12 + (uint64_t)b->point_count * 24 +
                       (uint64_t)b->model_triangle_count * 12 + (uint64_t)b->point_count * (uint64_t)m * ws;
    static const unsigned char zeros[8] = {0};
    put(s, zeros, (size_t)((8 - written % 8) % 8));
    return CD_OK;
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
    sink s = {NULL, (unsigned char *)buffer + CD_HEADER_BYTES, size - CD_HEADER_BYTES, 0, FNV_OFFSET, {0}, 0, 0};
    cd_status st = emit_payload(ctx, b, &s);
    if (st != CD_OK) return st;
    if (s.failed) return cd_fail(ctx, CD_ERR_INTERNAL, "cd_binding_serialize: payload size mismatch");
    header h = header_of(b);
    h.checksum = s.hash;
    encode_header(buffer, &h);
    return CD_OK;
}

cd_status cd_binding_save(cd_context *ctx, const cd_binding *b, const char *path)
{
    if (!b || !path) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_save: NULL argument");
    cd_atomic_file af;
    cd_status st = cd_atomic_open(ctx, path, &af);
    if (st != CD_OK) return st;
    setvbuf(af.file, NULL, _IOFBF, 1 << 20);
    unsigned char hdr[CD_HEADER_BYTES] = {0};
    sink s = {af.file, NULL, 0, 0, FNV_OFFSET, {0}, 0, 0};
    if (fwrite(hdr, 1, sizeof hdr, af.file) != sizeof hdr) s.failed = 1;
    if (!s.failed) st = emit_payload(ctx, b, &s);
    if (st != CD_OK) { cd_atomic_abort(&af); return st; }
    int err = s.failed ? errno : 0;
    if (!s.failed) {
        header h = header_of(b);
        h.checksum = s.hash;
        encode_header(hdr, &h);
        /* the header goes last, so a reader never sees a valid header on a partial file */
        if (fseek(af.file, 0, SEEK_SET) != 0 || fwrite(hdr, 1, sizeof hdr, af.file) != sizeof hdr) {
            s.failed = 1;
            err = errno;
        }
    }
    return cd_atomic_commit(ctx, &af, s.failed, err);
}

/* Byte source over a file or memory, with the same checksum. */
typedef struct {
    FILE *file;
    const unsigned char *mem;
    size_t mem_size, pos;
    sink hash;
} source;

static int get(source *src, void *out, size_t len)
{
    if (src->file) {
        if (fread(out, 1, len, src->file) != len) return 0;
    } else {
        if (src->pos + len > src->mem_size) return 0;
        memcpy(out, src->mem + src->pos, len);
        src->pos += len;
    }
    hash_bytes(&src->hash, out, len);
    return 1;
}

static cd_status load_common(cd_context *ctx, const char *name, const unsigned char *hdr, uint64_t total,
                             source *src, cd_binding **out)
{
    *out = NULL;
    if (total < 8 || memcmp(hdr, CD_BIND_MAGIC, 8) != 0) {
        if (total >= 6 && memcmp(hdr, "CDBIND", 6) == 0)
            return cd_fail(ctx, CD_ERR_INPUT, "%s: damaged bind file header (was it transferred in text mode?)", name);
        return cd_fail(ctx, CD_ERR_INPUT, "%s is not a cagedeform bind file (%s)", name,
                       total < 8 ? "too short" : "wrong magic");
    }
    if (total < CD_HEADER_BYTES)
        return cd_fail(ctx, CD_ERR_INPUT, "%s is truncated: %llu bytes, shorter than the 64-byte header", name,
                       (unsigned long long)total);
    header h;
    memcpy(&h.version, hdr + 8, 4);
    memcpy(&h.precision, hdr + 12, 4);
    memcpy(&h.n, hdr + 16, 8);
    memcpy(&h.m, hdr + 24, 4);
    memcpy(&h.t, hdr + 28, 4);
    memcpy(&h.f, hdr + 32, 8);
    memcpy(&h.payload, hdr + 40, 8);
    memcpy(&h.checksum, hdr + 48, 8);
    if (h.version != CD_BIND_VERSION)
        return cd_fail(ctx, CD_ERR_INPUT, "%s: bind file format version %u, this program reads version %u: bind again",
                       name, h.version, CD_BIND_VERSION);
    if (h.precision > 1) return cd_fail(ctx, CD_ERR_INPUT, "%s: unknown precision code %u", name, h.precision);
    if (h.n < 1 || h.n > INT32_MAX - CD_TILE || h.m < 4 || h.m > (1 << 24) || h.t < 4 || h.t > (1 << 26) ||
        h.f < 0 || h.f > ((int64_t)1 << 32) || (uint64_t)h.n * (uint64_t)h.m > ((uint64_t)1 << 50))
        return cd_fail(ctx, CD_ERR_INPUT, "%s: implausible counts (%lld points, %d cage vertices, %d cage triangles, %lld triangles)",
                       name, (long long)h.n, h.m, h.t, (long long)h.f);
    uint64_t expect = payload_bytes(h.n, h.m, h.t, h.f, h.precision);
    if (h.payload != expect)
        return cd_fail(ctx, CD_ERR_INPUT, "%s: payload size %llu does not match the counts (%llu expected)", name,
                       (unsigned long long)h.payload, (unsigned long long)expect);
    if (total < CD_HEADER_BYTES + h.payload)
        return cd_fail(ctx, CD_ERR_INPUT, "%s is truncated: %llu of %llu bytes", name, (unsigned long long)total,
                       (unsigned long long)(CD_HEADER_BYTES + h.payload));
    if (total > CD_HEADER_BYTES + h.payload)
        return cd_fail(ctx, CD_ERR_INPUT, "%s has %llu bytes of trailing data", name,
                       (unsigned long long)(total - CD_HEADER_BYTES - h.payload));
    cd_binding *b;
    cd_status st = cd_binding_alloc(ctx, h.n, h.m, h.t, h.precision ? CD_PRECISION_DOUBLE : CD_PRECISION_SINGLE, &b);
    if (st != CD_OK) return st;
    const size_t ws = h.precision ? 8 : 4;
    unsigned char *row = cd_malloc_array((size_t)h.m, ws);
    if (h.f) b->model_triangles = cd_malloc_array((size_t)h.f * 3, sizeof(int32_t));
    b->model_triangle_count = h.f;
    if (!row || (h.f && !b->model_triangles)) {
        st = cd_fail(ctx, CD_ERR_MEMORY, "%s: out of memory allocating a row of %d weights and %lld model triangles",
                     name, (int)h.m, (long long)h.f);
        goto fail;
    }
    int ok = get(src, b->rest_cage, sizeof(double) * 3 * (size_t)h.m) &&
             get(src, b->cage_triangles, sizeof(int32_t) * 3 * (size_t)h.t) &&
             get(src, b->rest_points, sizeof(double) * 3 * (size_t)h.n) &&
             (!h.f || get(src, b->model_triangles, sizeof(int32_t) * 3 * (size_t)h.f));
    for (int64_t i = 0; ok && i < h.n; i++) {
        ok = get(src, row, (size_t)h.m * ws);
        for (int32_t v = 0; ok && v < h.m; v++)
            memcpy((char *)b->weights + cd_weight_index(i, v, h.m) * ws, row + (size_t)v * ws, ws);
    }
    unsigned char pad[8];
    uint64_t used = h.payload - (h.payload - ((uint64_t)h.m * 24 + (uint64_t)h.t * 12 + (uint64_t)h.n * 24 +
                                              (uint64_t)h.f * 12 + (uint64_t)h.n * (uint64_t)h.m * ws));
    if (ok) ok = get(src, pad, (size_t)(h.payload - used));
    if (!ok) { st = cd_fail(ctx, CD_ERR_IO, "%s: read error or unexpected end of file", name); goto fail; }
    if (src->hash.npending) hash_bytes(&src->hash, (const unsigned char *)"\0\0\0\0\0\0\0", (size_t)(8 - src->hash.npending));
    if (src->hash.hash != h.checksum) {
        st = cd_fail(ctx, CD_ERR_INPUT, "%s is corrupted: checksum %016llx, expected %016llx", name,
                     (unsigned long long)src->hash.hash, (unsigned long long)h.checksum);
        goto fail;
    }
    /* structural checks after the checksum (a valid checksum on bad data means a bad writer) */
    for (int32_t i = 0; i < 3 * h.t; i++)
        if (b->cage_triangles[i] < 0 || b->cage_triangles[i] >= h.m) {
            st = cd_fail(ctx, CD_ERR_INPUT, "%s: cage triangle %d has an index out of range", name, i / 3);
            goto fail;
        }
    for (int64_t i = 0; i < 3 * h.f; i++)
        if (b->model_triangles[i] < 0 || b->model_triangles[i] >= h.n) {
            st = cd_fail(ctx, CD_ERR_INPUT, "%s: model triangle %lld has an index out of range", name, (long long)(i / 3));
            goto fail;
        }
    for (int64_t i = 0; i < 3 * h.n; i++)
        if (!isfinite(b->rest_points[i])) {
            st = cd_fail(ctx, CD_ERR_INPUT, "%s: point %lld is not finite", name, (long long)(i / 3));
            goto fail;
        }
    for (int32_t i = 0; i < 3 * h.m; i++)
        if (!isfinite(b->rest_cage[i])) {
            st = cd_fail(ctx, CD_ERR_INPUT, "%s: cage vertex %d is not finite", name, i / 3);
            goto fail;
        }
    for (int64_t i = 0; i < h.n; i++)
        for (int32_t v = 0; v < h.m; v++) {
            const char *at = (const char *)b->weights + cd_weight_index(i, v, h.m) * ws;
            double w;
            if (h.precision) memcpy(&w, at, sizeof w);
            else { float f; memcpy(&f, at, sizeof f); w = f; }
            if (!isfinite(w)) {
                st = cd_fail(ctx, CD_ERR_INPUT, "%s: weight %d of point %lld is not finite", name, v, (long long)(i));
                goto fail;
            }
        }
    for (int64_t i = h.n; i < b->tile_count * CD_TILE; i++)
        for (int32_t v = 0; v < h.m; v++) memset((char *)b->weights + cd_weight_index(i, v, h.m) * ws, 0, ws);
    free(row);
    *out = b;
    return CD_OK;
fail:
    free(row);
    cd_binding_destroy(b);
    return st;
}

cd_status cd_binding_load(cd_context *ctx, const char *path, cd_binding **out)
{
    if (!out) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_load: out is NULL");
    *out = NULL;
    if (!path) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_binding_load: path is NULL");
    FILE *f = fopen(path, "rb");
    if (!f) return cd_fail(ctx, CD_ERR_IO, "cannot open %s: %s", path, strerror(errno));
    setvbuf(f, NULL, _IOFBF, 1 << 20);
    unsigned char hdr[CD_HEADER_BYTES] = {0};
    size_t got = fread(hdr, 1, sizeof hdr, f);
    uint64_t total = 0;
    if (fseek(f, 0, SEEK_END) == 0) {
        long end = ftell(f);
        total = end > 0 ? (uint64_t)end : 0;
    }
    if (got < sizeof hdr) total = got;
    cd_status st;
    if (fseek(f, CD_HEADER_BYTES, SEEK_SET) != 0 && total >= CD_HEADER_BYTES)
        st = cd_fail(ctx, CD_ERR_IO, "cannot read %s", path);
    else {
        source src = {f, NULL, 0, 0, {NULL, NULL, 0, 0, FNV_OFFSET, {0}, 0, 0}};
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
    source src = {NULL, buffer, size, CD_HEADER_BYTES, {NULL, NULL, 0, 0, FNV_OFFSET, {0}, 0, 0}};
    return load_common(ctx, "bind buffer", hdr, size, &src, out);
}
