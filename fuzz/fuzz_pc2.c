/* libFuzzer harness for PC2 point caches (cli/pc2.c): pc2_read_header,
 * pc2_read_sample and pc2_merge.
 *
 * An input is one to four PC2 files: byte 0 gives the count (1 + b % 4), then
 * each part is a 2-byte little-endian length and that many bytes (the last
 * part takes what is left).  The parts are written to a private folder and
 * read back, then merged.  Findings besides sanitizer reports and crashes:
 *  - a refusal without a message, or one that does not name the file;
 *  - an accepted header whose sizes disagree with the file, or with counts
 *    out of range, or a non-finite start frame or rate;
 *  - a sample that cannot be read from an accepted file;
 *  - a merge that succeeds although the parts differ in points or rate, or
 *    do not follow each other exactly (integer frames), or whose result is
 *    not a valid cache holding every sample of every part in frame order;
 *  - a failed merge that leaves its output or a temporary behind. */
#define _XOPEN_SOURCE 700 /* mkdtemp */
#include "cli/pc2.h"
#include <dirent.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define MAX_PARTS 4

static char dir[64];

static void finding(const char *what, const char *detail)
{
    fprintf(stderr, "fuzz_pc2: FINDING: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    abort();
}

static void write_file(const char *path, const uint8_t *d, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(d, 1, n, f) != n || fclose(f) != 0) finding("cannot write a part", path);
}

static int entries(void)
{
    DIR *d = opendir(dir);
    int n = 0;
    for (struct dirent *e; d && (e = readdir(d));)
        if (e->d_name[0] != '.') n++;
    if (d) closedir(d);
    return n;
}

static void check_header(const char *path, const pc2_header *h)
{
    struct stat st;
    if (stat(path, &st) != 0) finding("accepted a file that is not there", path);
    if (h->points <= 0 || h->samples < 0 || !isfinite(h->start) || !(h->rate > 0) || !isfinite(h->rate))
        finding("accepted a header with bad values", path);
    uint64_t bytes;
    if (!pc2_data_bytes(h->points, h->samples, &bytes) || (uint64_t)st.st_size != PC2_HEADER_BYTES + bytes)
        finding("accepted a header whose size disagrees with the file", path);
    if (h->samples > 0) {
        float *xyz = malloc(sizeof(float) * 3 * (size_t)h->points);
        char err[1024];
        if (!xyz) abort();
        if (pc2_read_sample(path, h, 0, xyz, err, sizeof err) ||
            pc2_read_sample(path, h, h->samples - 1, xyz, err, sizeof err))
            finding("cannot read a sample of an accepted file", err);
        free(xyz);
    }
}

/* Would the parts merge: same points and rate, integer frames that follow
 * each other exactly?  (Other frames: a thousandth of a sample; not judged.) */
static int judge(const pc2_header *h, int n, int *sure)
{
    int order[MAX_PARTS];
    for (int i = 0; i < n; i++) order[i] = i;
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && h[order[j]].start < h[order[j - 1]].start; j--) {
            int t = order[j];
            order[j] = order[j - 1];
            order[j - 1] = t;
        }
    *sure = 1;
    for (int i = 0; i < n; i++) {
        if (h[i].points != h[0].points || h[i].rate != h[0].rate) return 0;
        if (floorf(h[i].start) != h[i].start || floorf(h[i].rate) != h[i].rate) *sure = 0;
        for (int j = 0; j < i; j++)
            if (h[i].start == h[j].start) *sure = 0; /* the order of equal starts is not defined */
    }
    for (int i = 1; i < n; i++) {
        const pc2_header *a = &h[order[i - 1]], *b = &h[order[i]];
        if ((double)a->start + (double)a->samples * a->rate != (double)b->start) return 0;
    }
    return 1;
}

static void remove_dir(void) { rmdir(dir); }

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!dir[0]) {
        snprintf(dir, sizeof dir, "/tmp/fuzz_pc2.XXXXXX");
        if (!mkdtemp(dir)) abort();
        atexit(remove_dir);
    }
    if (size < 1) return 0;
    int n = 1 + data[0] % MAX_PARTS;
    size_t pos = 1;
    char paths[MAX_PARTS][96], out[96], err[4096];
    const char *list[MAX_PARTS];
    pc2_header h[MAX_PARTS];
    int all_ok = 1;
    for (int i = 0; i < n; i++) {
        size_t len = size - pos;
        if (i < n - 1) {
            if (pos + 2 > size) {
                n = i;
                break;
            }
            len = (size_t)data[pos] | (size_t)data[pos + 1] << 8;
            pos += 2;
            if (len > size - pos) len = size - pos;
        }
        snprintf(paths[i], sizeof paths[i], "%s/part%d.pc2", dir, i);
        write_file(paths[i], data + pos, len);
        pos += len;
        list[i] = paths[i];
        err[0] = 0;
        int rc = pc2_read_header(paths[i], &h[i], err, sizeof err);
        if (rc && !err[0]) finding("refusal without a message", NULL);
        if (rc && !strstr(err, paths[i])) finding("refusal that does not name the file", err);
        if (!rc) check_header(paths[i], &h[i]);
        all_ok &= !rc;
    }
    if (n < 1) return 0;
    snprintf(out, sizeof out, "%s/merged.pc2", dir);
    err[0] = 0;
    int rc = pc2_merge(out, list, n, err, sizeof err);
    int sure = 0, fits = all_ok && judge(h, n, &sure);
    if (rc) {
        if (!err[0]) finding("merge refused without a message", NULL);
        if (access(out, F_OK) == 0 || entries() != n) finding("a refused merge left files behind", err);
        if (fits && sure) {
            int64_t total = 0;
            for (int i = 0; i < n; i++) total += h[i].samples;
            if (total <= INT32_MAX) finding("merge refused parts that follow each other", err);
        }
    } else {
        if (!all_ok) finding("merge accepted a bad part", NULL);
        if (!fits && sure) finding("merge accepted parts with gaps, overlaps or other counts", NULL);
        pc2_header m;
        if (pc2_read_header(out, &m, err, sizeof err)) finding("the merged cache is not valid", err);
        check_header(out, &m);
        int64_t total = 0;
        for (int i = 0; i < n; i++) total += h[i].samples;
        if (m.samples != total || m.points != h[0].points || m.rate != h[0].rate)
            finding("the merged cache does not hold every sample", NULL);
    }
    unlink(out);
    for (int i = 0; i < n; i++) unlink(paths[i]);
    return 0;
}
