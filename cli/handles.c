/* Handle file reader with line-numbered errors. */
#include "handles.h"
#include "input.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void handles_free(handle_set *h)
{
    if (!h) return;
    free(h->index);
    free(h->target);
    memset(h, 0, sizeof *h);
}

int handles_parse(const char *name, const char *text, size_t len, int32_t nv, handle_set *out, char *err,
                  size_t err_size)
{
    memset(out, 0, sizeof *out);
    size_t cap = 0;
    int32_t *first_line = NULL; /* line where each cage vertex was first used */
    if (nv > 0) first_line = calloc((size_t)nv, sizeof *first_line);
    if (!first_line) {
        snprintf(err, err_size, "%s: out of memory", name);
        return 1;
    }
    size_t pos = 0;
    int line = 0, rc = 0;
    /* what the OBJ and JSON readers accept: a UTF-8 byte order mark, and
     * lines ended by LF, CR LF or CR alone */
    if (len >= 3 && !memcmp(text, "\xEF\xBB\xBF", 3)) pos = 3;
    while (pos < len && !rc) {
        size_t end = pos;
        while (end < len && text[end] != '\n' && text[end] != '\r') end++;
        line++;
        char buf[512];
        size_t l = end - pos;
        if (l >= sizeof buf) {
            snprintf(err, err_size, "%s:%d: line too long", name, line);
            rc = 1;
            break;
        }
        memcpy(buf, text + pos, l);
        buf[l] = 0;
        pos = end + 1 + (end + 1 < len && text[end] == '\r' && text[end + 1] == '\n');
        if (memchr(buf, 0, l)) {
            snprintf(err, err_size, "%s:%d: binary data (NUL byte)", name, line);
            rc = 1;
            break;
        }
        char *hash = strchr(buf, '#');
        if (hash) *hash = 0;
        char *p = buf;
        while (*p == ' ' || *p == '\t' || *p == '\r') p++;
        if (!*p) continue;
        char *tok[5];
        int nt = 0;
        for (char *s = strtok(p, " \t\r"); s; s = strtok(NULL, " \t\r")) {
            if (nt == 5) break;
            tok[nt++] = s;
        }
        if (nt != 4) {
            snprintf(err, err_size, "%s:%d: expected 'INDEX X Y Z', found %d field%s", name, line, nt > 4 ? 5 : nt,
                     nt == 1 ? "" : "s");
            rc = 1;
            break;
        }
        char *e;
        errno = 0;
        long idx = strtol(tok[0], &e, 10);
        if (*e || e == tok[0] || errno) {
            snprintf(err, err_size, "%s:%d: handle index '%s' is not an integer", name, line, tok[0]);
            rc = 1;
            break;
        }
        if (idx < 0 || idx >= nv) {
            snprintf(err, err_size, "%s:%d: handle index %ld is out of range (the cage has vertices 0 to %d)", name,
                     line, idx, nv - 1);
            rc = 1;
            break;
        }
        if (first_line[idx]) {
            snprintf(err, err_size, "%s:%d: cage vertex %ld is already a handle (line %d)", name, line, idx,
                     first_line[idx]);
            rc = 1;
            break;
        }
        double xyz[3];
        for (int j = 0; j < 3 && !rc; j++) {
            xyz[j] = strtod(tok[1 + j], &e);
            if (*e || e == tok[1 + j]) {
                snprintf(err, err_size, "%s:%d: coordinate '%s' is not a number", name, line, tok[1 + j]);
                rc = 1;
            } else if (!isfinite(xyz[j])) {
                snprintf(err, err_size, "%s:%d: coordinate '%s' is not finite", name, line, tok[1 + j]);
                rc = 1;
            }
        }
        if (rc) break;
        if ((size_t)out->count == cap) {
            cap = cap ? cap * 2 : 16;
            int32_t *ni = realloc(out->index, cap * sizeof *ni);
            if (ni) out->index = ni;
            double *nt3 = realloc(out->target, cap * 3 * sizeof *nt3);
            if (nt3) out->target = nt3;
            if (!ni || !nt3) {
                snprintf(err, err_size, "%s: out of memory", name);
                rc = 1;
                break;
            }
        }
        first_line[idx] = line;
        out->index[out->count] = (int32_t)idx;
        memcpy(out->target + 3 * out->count, xyz, sizeof xyz);
        out->count++;
    }
    free(first_line);
    if (!rc && out->count == 0) {
        snprintf(err, err_size, "%s: no handles (at least one is needed: without one the cage system is singular)",
                 name);
        rc = 1;
    }
    if (rc) handles_free(out);
    return rc;
}

int handles_read(const char *path, int32_t nv, handle_set *out, char *err, size_t err_size)
{
    memset(out, 0, sizeof *out);
    int code = 0;
    FILE *f = cli_open_input(path, &code, err, err_size);
    if (!f) return code;
    size_t cap = 1 << 16, len = 0;
    char *text = malloc(cap);
    size_t got;
    while (text && (got = fread(text + len, 1, cap - len, f)) > 0) {
        len += got;
        if (len == cap) {
            if (cap > ((size_t)1 << 30)) {
                free(text);
                text = NULL;
                break;
            }
            char *grown = realloc(text, cap * 2);
            if (!grown) {
                free(text);
                text = NULL;
                break;
            }
            text = grown;
            cap *= 2;
        }
    }
    int rerr = ferror(f);
    fclose(f);
    if (!text || rerr) {
        free(text);
        snprintf(err, err_size, "cannot read %s", path);
        return 2;
    }
    int rc = handles_parse(path, text, len, nv, out, err, err_size);
    free(text);
    return rc;
}
