/* Checksummed byte streams of bind files. */
#include "bind/bindfile_io.h"
#include "core/atomic_file.h"
#include "core/direct_write.h"
#include "core/input_file.h"
#include <errno.h>
#include <string.h>
#include <unistd.h>

void cd_bind_hash(cd_bind_sink *s, const unsigned char *p, size_t len)
{
    uint64_t h = s->hash;
    while (len > 0 && s->npending > 0 && s->npending < 8) {
        s->pending[s->npending++] = *p++;
        len--;
    }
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
    while (len > 0) {
        s->pending[s->npending++] = *p++;
        len--;
    }
    s->hash = h;
}

void cd_bind_put(cd_bind_sink *s, const void *data, size_t len)
{
    if (s->failed || len == 0) return;
    cd_bind_hash(s, data, len);
    if (s->direct) cd_direct_put(s->direct, data, len);
    else if (s->file) {
        if (fwrite(data, 1, len, s->file) != len) s->failed = 1;
    } else {
        if (s->pos + len > s->mem_size) {
            s->failed = 1;
            return;
        }
        memcpy(s->mem + s->pos, data, len);
        s->pos += len;
    }
}

void *cd_bind_reserve(cd_bind_sink *s, size_t len)
{
    if (s->failed) return NULL;
    if (s->direct) return cd_direct_reserve(s->direct, len);
    if (!s->file && s->mem && s->pos + len <= s->mem_size) return s->mem + s->pos;
    return NULL;
}

void cd_bind_commit(cd_bind_sink *s, const void *reserved, size_t len)
{
    cd_bind_hash(s, reserved, len);
    if (s->direct) cd_direct_commit(s->direct, len);
    else s->pos += len;
}

FILE *cd_bind_open_input(cd_context *ctx, const char *path, cd_status *status)
{
    char err[1024];
    int why = 0;
    FILE *f = cd_input_fopen(path, &why, err, sizeof err);
    if (!f) *status = cd_fail(ctx, why == CD_INPUT_NOT_REGULAR ? CD_ERR_INPUT : CD_ERR_IO, "%s", err);
    return f;
}

int cd_bind_get_unhashed(cd_bind_source *src, void *out, size_t len)
{
    if (src->file) return fread(out, 1, len, src->file) == len;
    if (src->pos + len > src->mem_size) return 0;
    memcpy(out, src->mem + src->pos, len);
    src->pos += len;
    return 1;
}

int cd_bind_get(cd_bind_source *src, void *out, size_t len)
{
    if (!cd_bind_get_unhashed(src, out, len)) return 0;
    cd_bind_hash(&src->hash, out, len);
    return 1;
}

uint64_t cd_bind_source_checksum(cd_bind_source *src)
{
    if (src->hash.npending)
        cd_bind_hash(&src->hash, (const unsigned char *)"\0\0\0\0\0\0\0", (size_t)(8 - src->hash.npending));
    return src->hash.hash;
}

void cd_bind_encode_header(unsigned char out[CD_HEADER_BYTES], const cd_bind_header *h)
{
    memset(out, 0, CD_HEADER_BYTES);
    memcpy(out, CD_BIND_MAGIC, 8);
    memcpy(out + 8, &h->version, 4);
    memcpy(out + 12, &h->word12, 4);
    memcpy(out + 16, &h->n, 8);
    memcpy(out + 24, &h->m, 4);
    memcpy(out + 28, &h->t, 4);
    memcpy(out + 32, &h->f, 8);
    memcpy(out + 40, &h->payload, 8);
    memcpy(out + 48, &h->checksum, 8);
    memcpy(out + 56, &h->handles, 4);
    memcpy(out + 60, &h->layout, 4);
}

cd_status cd_bind_decode_header(cd_context *ctx, const char *name, const unsigned char *hdr, uint64_t total,
                                cd_bind_header *h)
{
    if (total < 8 || memcmp(hdr, CD_BIND_MAGIC, 8) != 0) {
        if (total >= 6 && memcmp(hdr, "CDBIND", 6) == 0)
            return cd_fail(ctx, CD_ERR_INPUT, "%s: damaged bind file header (was it transferred in text mode?)", name);
        return cd_fail(ctx, CD_ERR_INPUT, "%s is not a cagedeform bind file (%s)", name,
                       total < 8 ? "too short" : "wrong magic");
    }
    if (total < CD_HEADER_BYTES)
        return cd_fail(ctx, CD_ERR_INPUT, "%s is truncated: %llu bytes, shorter than the 64-byte header", name,
                       (unsigned long long)total);
    memcpy(&h->version, hdr + 8, 4);
    memcpy(&h->word12, hdr + 12, 4);
    memcpy(&h->n, hdr + 16, 8);
    memcpy(&h->m, hdr + 24, 4);
    memcpy(&h->t, hdr + 28, 4);
    memcpy(&h->f, hdr + 32, 8);
    memcpy(&h->payload, hdr + 40, 8);
    memcpy(&h->checksum, hdr + 48, 8);
    memcpy(&h->handles, hdr + 56, 4);
    memcpy(&h->layout, hdr + 60, 4);
    return CD_OK;
}

cd_status cd_bind_check_size(cd_context *ctx, const char *name, const cd_bind_header *h, uint64_t expect,
                             uint64_t total)
{
    if (h->payload != expect)
        return cd_fail(ctx, CD_ERR_INPUT, "%s: payload size %llu does not match the counts (%llu expected)", name,
                       (unsigned long long)h->payload, (unsigned long long)expect);
    if (total < CD_HEADER_BYTES + h->payload)
        return cd_fail(ctx, CD_ERR_INPUT, "%s is truncated: %llu of %llu bytes", name, (unsigned long long)total,
                       (unsigned long long)(CD_HEADER_BYTES + h->payload));
    if (total > CD_HEADER_BYTES + h->payload)
        return cd_fail(ctx, CD_ERR_INPUT, "%s has %llu bytes of trailing data", name,
                       (unsigned long long)(total - CD_HEADER_BYTES - h->payload));
    return CD_OK;
}

/* From this size a bind file's payload goes around the page cache. */
#define DIRECT_BYTES ((uint64_t)64 << 20)

/* The header over the placeholder at offset 0: 1 on success. */
static int write_header(cd_atomic_file *af, int direct, const unsigned char *hdr)
{
    if (direct) return pwrite(fileno(af->file), hdr, CD_HEADER_BYTES, 0) == CD_HEADER_BYTES;
    return fseek(af->file, 0, SEEK_SET) == 0 && fwrite(hdr, 1, CD_HEADER_BYTES, af->file) == CD_HEADER_BYTES;
}

cd_status cd_bind_save_file(cd_context *ctx, const char *path, const cd_bind_header *h, cd_bind_emit_fn emit,
                            const void *obj)
{
    cd_atomic_file af;
    cd_status st = cd_atomic_open(ctx, path, &af);
    if (st != CD_OK) return st;
    setvbuf(af.file, NULL, _IOFBF, 1 << 20);
    unsigned char hdr[CD_HEADER_BYTES] = {0};
    cd_bind_sink s = {af.file, NULL, 0, 0, FNV_OFFSET, {0}, 0, 0, NULL};
    /* a large file into a temporary (never a device or a pipe) */
    if (af.temp_path && CD_HEADER_BYTES + h->payload >= DIRECT_BYTES) s.direct = cd_direct_open(fileno(af.file));
    const int direct = s.direct != NULL;
    if (direct) cd_direct_put(s.direct, hdr, sizeof hdr);
    else if (fwrite(hdr, 1, sizeof hdr, af.file) != sizeof hdr) s.failed = 1;
    if (!s.failed) st = emit(ctx, obj, &s);
    int err = s.failed ? errno : 0;
    if (direct) {
        const int derr = cd_direct_close(s.direct, NULL);
        s.direct = NULL;
        if (derr && !s.failed) s.failed = 1, err = derr;
    }
    /* a cancel asked for after the payload's last progress report (the writer's flush of the last tiles, up to
     * 0.4 s for 1 GB) still stops the commit: nothing written */
    if (st == CD_OK && !s.failed && cd_report_progress(ctx, "bind", 1.0))
        st = cd_fail(ctx, CD_ERR_CANCELLED, "cancelled before %s was written", path);
    if (st != CD_OK) {
        cd_atomic_abort(&af);
        return st;
    }
    if (!s.failed) {
        cd_bind_header done = *h;
        done.checksum = s.hash;
        cd_bind_encode_header(hdr, &done);
        if (!write_header(&af, direct, hdr)) {
            s.failed = 1;
            err = errno;
        }
    }
    return cd_atomic_commit(ctx, &af, s.failed, err);
}
