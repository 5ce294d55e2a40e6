/* PC2 point caches (3ds Max / Blender "Point Cache 2"), little endian:
 *   char[12] "POINTCACHE2\0", int32 version 1, int32 point count,
 *   float32 start frame, float32 sample rate (frames per sample),
 *   int32 sample count, then float32 x y z per point per sample.
 * Writer (temporary + rename, samples written in any order with pwrite),
 * header reader and merge.  Depends on libc only. */
#ifndef CD_CLI_PC2_H
#define CD_CLI_PC2_H
#include <stddef.h>
#include <stdint.h>

#define PC2_HEADER_BYTES 32

typedef struct pc2_header {
    int32_t version;
    int32_t points;
    float start;
    float rate;
    int32_t samples;
} pc2_header;

typedef struct pc2_writer {
    int fd;
    char *path;
    char *temp; /* NULL when writing a device directly */
    int32_t points;
    float start, rate;
} pc2_writer;

/* Creates PATH.tmp.XXXXXX (or opens a character device directly). */
int pc2_create(pc2_writer *w, const char *path, int32_t points, float start, float rate, char *err, size_t err_size);
/* Writes sample number `sample` (0-based) of points x 3 floats.  Different
 * samples may be written from different threads at once. */
int pc2_write_sample(pc2_writer *w, int64_t sample, const float *xyz, char *err, size_t err_size);
/* Writes points [first_point, first_point + count) of sample `sample`
 * (count x 3 floats): a streamed run writes each sample tile by tile. */
int pc2_write_points(pc2_writer *w, int64_t sample, int64_t first_point, int64_t count, const float *xyz, char *err,
                     size_t err_size);
/* Writes the header with `samples` samples, truncates to exactly that many,
 * syncs and renames onto the path.  samples == 0 aborts (nothing written). */
int pc2_finish(pc2_writer *w, int32_t samples, char *err, size_t err_size);
void pc2_abort(pc2_writer *w);

/* Header bytes for a cache (what pc2_finish writes). */
void pc2_encode_header(const pc2_header *h, unsigned char out[PC2_HEADER_BYTES]);
/* Reads and checks a header: signature, version 1, counts, and that the
 * file size is exactly header + points x samples x 12 (in 64 bits, overflow
 * refused).  Only regular files (a FIFO is refused, never waited on).
 * Returns 0, 1 (bad file) or 2 (cannot read). */
int pc2_read_header(const char *path, pc2_header *h, char *err, size_t err_size);
/* Bytes of points x samples x 12 in *bytes; 0 if that overflows (more than a
 * file can hold with its header), else 1. */
int pc2_data_bytes(int64_t points, int64_t samples, uint64_t *bytes);
/* 0 if frame can be a PC2 start frame (a float exactly equal to it), else 1
 * with a message naming the limit. */
int pc2_start_frame_error(int64_t frame, char *err, size_t err_size);
/* Reads sample `sample` (points x 3 floats) into xyz. */
int pc2_read_sample(const char *path, const pc2_header *h, int32_t sample, float *xyz, char *err, size_t err_size);
/* Merges parts (any order) into one cache at out: same point count and
 * rate, contiguous frames without gaps or overlaps.  Atomic.  Returns 0,
 * 1 (parts do not fit together / bad part) or 2 (I/O). */
int pc2_merge(const char *out, const char *const *parts, int part_count, char *err, size_t err_size);
#endif
