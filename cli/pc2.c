/* PC2 point caches: writer, header reader, merge (see pc2.h). */
#include "pc2.h"
#include "outputs.h"
#include "core/output_path.h"
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

static const char signature[12] = "POINTCACHE2";

static int little_endian(void)
{
    const uint16_t one = 1;
    unsigned char b;
    memcpy(&b, &one, 1);
    return b == 1;
}

static void put_u32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)v;
    p[1] = (unsigned char)(v >> 8);
    p[2] = (unsigned char)(v >> 16);
    p[3] = (unsigned char)(v >> 24);
}

static uint32_t get_u32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static void put_f32(unsigned char *p, float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    put_u32(p, u);
}

static float get_f32(const unsigned char *p)
{
    uint32_t u = get_u32(p);
    float f;
    memcpy(&f, &u, 4);
    return f;
}

void pc2_encode_header(const pc2_header *h, unsigned char out[PC2_HEADER_BYTES])
{
    memcpy(out, signature, 12);
    put_u32(out + 12, (uint32_t)h->version);
    put_u32(out + 16, (uint32_t)h->points);
    put_f32(out + 20, h->start);
    put_f32(out + 24, h->rate);
    put_u32(out + 28, (uint32_t)h->samples);
}

static int write_all_at(int fd, const void *buf, size_t n, off_t off)
{
    const char *p = buf;
    while (n) {
        ssize_t r = pwrite(fd, p, n, off);
        if (r < 0) {
            if (errno == EINTR) continue;
            return errno ? errno : EIO;
        }
        if (r == 0) return ENOSPC;
        p += r;
        n -= (size_t)r;
        off += r;
    }
    return 0;
}

/* A temporary next to the file it will replace (cd_temp_create), with the
 * mode of that file if there is one. */
static int make_temp(const char *target, char **temp, char *err, size_t n)
{
    int fd = cd_temp_create(target, temp);
    if (fd < 0) {
        snprintf(err, n, "cannot write %s: %s", target, strerror(errno));
        return -1;
    }
    struct stat old;
    if (stat(target, &old) == 0 && S_ISREG(old.st_mode)) (void)fchmod(fd, old.st_mode & 07777);
    return fd;
}

int pc2_create(pc2_writer *w, const char *path, int32_t points, float start, float rate, char *err, size_t n)
{
    memset(w, 0, sizeof *w);
    w->fd = -1;
    w->points = points;
    w->start = start;
    w->rate = rate;
    int direct = 0;
    if (cd_output_path_resolve(path, &w->path, &direct, err, n)) {
        pc2_abort(w);
        return 1;
    }
    struct stat st;
    if (direct && stat(w->path, &st) == 0 && !S_ISCHR(st.st_mode)) {
        snprintf(err, n, "cannot write %s: it is a FIFO, and a point cache is written at offsets", path);
        pc2_abort(w);
        return 1;
    }
    if (direct) {
        w->fd = open(w->path, O_WRONLY);
        if (w->fd < 0) {
            snprintf(err, n, "cannot write %s: %s", path, strerror(errno));
            pc2_abort(w);
            return 1;
        }
    } else {
        w->fd = make_temp(w->path, &w->temp, err, n);
        if (w->fd < 0) {
            pc2_abort(w);
            return 1;
        }
    }
    pc2_header h = {1, points, start, rate, 0};
    unsigned char hb[PC2_HEADER_BYTES];
    pc2_encode_header(&h, hb);
    int e = write_all_at(w->fd, hb, sizeof hb, 0);
    if (e) {
        snprintf(err, n, "cannot write %s: %s", path, strerror(e));
        pc2_abort(w);
        return 1;
    }
    return 0;
}

int pc2_write_sample(pc2_writer *w, int64_t sample, const float *xyz, char *err, size_t n)
{
    size_t bytes = (size_t)w->points * 12;
    off_t off = (off_t)PC2_HEADER_BYTES + (off_t)sample * (off_t)bytes;
    int e;
    if (little_endian()) {
        e = write_all_at(w->fd, xyz, bytes, off);
    } else {
        unsigned char *tmp = malloc(bytes ? bytes : 1);
        if (!tmp) {
            snprintf(err, n, "cannot write %s: out of memory", w->path);
            return 1;
        }
        for (size_t i = 0; i < (size_t)w->points * 3; i++) put_f32(tmp + 4 * i, xyz[i]);
        e = write_all_at(w->fd, tmp, bytes, off);
        free(tmp);
    }
    if (e) {
        snprintf(err, n, "cannot write %s: %s", w->path, strerror(e));
        return 1;
    }
    return 0;
}

int pc2_write_points(pc2_writer *w, int64_t sample, int64_t first_point, int64_t count, const float *xyz, char *err,
                     size_t n)
{
    size_t bytes = (size_t)count * 12;
    off_t off = (off_t)PC2_HEADER_BYTES + (off_t)sample * (off_t)w->points * 12 + (off_t)first_point * 12;
    int e;
    if (little_endian()) {
        e = write_all_at(w->fd, xyz, bytes, off);
    } else {
        unsigned char *tmp = malloc(bytes ? bytes : 1);
        if (!tmp) {
            snprintf(err, n, "cannot write %s: out of memory", w->path);
            return 1;
        }
        for (size_t i = 0; i < (size_t)count * 3; i++) put_f32(tmp + 4 * i, xyz[i]);
        e = write_all_at(w->fd, tmp, bytes, off);
        free(tmp);
    }
    if (e) {
        snprintf(err, n, "cannot write %s: %s", w->path, strerror(e));
        return 1;
    }
    return 0;
}

void pc2_abort(pc2_writer *w)
{
    if (w->fd >= 0) close(w->fd);
    if (w->temp) unlink(w->temp);
    free(w->temp);
    free(w->path);
    memset(w, 0, sizeof *w);
    w->fd = -1;
}

int pc2_finish(pc2_writer *w, int32_t samples, char *err, size_t n)
{
    if (samples <= 0) {
        pc2_abort(w);
        return 0;
    }
    pc2_header h = {1, w->points, w->start, w->rate, samples};
    unsigned char hb[PC2_HEADER_BYTES];
    pc2_encode_header(&h, hb);
    int e = write_all_at(w->fd, hb, sizeof hb, 0);
    const char *what = "write";
    if (!e && w->temp) {
        off_t size = (off_t)PC2_HEADER_BYTES + (off_t)samples * (off_t)w->points * 12;
        if (ftruncate(w->fd, size) != 0) {
            e = errno;
            what = "truncate";
        } else if (fsync(w->fd) != 0 && errno != EINVAL && errno != ENOTSUP) {
            e = errno;
            what = "sync";
        }
    }
    int c = close(w->fd);
    w->fd = -1;
    if (!e && c != 0) {
        e = errno;
        what = "close";
    }
    if (!e && w->temp && rename(w->temp, w->path) != 0) {
        e = errno;
        what = "rename the temporary onto";
    }
    if (e) {
        snprintf(err, n, "cannot %s %s: %s", what, w->path, strerror(e));
        pc2_abort(w);
        return 1;
    }
    free(w->temp);
    w->temp = NULL;
    pc2_abort(w);
    return 0;
}

/* ------------------------------------------------------------------ */

static int decode_header(const char *path, const unsigned char *hb, size_t got, pc2_header *h, char *err, size_t n)
{
    if (got < PC2_HEADER_BYTES || memcmp(hb, signature, 12)) {
        snprintf(err, n, "%s: not a PC2 point cache (no POINTCACHE2 signature)", path);
        return 1;
    }
    h->version = (int32_t)get_u32(hb + 12);
    h->points = (int32_t)get_u32(hb + 16);
    h->start = get_f32(hb + 20);
    h->rate = get_f32(hb + 24);
    h->samples = (int32_t)get_u32(hb + 28);
    if (h->version != 1) {
        snprintf(err, n, "%s: PC2 version %d (only version 1 is known)", path, h->version);
        return 1;
    }
    if (h->points <= 0 || h->samples < 0) {
        snprintf(err, n, "%s: bad counts in the header (%d points, %d samples)", path, h->points, h->samples);
        return 1;
    }
    if (!isfinite(h->start) || !isfinite(h->rate) || !(h->rate > 0)) {
        snprintf(err, n, "%s: bad start frame or sample rate in the header (%g, %g)", path, h->start, h->rate);
        return 1;
    }
    return 0;
}

int pc2_read_header(const char *path, pc2_header *h, char *err, size_t n)
{
    memset(h, 0, sizeof *h);
    /* O_NONBLOCK: a FIFO must not block the open; it is refused below */
    int fd = open(path, O_RDONLY | O_NONBLOCK);
    if (fd < 0) {
        snprintf(err, n, "cannot open %s: %s", path, strerror(errno));
        return 2;
    }
    struct stat st;
    if (fstat(fd, &st) != 0) {
        snprintf(err, n, "cannot read %s: %s", path, strerror(errno));
        close(fd);
        return 2;
    }
    if (!S_ISREG(st.st_mode)) {
        snprintf(err, n, "%s: not a regular file (%s): a point cache is read at offsets", path,
                 S_ISDIR(st.st_mode)    ? "a directory"
                 : S_ISFIFO(st.st_mode) ? "a FIFO"
                 : S_ISCHR(st.st_mode)  ? "a character device"
                 : S_ISBLK(st.st_mode)  ? "a block device"
                                        : "a socket");
        close(fd);
        return 1;
    }
    unsigned char hb[PC2_HEADER_BYTES];
    ssize_t got = pread(fd, hb, sizeof hb, 0);
    int e = errno;
    close(fd);
    if (got < 0) {
        snprintf(err, n, "cannot read %s: %s", path, strerror(e));
        return 2;
    }
    if (decode_header(path, hb, (size_t)got, h, err, n)) return 1;
    uint64_t want;
    if (!pc2_data_bytes(h->points, h->samples, &want)) {
        snprintf(err, n, "%s: bad counts in the header: %d points x %d samples is more data than a file can hold", path,
                 h->points, h->samples);
        return 1;
    }
    want += PC2_HEADER_BYTES;
    if ((uint64_t)st.st_size != want) {
        snprintf(err, n, "%s: %s: the header says %d points x %d samples (%llu bytes), the file has %llu bytes", path,
                 (uint64_t)st.st_size < want ? "truncated" : "trailing data", h->points, h->samples,
                 (unsigned long long)want, (unsigned long long)st.st_size);
        return 1;
    }
    return 0;
}

int pc2_data_bytes(int64_t points, int64_t samples, uint64_t *bytes)
{
    /* at most 2^63 - 1 bytes with the header (off_t), checked before multiplying */
    const uint64_t limit = (uint64_t)INT64_MAX - PC2_HEADER_BYTES;
    if (points < 0 || samples < 0) return 0;
    uint64_t per_sample = (uint64_t)points * 12; /* points < 2^31 */
    if (samples && per_sample > limit / (uint64_t)samples) return 0;
    *bytes = per_sample * (uint64_t)samples;
    return 1;
}

int pc2_start_frame_error(int64_t frame, char *err, size_t n)
{
    float f = (float)frame;
    if ((double)f == (double)frame) return 0;
    snprintf(err, n,
             "frame %lld cannot start a point cache: PC2 keeps the start frame as a 32-bit float, exact for "
             "every frame number only up to 2^24 = 16777216 (it would read %.0f)",
             (long long)frame, (double)f);
    return 1;
}

int pc2_read_sample(const char *path, const pc2_header *h, int32_t sample, float *xyz, char *err, size_t n)
{
    if (sample < 0 || sample >= h->samples) {
        snprintf(err, n, "%s: no sample %d", path, sample);
        return 1;
    }
    int fd = open(path, O_RDONLY);
    if (fd < 0) {
        snprintf(err, n, "cannot open %s: %s", path, strerror(errno));
        return 2;
    }
    size_t bytes = (size_t)h->points * 12;
    unsigned char *buf = malloc(bytes);
    ssize_t got = buf ? pread(fd, buf, bytes, (off_t)PC2_HEADER_BYTES + (off_t)sample * (off_t)bytes) : -1;
    close(fd);
    if (got != (ssize_t)bytes) {
        free(buf);
        snprintf(err, n, "cannot read %s: %s", path, got < 0 ? strerror(errno) : "short read");
        return 2;
    }
    for (size_t i = 0; i < (size_t)h->points * 3; i++) xyz[i] = get_f32(buf + 4 * i);
    free(buf);
    return 0;
}

typedef struct part {
    const char *path;
    pc2_header h;
} part;

static int cmp_part(const void *a, const void *b)
{
    const part *x = a, *y = b;
    return x->h.start < y->h.start ? -1 : x->h.start > y->h.start;
}

/* Does part a follow part b without a gap or an overlap?  Integer frames
 * (integral starts and rate) are compared exactly; other frames to a
 * thousandth of a sample, where float can still tell samples apart. */
static int check_continues(const part *bp, const part *ap, char *err, size_t n)
{
    const pc2_header *b = &bp->h, *a = &ap->h;
    double expect = (double)b->start + (double)b->samples * b->rate, last = expect - b->rate;
    int integral = floorf(b->start) == b->start && floorf(a->start) == a->start && floorf(b->rate) == b->rate;
    double tol = 0;
    if (!integral) {
        float fe = (float)fabs(expect);
        double ulp = (double)nextafterf(fe, INFINITY) - fe;
        if (ulp > 1e-3 * a->rate) {
            snprintf(err, n,
                     "%s and %s: frames near %.10g with sample rate %g cannot be told apart in PC2's 32-bit "
                     "float start frame",
                     bp->path, ap->path, expect, a->rate);
            return 1;
        }
        tol = 1e-3 * a->rate + ulp;
    }
    if (fabs((double)a->start - expect) <= tol) return 0;
    if (integral && (double)(float)expect != expect)
        snprintf(err, n,
                 "%s covers frames %.10g to %.10g; the next part would have to start at frame %.10g, which "
                 "PC2's 32-bit float start frame cannot hold (every frame number only up to 2^24 = 16777216); %s "
                 "starts at %.10g",
                 bp->path, b->start, last, expect, ap->path, a->start);
    else if (a->start < expect)
        snprintf(err, n, "%s starts at frame %.10g, but %s covers frames %.10g to %.10g: the parts overlap", ap->path,
                 a->start, bp->path, b->start, last);
    else
        snprintf(err, n,
                 "%s ends at frame %.10g, %s starts at frame %.10g: frames are missing in between "
                 "(%.10g to %.10g)",
                 bp->path, last, ap->path, a->start, expect, (double)a->start - a->rate);
    return 1;
}

int pc2_merge(const char *out, const char *const *paths, int count, char *err, size_t n)
{
    if (count < 1) {
        snprintf(err, n, "no parts to merge");
        return 1;
    }
    part *p = calloc((size_t)count, sizeof *p);
    if (!p) {
        snprintf(err, n, "out of memory");
        return 2;
    }
    int rc = 0;
    for (int i = 0; i < count && !rc; i++) {
        p[i].path = paths[i];
        rc = pc2_read_header(paths[i], &p[i].h, err, n);
    }
    if (rc) {
        free(p);
        return rc;
    }
    qsort(p, (size_t)count, sizeof *p, cmp_part);
    int64_t total = 0;
    for (int i = 0; i < count; i++) {
        const pc2_header *a = &p[i].h;
        if (a->points != p[0].h.points) {
            snprintf(err, n, "%s has %d points, %s has %d: not parts of one cache", p[i].path, a->points, p[0].path,
                     p[0].h.points);
            free(p);
            return 1;
        }
        if (a->rate != p[0].h.rate) {
            snprintf(err, n, "%s has sample rate %g, %s has %g: not parts of one cache", p[i].path, a->rate, p[0].path,
                     p[0].h.rate);
            free(p);
            return 1;
        }
        total += a->samples;
        if (i == 0) continue;
        if (check_continues(&p[i - 1], &p[i], err, n)) {
            free(p);
            return 1;
        }
    }
    if (total > INT32_MAX) {
        snprintf(err, n, "too many samples (%lld)", (long long)total);
        free(p);
        return 1;
    }
    pc2_writer w;
    if (pc2_create(&w, out, p[0].h.points, p[0].h.start, p[0].h.rate, err, n)) {
        free(p);
        return 2;
    }
    size_t chunk = 1 << 20;
    char *buf = malloc(chunk);
    off_t woff = PC2_HEADER_BYTES;
    for (int i = 0; i < count && !rc && buf; i++) {
        int fd = open(p[i].path, O_RDONLY);
        if (fd < 0) {
            snprintf(err, n, "cannot open %s: %s", p[i].path, strerror(errno));
            rc = 2;
            break;
        }
        uint64_t left = 0;
        (void)pc2_data_bytes(p[i].h.points, p[i].h.samples, &left); /* checked by pc2_read_header */
        off_t roff = PC2_HEADER_BYTES;
        while (left && !rc) {
            size_t want = left < chunk ? (size_t)left : chunk;
            ssize_t got = pread(fd, buf, want, roff);
            if (got < 0 && errno == EINTR) continue;
            if (got <= 0) {
                snprintf(err, n, "cannot read %s: %s", p[i].path, got < 0 ? strerror(errno) : "file shrank");
                rc = 2;
                break;
            }
            int e = write_all_at(w.fd, buf, (size_t)got, woff);
            if (e) {
                snprintf(err, n, "cannot write %s: %s", out, strerror(e));
                rc = 2;
                break;
            }
            roff += got;
            woff += got;
            left -= (uint64_t)got;
        }
        close(fd);
    }
    if (!buf) {
        snprintf(err, n, "out of memory");
        rc = 2;
    }
    free(buf);
    free(p);
    if (rc) {
        pc2_abort(&w);
        return rc;
    }
    if (total == 0) {
        /* an empty cache is still a valid merge result */
        pc2_header h = {1, w.points, w.start, w.rate, 0};
        unsigned char hb[PC2_HEADER_BYTES];
        pc2_encode_header(&h, hb);
        int e = write_all_at(w.fd, hb, sizeof hb, 0);
        if (e || fsync(w.fd) != 0 || close(w.fd) != 0 || (w.temp && rename(w.temp, w.path) != 0)) {
            snprintf(err, n, "cannot write %s: %s", out, strerror(e ? e : errno));
            w.fd = -1;
            pc2_abort(&w);
            return 2;
        }
        w.fd = -1;
        free(w.temp);
        w.temp = NULL;
        pc2_abort(&w);
        return 0;
    }
    return pc2_finish(&w, (int32_t)total, err, n) ? 2 : 0;
}
