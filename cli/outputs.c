/* Output identity checks and the output-target rule (see outputs.h). */
#define _XOPEN_SOURCE 700 /* realpath */
#include "outputs.h"
#include "core/output_path.h"
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

void cli_paths_init(cli_paths *p) { memset(p, 0, sizeof *p); }

void cli_paths_free(cli_paths *p)
{
    for (size_t i = 0; i < p->count; i++) {
        free(p->e[i].path);
        free(p->e[i].resolved);
    }
    free(p->e);
    free(p->dir_cache);
    free(p->dir_resolved);
    memset(p, 0, sizeof *p);
}

static cli_path_entry *add(cli_paths *p, const char *label, const char *path, int frame, int output)
{
    if (p->count == p->cap) {
        size_t cap = p->cap ? 2 * p->cap : 16;
        cli_path_entry *g = realloc(p->e, cap * sizeof *g);
        if (!g) return NULL;
        p->e = g;
        p->cap = cap;
    }
    cli_path_entry *e = &p->e[p->count];
    memset(e, 0, sizeof *e);
    e->path = strdup(path);
    if (!e->path) return NULL;
    e->label = label;
    e->frame = frame;
    e->output = output;
    p->count++;
    return e;
}

/* The folder of a file that does not exist yet, resolved: realpath of the
 * longest part that exists, the rest appended as spelled but with "." and
 * empty parts dropped and ".." applied (the folders animate will make). */
static char *resolve_new(cli_paths *p, const char *path)
{
    char dir[PATH_MAX];
    const char *slash = strrchr(path, '/');
    const char *name = slash ? slash + 1 : path;
    size_t dl = slash ? (size_t)(slash - path) : 0;
    if (dl >= sizeof dir) return NULL;
    memcpy(dir, path, dl);
    dir[dl] = 0;
    if (slash && dl == 0) strcpy(dir, "/");
    if (!slash) strcpy(dir, ".");
    char *base;
    if (p->dir_cache && !strcmp(p->dir_cache, dir)) base = strdup(p->dir_resolved);
    else {
        /* realpath of the longest existing prefix */
        char head[PATH_MAX], rest[PATH_MAX] = "", tmp[2 * PATH_MAX + 2];
        snprintf(head, sizeof head, "%s", dir);
        char *r;
        while (!(r = realpath(head, NULL))) {
            char *s = strrchr(head, '/');
            if (!s) {
                snprintf(tmp, sizeof tmp, "%s/%s", head, rest);
                snprintf(rest, sizeof rest, "%.4000s", tmp);
                strcpy(head, ".");
                continue;
            }
            snprintf(tmp, sizeof tmp, "%s/%s", s + 1, rest);
            snprintf(rest, sizeof rest, "%.4000s", tmp);
            if (s == head) {
                head[1] = 0;
                continue;
            }
            *s = 0;
        }
        char out[2 * PATH_MAX];
        snprintf(out, sizeof out, "%s", r);
        free(r);
        for (char *t = strtok(rest, "/"); t; t = strtok(NULL, "/")) {
            if (!strcmp(t, ".")) continue;
            if (!strcmp(t, "..")) {
                char *s = strrchr(out, '/');
                if (s && s != out) *s = 0;
                else strcpy(out, "/");
                continue;
            }
            size_t ol = strlen(out);
            snprintf(out + ol, sizeof out - ol, "%s%s", out[ol - 1] == '/' ? "" : "/", t);
        }
        base = strdup(out);
        free(p->dir_cache);
        free(p->dir_resolved);
        p->dir_cache = strdup(dir);
        p->dir_resolved = base ? strdup(base) : NULL;
        if (!p->dir_cache || !p->dir_resolved) {
            free(p->dir_cache);
            free(p->dir_resolved);
            p->dir_cache = p->dir_resolved = NULL;
        }
    }
    if (!base) return NULL;
    size_t n = strlen(base) + strlen(name) + 2;
    char *full = malloc(n);
    if (full) snprintf(full, n, "%s%s%s", base, base[strlen(base) - 1] == '/' ? "" : "/", name);
    free(base);
    return full;
}

int cli_paths_input(cli_paths *p, const char *label, const char *path)
{
    struct stat st;
    if (!path || stat(path, &st) != 0) return 0;
    cli_path_entry *e = add(p, label, path, INT_MIN, 0);
    if (!e) return -1;
    e->exists = 1;
    e->dev = st.st_dev;
    e->ino = st.st_ino;
    e->stream = S_ISCHR(st.st_mode);
    return 0;
}

int cli_paths_output(cli_paths *p, const char *label, const char *path, int frame, int fifo_ok, char *err, size_t n)
{
    char *target;
    int direct;
    if (cd_output_path_resolve(path, &target, &direct, err, n)) return 1;
    struct stat st;
    int exists = stat(target, &st) == 0;
    if (exists && S_ISFIFO(st.st_mode) && !fifo_ok) {
        snprintf(err, n, "cannot write %s: it is a FIFO, and a point cache is written at offsets", path);
        free(target);
        return 1;
    }
    cli_path_entry *e = add(p, label, path, frame, 1);
    if (!e) {
        free(target);
        snprintf(err, n, "out of memory");
        return 1;
    }
    if (exists) {
        e->exists = 1;
        e->dev = st.st_dev;
        e->ino = st.st_ino;
        e->stream = S_ISCHR(st.st_mode);
    } else {
        e->resolved = resolve_new(p, target);
        if (!e->resolved) {
            free(target);
            snprintf(err, n, "cannot resolve %s", path);
            return 1;
        }
    }
    free(target);
    return 0;
}

static int same_file(const cli_path_entry *x, const cli_path_entry *y)
{
    if (x->exists != y->exists) return 0;
    return x->exists ? x->dev == y->dev && x->ino == y->ino : !strcmp(x->resolved, y->resolved);
}

static int cmp_entry(const void *a, const void *b)
{
    const cli_path_entry *x = a, *y = b;
    if (x->exists != y->exists) return x->exists ? -1 : 1;
    if (x->exists && x->dev != y->dev) return x->dev < y->dev ? -1 : 1;
    if (x->exists && x->ino != y->ino) return x->ino < y->ino ? -1 : 1;
    if (!x->exists) {
        int c = strcmp(x->resolved, y->resolved);
        if (c) return c;
    }
    /* in a group of one file: outputs first, then by frame and spelling (a stable message) */
    if (x->output != y->output) return x->output ? -1 : 1;
    if (x->frame != y->frame) return x->frame < y->frame ? -1 : 1;
    return strcmp(x->path, y->path);
}

static void describe(const cli_path_entry *e, char *buf, size_t n)
{
    if (e->frame != INT_MIN) snprintf(buf, n, "%s for frame %d (%.1800s)", e->label, e->frame, e->path);
    else snprintf(buf, n, "%s (%.1800s)", e->label, e->path);
}

int cli_paths_check(cli_paths *p, char *err, size_t n)
{
    qsort(p->e, p->count, sizeof *p->e, cmp_entry);
    for (size_t i = 0, j; i < p->count; i = j) {
        for (j = i + 1; j < p->count && same_file(&p->e[i], &p->e[j]); j++) {}
        const cli_path_entry *a = &p->e[i], *b = &p->e[i + 1];
        /* outputs sort first: no output in the group means inputs only */
        if (j - i < 2 || !a->output || a->stream) continue;
        char da[2048], db[2048];
        describe(a, da, sizeof da);
        describe(b, db, sizeof db);
        snprintf(err, n, "%s and %s are the same file: %s", da, db,
                 b->output ? "one output would replace the other" : "the output would replace an input");
        return 1;
    }
    return 0;
}

/* ------------------------------------------------------------------ */
