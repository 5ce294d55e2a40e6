/* Checksummed byte streams of bind files (bindfile.c, handle_file.c): a sink
 * writes to a FILE, a direct writer or a buffer, a source reads from either; both hash what
 * passes with FNV-1a (64-bit) over 64-bit words. */
#ifndef CD_BINDFILE_IO_H
#define CD_BINDFILE_IO_H
#include "internal.h"
#include <stdio.h>

#define CD_BIND_MAGIC "CDBIND\r\n"
#define CD_HEADER_BYTES 64
#define FNV_OFFSET 0xcbf29ce484222325ull
#define FNV_PRIME 0x100000001b3ull

typedef struct cd_bind_sink {
    FILE *file; /* or */
    unsigned char *mem;
    size_t mem_size, pos;
    uint64_t hash;
    unsigned char pending[8];
    int npending;
    int failed;
    struct cd_direct_writer *direct; /* instead of file: large files (core/direct_write.h) */
} cd_bind_sink;

typedef struct cd_bind_source {
    FILE *file;
    const unsigned char *mem;
    size_t mem_size, pos;
    cd_bind_sink hash;
} cd_bind_source;

/* The 64-byte header.  Version 1 (weights): word12 = precision, 56..63
 * reserved; version 2 (handle-space): word12 = kind (1), handles at 56,
 * layout at 60. */
typedef struct cd_bind_header {
    uint32_t version, word12;
    int64_t n, f;
    int32_t m, t;
    uint64_t payload, checksum;
    int32_t handles, layout;
} cd_bind_header;

void cd_bind_encode_header(unsigned char out[CD_HEADER_BYTES], const cd_bind_header *h);
/* Checks the magic and the header size, then decodes (no version checks). */
cd_status cd_bind_decode_header(cd_context *ctx, const char *name, const unsigned char *hdr, uint64_t total,
                                cd_bind_header *h);
/* Checks that the file is exactly the header and its payload. */
cd_status cd_bind_check_size(cd_context *ctx, const char *name, const cd_bind_header *h, uint64_t expect,
                             uint64_t total);

/* Writes a bind file atomically: a placeholder header, the payload from
 * emit(ctx, obj, sink), then the header (h with the payload's checksum) over
 * the placeholder, so a reader never sees a valid header on a partial file.
 * Files of 64 MB and more go around the page cache (core/direct_write.h).
 * Returns emit's error or CD_ERR_IO naming path. */
typedef cd_status (*cd_bind_emit_fn)(cd_context *ctx, const void *obj, cd_bind_sink *s);
cd_status cd_bind_save_file(cd_context *ctx, const char *path, const cd_bind_header *h, cd_bind_emit_fn emit,
                            const void *obj);

/* The pieces of a weight bind file (bindfile.c), for files written whole
 * or tile by tile (bindfile_stream.c): the header of its counts, then the
 * payload as head (cage, points, model triangles), the weight rows of one
 * binding after another, padding. */
cd_bind_header cd_binding_file_header(int64_t n, int32_t m, int32_t t, int64_t f, int double_precision);
void cd_binding_emit_head(cd_bind_sink *s, const double *rest_cage, int32_t m, const int32_t *cage_triangles, int32_t t,
                          const double *rest_points, int64_t n, const int32_t *model_triangles, int64_t f);
cd_status cd_binding_emit_weights(cd_context *ctx, const cd_binding *b, cd_bind_sink *s);
/* The same with the caller's buffer of CD_TILE rows (cage vertices x CD_TILE
 * weights); no context: a thread of its own may call it. */
void cd_binding_emit_rows(const cd_binding *b, cd_bind_sink *s, void *rows);
void cd_binding_emit_padding(cd_bind_sink *s, const cd_bind_header *h);

void cd_bind_hash(cd_bind_sink *s, const unsigned char *p, size_t len);
void cd_bind_put(cd_bind_sink *s, const void *data, size_t len);
/* Where the next len bytes may be written in place (the direct writer's or
 * the memory sink's buffer), then appended by cd_bind_commit (hashed there,
 * never copied); NULL if not (then cd_bind_put them). */
void *cd_bind_reserve(cd_bind_sink *s, size_t len);
void cd_bind_commit(cd_bind_sink *s, const void *reserved, size_t len);
/* A bind file opened for reading (core/input_file.h: a regular file, a FIFO
 * not waited on), or NULL with the error in ctx: CD_ERR_IO, or CD_ERR_INPUT
 * for a file that is not a regular one. */
FILE *cd_bind_open_input(cd_context *ctx, const char *path, cd_status *status);
/* 1 on success, 0 at the end of the data or on a read error. */
int cd_bind_get(cd_bind_source *src, void *out, size_t len);
/* The same without hashing: the caller hashes the bytes into src->hash in
 * their order (hash_behind.h). */
int cd_bind_get_unhashed(cd_bind_source *src, void *out, size_t len);
/* The checksum of everything read so far (a partial last word padded with zeros). */
uint64_t cd_bind_source_checksum(cd_bind_source *src);
#endif
