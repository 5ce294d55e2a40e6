/* Meshes from and to OBJ files: cd_mesh_* and cd_write_obj.
 *
 * Reading is obj_io.cpp (tinyobjloader plus a validating scan).  Writing is
 * done here with plain write(2) calls on a big buffer, to "PATH.tmp.XXXXXX"
 * in the same directory, then renamed onto PATH; every write, fsync and
 * close is checked and the temporary is removed on any failure.
 *
 * Numbers are written so that strtod gives back exactly the same double:
 * the shortest decimal of at most 15 significant digits that converts back
 * to the value (found with exact double arithmetic, no printf), else
 * "%.17g" in the C locale. */
#include "core/atomic_file.h"
#include "internal.h"
#include "io/normals.h"
#include "io/obj_io.h"
#include <inttypes.h>

#include <errno.h>
#include <fcntl.h>
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

struct cd_mesh {
    cd_obj_data *obj;
    int has_normals; /* some corner of the input had a normal */
};

/* ------------------------------------------------------------------ */
/* Loading and queries                                                  */

cd_status cd_mesh_load_obj(cd_context *ctx, const char *path, cd_mesh **out)
{
    if (!out) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_mesh_load_obj: out is NULL");
    *out = NULL;
    if (!path) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_mesh_load_obj: path is NULL");
    char err[2048];
    cd_obj_data *obj = NULL;
    cd_status st = cd_obj_read(path, &obj, err, sizeof err);
    if (st != CD_OK) return cd_fail(ctx, st, "%s", err);
    cd_mesh *mesh = calloc(1, sizeof *mesh);
    if (!mesh) {
        cd_obj_free(obj);
        return cd_fail(ctx, CD_ERR_MEMORY, "%s: out of memory", path);
    }
    mesh->obj = obj;
    if (obj->corner_normal)
        for (int64_t i = 0; i < obj->corner_count && !mesh->has_normals; i++)
            if (obj->corner_normal[i] >= 0) mesh->has_normals = 1;
    *out = mesh;
    return CD_OK;
}

void cd_mesh_destroy(cd_mesh *mesh)
{
    if (!mesh) return;
    cd_obj_free(mesh->obj);
    free(mesh);
}

int64_t cd_mesh_vertex_count(const cd_mesh *mesh) { return mesh ? mesh->obj->vertex_count : 0; }
int64_t cd_mesh_triangle_count(const cd_mesh *mesh) { return mesh ? mesh->obj->triangle_count : 0; }
const double *cd_mesh_vertices(const cd_mesh *mesh) { return mesh ? mesh->obj->positions : NULL; }
const int32_t *cd_mesh_triangles(const cd_mesh *mesh) { return mesh ? mesh->obj->triangles : NULL; }

/* ------------------------------------------------------------------ */
/* Buffered output to a file descriptor                                 */

#define WRITER_BUFFER (1u << 20)
#define WRITER_SLACK 512 /* a number, an index triple or a short line always fits */

typedef struct writer {
    int fd;
    char *buf;
    size_t len;
    int err; /* errno of the first failure, 0 while all is well */
} writer;

static void w_flush(writer *w)
{
    size_t off = 0;
    while (off < w->len && !w->err) {
        ssize_t r = write(w->fd, w->buf + off, w->len - off);
        if (r < 0) {
            if (errno == EINTR) continue;
            w->err = errno ? errno : EIO;
        } else if (r == 0) {
            w->err = ENOSPC;
        } else {
            off += (size_t)r;
        }
    }
    w->len = 0;
}

/* Room for WRITER_SLACK bytes at w->buf + w->len. */
static inline char *w_room(writer *w)
{
    if (w->len + WRITER_SLACK > WRITER_BUFFER) w_flush(w);
    return w->buf + w->len;
}
static inline void w_done(writer *w, char *end) { w->len = (size_t)(end - w->buf); }

static void w_bytes(writer *w, const char *s, size_t n)
{
    while (n) {
        if (w->len == WRITER_BUFFER) w_flush(w);
        size_t k = WRITER_BUFFER - w->len;
        if (k > n) k = n;
        memcpy(w->buf + w->len, s, k);
        w->len += k;
        s += k;
        n -= k;
    }
}
static void w_str(writer *w, const char *s) { w_bytes(w, s, strlen(s)); }

static char *put_u64(char *p, uint64_t u)
{
    char tmp[24];
    int n = 0;
    do {
        tmp[n++] = (char)('0' + u % 10);
        u /= 10;
    } while (u);
    while (n) *p++ = tmp[--n];
    return p;
}

static const double pow10_table[16] = {1e0, 1e1, 1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                       1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};

/* A double that strtod reads back bit for bit (at most 32 bytes). */
static char *put_double(char *p, double x)
{
    if (x == 0) {
        if (signbit(x)) *p++ = '-';
        *p++ = '0';
        return p;
    }
    double a = fabs(x);
    if (a < 1e15) {
        /* Smallest k with a == m / 10^k for an integer m < 10^15: then the
         * decimal m e-k is what strtod turns back into a (both m and 10^k
         * are exact doubles and the division is one correctly rounded
         * operation on the same rational number). */
        for (int k = 0; k < 16; k++) {
            double s = a * pow10_table[k];
            if (s >= 1e15) break;
            double m = nearbyint(s);
            if (m / pow10_table[k] != a) continue;
            char digits[24];
            char *e = put_u64(digits, (uint64_t)m);
            int nd = (int)(e - digits);
            if (x < 0) *p++ = '-';
            if (nd > k) {
                memcpy(p, digits, (size_t)(nd - k));
                p += nd - k;
                if (k) {
                    *p++ = '.';
                    memcpy(p, digits + nd - k, (size_t)k);
                    p += k;
                }
            } else {
                *p++ = '0';
                *p++ = '.';
                for (int i = nd; i < k; i++) *p++ = '0';
                memcpy(p, digits, (size_t)nd);
                p += nd;
            }
            return p;
        }
    }
    int n = snprintf(p, 40, "%.17g", x); /* C locale: see c_locale_scope */
    return p + (n > 0 ? n : 0);
}

/* A unit normal component, 8 decimals, trailing zeros dropped. */
static char *put_unit(char *p, double x)
{
    double a = fabs(x);
    if (!(a <= 1)) a = 1;
    uint64_t m = (uint64_t)llround(a * 1e8);
    if (m == 0) {
        *p++ = '0';
        return p;
    }
    if (x < 0) *p++ = '-';
    *p++ = (char)('0' + m / 100000000u);
    uint64_t f = m % 100000000u;
    if (f) {
        char d[8];
        for (int i = 7; i >= 0; i--) {
            d[i] = (char)('0' + f % 10);
            f /= 10;
        }
        int n = 8;
        while (d[n - 1] == '0') n--;
        *p++ = '.';
        memcpy(p, d, (size_t)n);
        p += n;
    }
    return p;
}

/* ------------------------------------------------------------------ */
/* Atomic file replacement                                              */

typedef cd_status (*body_fn)(writer *w, const void *arg, cd_context *ctx, const char *path);

static cd_status write_atomically(cd_context *ctx, const char *path, body_fn body, const void *arg)
{
    char ebuf[256];
    char *tmp = NULL, *target = NULL;
    int direct = 0;
    cd_status ts = cd_output_target(ctx, path, &target, &direct);
    if (ts != CD_OK) return ts;
    char *buf = malloc(WRITER_BUFFER);
    if (!buf) {
        free(target);
        return cd_fail(ctx, CD_ERR_MEMORY, "cannot write %s: out of memory allocating the write buffer (%u bytes)",
                       path, WRITER_BUFFER);
    }
    /* a device or FIFO (/dev/stdout, /dev/full) is written in place: a
     * rename would replace the node with a regular file */
    struct stat old;
    int exists = stat(target, &old) == 0;
    mode_t mode = exists && S_ISREG(old.st_mode) ? (old.st_mode & 07777) : 0;
    int fd = direct ? open(target, O_WRONLY | O_TRUNC) : cd_temp_create(target, &tmp);
    if (fd < 0) {
        int e = errno;
        if (strerror_r(e, ebuf, sizeof ebuf) != 0) ebuf[0] = 0;
        cd_status st = cd_fail(ctx, CD_ERR_IO, "cannot write %s: %s", path, ebuf);
        free(target);
        free(buf);
        return st;
    }
    if (mode) (void)fchmod(fd, mode); /* the mode of the file it replaces; best effort */

    locale_t c_locale = newlocale(LC_ALL_MASK, "C", (locale_t)0);
    locale_t old_locale = c_locale ? uselocale(c_locale) : (locale_t)0;
    writer w = {fd, buf, 0, 0};
    cd_status st = body(&w, arg, ctx, path);
    if (c_locale) {
        uselocale(old_locale);
        freelocale(c_locale);
    }
    if (st == CD_OK) {
        w_flush(&w);
        int e = w.err;
        const char *what = "write";
        if (!e && !direct && fsync(fd) != 0 && errno != EINVAL && errno != ENOTSUP) {
            e = errno;
            what = "sync";
        }
        int c = close(fd);
        fd = -1;
        if (!e && c != 0) {
            e = errno;
            what = "close";
        }
        if (!e && !direct && rename(tmp, target) != 0) {
            e = errno;
            what = "rename the temporary onto";
        }
        if (e) {
            if (strerror_r(e, ebuf, sizeof ebuf) != 0) ebuf[0] = 0;
            st = cd_fail(ctx, CD_ERR_IO, "cannot %s %s: %s", what, path, ebuf);
        }
    }
    if (fd >= 0) close(fd);
    if (st != CD_OK && !direct) unlink(tmp);
    free(tmp);
    free(target);
    free(buf);
    return st;
}

/* ------------------------------------------------------------------ */
/* cd_mesh_save_obj                                                     */

typedef struct save_args {
    const cd_mesh *mesh;
    const double *pos;
} save_args;

static void put_statement(writer *w, const char *keyword, const char *text)
{
    w_str(w, keyword);
    if (text[0]) {
        w_bytes(w, " ", 1);
        w_str(w, text);
    }
    w_bytes(w, "\n", 1);
}

static cd_status save_body(writer *w, const void *varg, cd_context *ctx, const char *path)
{
    const save_args *a = varg;
    const cd_obj_data *o = a->mesh->obj;
    const double *P = a->pos;
    const int normals = a->mesh->has_normals;
    char *p;

    w_str(w, "# cagedeform ");
    w_str(w, cd_version());
    w_str(w, "\n");
    for (int32_t i = 0; i < o->mtllib_count; i++) put_statement(w, "mtllib", o->names[o->mtllibs[i]]);

    for (int32_t i = 0; i < o->vertex_count; i++) {
        p = w_room(w);
        *p++ = 'v';
        for (int c = 0; c < 3; c++) {
            *p++ = ' ';
            p = put_double(p, P[3 * (size_t)i + c]);
        }
        *p++ = '\n';
        w_done(w, p);
    }
    for (int32_t i = 0; i < o->texcoord_count; i++) {
        p = w_room(w);
        *p++ = 'v';
        *p++ = 't';
        for (int c = 0; c < o->texcoord_dims; c++) {
            *p++ = ' ';
            p = put_double(p, o->texcoords[3 * (size_t)i + c]);
        }
        *p++ = '\n';
        w_done(w, p);
    }
    if (normals) {
        /* area-weighted vertex normals of the new positions (normals.c) */
        double *acc = cd_malloc_array((size_t)o->vertex_count * 3, sizeof(double));
        if (!acc) return cd_fail(ctx, CD_ERR_MEMORY, "cannot write %s: out of memory for normals", path);
        cd_polygon_normals(P, o->vertex_count, o->face_count, o->face_start, o->corner_vertex, acc);
        for (int32_t i = 0; i < o->vertex_count; i++) {
            const double *t = acc + 3 * (size_t)i;
            p = w_room(w);
            *p++ = 'v';
            *p++ = 'n';
            for (int c = 0; c < 3; c++) {
                *p++ = ' ';
                p = put_unit(p, t[c]);
            }
            *p++ = '\n';
            w_done(w, p);
        }
        free(acc);
    }

    int32_t cur_o = -1, cur_g = -1, cur_m = -1;
    uint32_t cur_s = 0;
    for (int32_t r = 0; r < o->run_count; r++) {
        const cd_obj_run *run = &o->runs[r];
        int64_t f_end = r + 1 < o->run_count ? o->runs[r + 1].first_face : o->face_count;
        if (run->object != cur_o && run->object >= 0) put_statement(w, "o", o->names[run->object]);
        if (run->group != cur_g && run->group >= 0) put_statement(w, "g", o->names[run->group]);
        if (run->material != cur_m && run->material >= 0) put_statement(w, "usemtl", o->names[run->material]);
        if (run->smoothing != cur_s) {
            p = w_room(w);
            memcpy(p, "s ", 2);
            p += 2;
            if (run->smoothing) {
                p = put_u64(p, run->smoothing);
            } else {
                memcpy(p, "off", 3);
                p += 3;
            }
            *p++ = '\n';
            w_done(w, p);
        }
        cur_o = run->object;
        cur_g = run->group;
        cur_m = run->material;
        cur_s = run->smoothing;
        for (int64_t f = run->first_face; f < f_end; f++) {
            p = w_room(w);
            *p++ = 'f';
            w_done(w, p);
            for (int64_t k = o->face_start[f]; k < o->face_start[f + 1]; k++) {
                int32_t v = o->corner_vertex[k] + 1;
                int32_t vt = o->corner_texcoord ? o->corner_texcoord[k] : -1;
                int has_n = o->corner_normal && o->corner_normal[k] >= 0;
                p = w_room(w);
                *p++ = ' ';
                p = put_u64(p, (uint64_t)v);
                if (vt >= 0 || has_n) {
                    *p++ = '/';
                    if (vt >= 0) p = put_u64(p, (uint64_t)vt + 1);
                    if (has_n) {
                        *p++ = '/';
                        p = put_u64(p, (uint64_t)v); /* one recomputed normal per vertex */
                    }
                }
                w_done(w, p);
            }
            p = w_room(w);
            *p++ = '\n';
            w_done(w, p);
        }
        if (w->err) break; /* the disk is full: stop early */
    }
    return CD_OK;
}

/* The positions to use: the caller's (checked for length) or the mesh's own. */
static cd_status mesh_positions(cd_context *ctx, const char *fn, const cd_mesh *mesh, const double *positions,
                                size_t positions_len, const double **out)
{
    size_t need = 3 * (size_t)mesh->obj->vertex_count;
    *out = positions ? positions : mesh->obj->positions;
    if (positions && positions_len < need)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: the positions have %zu values, the mesh's %d vertices need %zu", fn,
                       positions_len, mesh->obj->vertex_count, need);
    return CD_OK;
}

cd_status cd_mesh_normals(cd_context *ctx, const cd_mesh *mesh, const double *positions, size_t positions_len,
                          double *normals, size_t normals_capacity)
{
    if (!mesh || !normals) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_mesh_normals: NULL mesh or normals");
    const double *P;
    cd_status st = mesh_positions(ctx, "cd_mesh_normals", mesh, positions, positions_len, &P);
    if (st != CD_OK) return st;
    const cd_obj_data *o = mesh->obj;
    if (normals_capacity < 3 * (size_t)o->vertex_count)
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_mesh_normals: normals hold %zu values, %d vertices need %zu",
                       normals_capacity, o->vertex_count, 3 * (size_t)o->vertex_count);
    cd_polygon_normals(P, o->vertex_count, o->face_count, o->face_start, o->corner_vertex, normals);
    return CD_OK;
}

cd_status cd_mesh_save_obj(cd_context *ctx, const cd_mesh *mesh, const double *positions, size_t positions_len,
                           const char *path)
{
    if (!mesh) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_mesh_save_obj: mesh is NULL");
    if (!path) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_mesh_save_obj: path is NULL");
    const double *P;
    cd_status st = mesh_positions(ctx, "cd_mesh_save_obj", mesh, positions, positions_len, &P);
    if (st != CD_OK) return st;
    for (size_t i = 0; i < (size_t)mesh->obj->vertex_count * 3; i++)
        if (!isfinite(P[i]))
            return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_mesh_save_obj: %s: vertex %zu has a non-finite coordinate", path,
                           i / 3);
    save_args a = {mesh, P};
    return write_atomically(ctx, path, save_body, &a);
}

/* ------------------------------------------------------------------ */
/* cd_write_obj                                                         */

typedef struct plain_args {
    const double *v;
    int32_t nv;
    const int32_t *t;
    int32_t nt;
} plain_args;

static cd_status plain_body(writer *w, const void *varg, cd_context *ctx, const char *path)
{
    const plain_args *a = varg;
    (void)ctx;
    (void)path;
    w_str(w, "# cagedeform ");
    w_str(w, cd_version());
    w_str(w, "\n");
    for (int32_t i = 0; i < a->nv; i++) {
        char *p = w_room(w);
        *p++ = 'v';
        for (int c = 0; c < 3; c++) {
            *p++ = ' ';
            p = put_double(p, a->v[3 * (size_t)i + c]);
        }
        *p++ = '\n';
        w_done(w, p);
    }
    for (int32_t i = 0; i < a->nt; i++) {
        char *p = w_room(w);
        *p++ = 'f';
        for (int c = 0; c < 3; c++) {
            *p++ = ' ';
            p = put_u64(p, (uint64_t)a->t[3 * (size_t)i + c] + 1);
        }
        *p++ = '\n';
        w_done(w, p);
        if (w->err) break;
    }
    return CD_OK;
}

cd_status cd_write_obj(cd_context *ctx, const char *path, const double *vertices, int64_t vertex_count64,
                       const int32_t *triangles, int64_t triangle_count64)
{
    if (!path) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_write_obj: path is NULL");
    if (vertex_count64 < 0 || triangle_count64 < 0)
        return cd_fail(ctx, CD_ERR_ARGUMENT,
                       "cd_write_obj: %s: negative count (%" PRId64 " vertices, %" PRId64 " triangles)", path,
                       vertex_count64, triangle_count64);
    if (cd_check_max_count(ctx, "cd_write_obj", "vertex", vertex_count64) != CD_OK ||
        cd_check_max_count(ctx, "cd_write_obj", "triangle", triangle_count64) != CD_OK)
        return CD_ERR_ARGUMENT;
    const int32_t vertex_count = (int32_t)vertex_count64, triangle_count = (int32_t)triangle_count64;
    if ((vertex_count && !vertices) || (triangle_count && !triangles))
        return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_write_obj: %s: array is NULL", path);
    for (size_t i = 0; i < (size_t)vertex_count * 3; i++)
        if (!isfinite(vertices[i]))
            return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_write_obj: %s: vertex %zu has a non-finite coordinate", path,
                           i / 3);
    for (size_t i = 0; i < (size_t)triangle_count * 3; i++)
        if (triangles[i] < 0 || triangles[i] >= vertex_count)
            return cd_fail(ctx, CD_ERR_ARGUMENT,
                           "cd_write_obj: %s: triangle %zu has index %d, out of range (%d vertices)", path, i / 3,
                           (int)triangles[i], (int)vertex_count);
    plain_args a = {vertices, vertex_count, triangles, triangle_count};
    return write_atomically(ctx, path, plain_body, &a);
}
