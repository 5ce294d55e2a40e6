/* Handle-space bind files: format version 2 (README "Bind file").
 *
 * The header of version 1 (bindfile.c) with: 8 version 2, 12 kind (1:
 * handle-space), 56 i32 handle count h, 60 i32 layout (1 separable: h fields
 * per point, 2 general: 9 h).  Payload: rest cage m*3 f64, cage triangles
 * t*3 i32, rest points n*3 f64, model triangles f*3 i32, handles h i32,
 * solver (i32 laplacian, i32 exact, f64 weight), base n*3 f64, responses
 * n*fields f32 (point by point), zero padding to a multiple of 8 bytes.
 * Little-endian, checksummed as version 1. */
#include "bind/bindfile_io.h"
#include "bind/handle_binding.h"
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define CD_HANDLE_FILE_VERSION 2u
#define CD_HANDLE_FILE_KIND 1u

static uint64_t unpadded_bytes(const cd_bind_header *h, int32_t fields)
{
    return (uint64_t)h->m * 24 + (uint64_t)h->t * 12 + (uint64_t)h->n * 24 + (uint64_t)h->f * 12 +
           (uint64_t)h->handles * 4 + 16 + (uint64_t)h->n * 24 + (uint64_t)h->n * (uint64_t)fields * 4;
}

static cd_bind_header header_of(const cd_handle_binding *hb)
{
    cd_bind_header h = {CD_HANDLE_FILE_VERSION,
                        CD_HANDLE_FILE_KIND,
                        hb->point_count,
                        hb->model_triangle_count,
                        hb->cage_vertex_count,
                        hb->cage_triangle_count,
                        0,
                        0,
                        hb->handle_count,
                        hb->layout};
    h.payload = (unpadded_bytes(&h, hb->field_count) + 7) & ~(uint64_t)7;
    return h;
}

static cd_status emit_payload(cd_context *ctx, const void *obj, cd_bind_sink *s)
{
    const cd_handle_binding *hb = obj;
    (void)ctx;
    cd_bind_put(s, hb->rest_cage, sizeof(double) * 3 * (size_t)hb->cage_vertex_count);
    cd_bind_put(s, hb->cage_triangles, sizeof(int32_t) * 3 * (size_t)hb->cage_triangle_count);
    cd_bind_put(s, hb->rest_points, sizeof(double) * 3 * (size_t)hb->point_count);
    if (hb->model_triangle_count)
        cd_bind_put(s, hb->model_triangles, sizeof(int32_t) * 3 * (size_t)hb->model_triangle_count);
    cd_bind_put(s, hb->handles, sizeof(int32_t) * (size_t)hb->handle_count);
    int32_t solver[2] = {(int32_t)hb->laplacian, hb->exact};
    cd_bind_put(s, solver, sizeof solver);
    cd_bind_put(s, &hb->weight, sizeof hb->weight);
    cd_bind_put(s, hb->base, sizeof(double) * 3 * (size_t)hb->point_count);
    cd_bind_put(s, hb->response, sizeof(float) * (size_t)hb->field_count * (size_t)hb->point_count);
    cd_bind_header h = header_of(hb);
    static const unsigned char zeros[8] = {0};
    cd_bind_put(s, zeros, (size_t)(h.payload - unpadded_bytes(&h, hb->field_count)));
    return CD_OK;
}

cd_status cd_handle_binding_save(cd_context *ctx, const cd_handle_binding *hb, const char *path)
{
    if (!hb || !path) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_handle_binding_save: NULL argument");
    const cd_bind_header h = header_of(hb);
    return cd_bind_save_file(ctx, path, &h, emit_payload, hb);
}

static cd_status check_header(cd_context *ctx, const char *name, const cd_bind_header *h, uint64_t total)
{
    if (h->version == 1)
        return cd_fail(ctx, CD_ERR_INPUT,
                       "%s holds weights (bind file format version 1), not handle responses: "
                       "deform it with a deformed cage (`apply X.cgb DEFORMED_CAGE.obj`, cd_binding_load), or bind "
                       "again with --handles",
                       name);
    if (h->version != CD_HANDLE_FILE_VERSION || h->word12 != CD_HANDLE_FILE_KIND)
        return cd_fail(ctx, CD_ERR_INPUT,
                       "%s: bind file format version %u kind %u, this program reads versions "
                       "1 and 2: bind again",
                       name, h->version, h->word12);
    if (h->n < 1 || h->n > INT32_MAX - 16 || h->m < 4 || h->m > (1 << 24) || h->t < 4 || h->t > (1 << 26) || h->f < 0 ||
        h->f > ((int64_t)1 << 32) || h->handles < 1 || h->handles > h->m ||
        (h->layout != CD_HANDLE_LAYOUT_SEPARABLE && h->layout != CD_HANDLE_LAYOUT_GENERAL))
        return cd_fail(ctx, CD_ERR_INPUT,
                       "%s: implausible counts (%lld points, %d cage vertices, %d cage "
                       "triangles, %lld triangles, %d handles, layout %d)",
                       name, (long long)h->n, h->m, h->t, (long long)h->f, h->handles, h->layout);
    int32_t fields = h->layout == CD_HANDLE_LAYOUT_SEPARABLE ? h->handles : 9 * h->handles;
    return cd_bind_check_size(ctx, name, h, (unpadded_bytes(h, fields) + 7) & ~(uint64_t)7, total);
}

static cd_status read_payload(cd_context *ctx, const char *name, const cd_bind_header *h, cd_bind_source *src,
                              cd_handle_binding *hb)
{
    int32_t solver[2];
    int ok = cd_bind_get(src, hb->rest_cage, sizeof(double) * 3 * (size_t)h->m) &&
             cd_bind_get(src, hb->cage_triangles, sizeof(int32_t) * 3 * (size_t)h->t) &&
             cd_bind_get(src, hb->rest_points, sizeof(double) * 3 * (size_t)h->n) &&
             (!h->f || cd_bind_get(src, hb->model_triangles, sizeof(int32_t) * 3 * (size_t)h->f)) &&
             cd_bind_get(src, hb->handles, sizeof(int32_t) * (size_t)h->handles) &&
             cd_bind_get(src, solver, sizeof solver) && cd_bind_get(src, &hb->weight, sizeof hb->weight) &&
             cd_bind_get(src, hb->base, sizeof(double) * 3 * (size_t)h->n) &&
             cd_bind_get(src, hb->response, sizeof(float) * (size_t)hb->field_count * (size_t)h->n);
    unsigned char pad[8];
    if (ok) ok = cd_bind_get(src, pad, (size_t)(h->payload - unpadded_bytes(h, hb->field_count)));
    if (!ok) return cd_fail(ctx, CD_ERR_IO, "%s: read error or unexpected end of file", name);
    uint64_t sum = cd_bind_source_checksum(src);
    if (sum != h->checksum)
        return cd_fail(ctx, CD_ERR_INPUT, "%s is corrupted: checksum %016llx, expected %016llx", name,
                       (unsigned long long)sum, (unsigned long long)h->checksum);
    hb->laplacian = solver[0] == CD_LAPLACIAN_COTAN ? CD_LAPLACIAN_COTAN : CD_LAPLACIAN_UNIFORM;
    hb->exact = solver[1] != 0;
    if (solver[0] != CD_LAPLACIAN_UNIFORM && solver[0] != CD_LAPLACIAN_COTAN)
        return cd_fail(ctx, CD_ERR_INPUT, "%s: unknown Laplacian code %d", name, solver[0]);
    /* the writer stores 0 or 1: anything else was not written by it (and would not save back the same) */
    if (solver[1] != 0 && solver[1] != 1)
        return cd_fail(ctx, CD_ERR_INPUT, "%s: exact-handles flag %d is neither 0 nor 1", name, solver[1]);
    return CD_OK;
}

static cd_status check_indices(cd_context *ctx, const char *name, const cd_handle_binding *hb)
{
    for (int32_t i = 0; i < 3 * hb->cage_triangle_count; i++)
        if (hb->cage_triangles[i] < 0 || hb->cage_triangles[i] >= hb->cage_vertex_count)
            return cd_fail(ctx, CD_ERR_INPUT, "%s: cage triangle %d has an index out of range", name, i / 3);
    for (int64_t i = 0; i < 3 * hb->model_triangle_count; i++)
        if (hb->model_triangles[i] < 0 || hb->model_triangles[i] >= hb->point_count)
            return cd_fail(ctx, CD_ERR_INPUT, "%s: model triangle %lld has an index out of range", name,
                           (long long)(i / 3));
    unsigned char *seen = cd_calloc_array((size_t)hb->cage_vertex_count, 1);
    if (!seen) return cd_fail_alloc(ctx, "the handle check", (size_t)hb->cage_vertex_count, 1);
    cd_status st = CD_OK;
    for (int32_t i = 0; i < hb->handle_count && st == CD_OK; i++) {
        int32_t v = hb->handles[i];
        if (v < 0 || v >= hb->cage_vertex_count || seen[v])
            st = cd_fail(ctx, CD_ERR_INPUT, "%s: handle %d (cage vertex %d) is out of range or repeated", name, i, v);
        else seen[v] = 1;
    }
    free(seen);
    return st;
}

/* Structural checks after the checksum (a valid checksum on bad data means a bad writer). */
static cd_status check_contents(cd_context *ctx, const char *name, cd_handle_binding *hb)
{
    cd_status st = check_indices(ctx, name, hb);
    if (st != CD_OK) return st;
    size_t n3 = 3 * (size_t)hb->point_count;
    for (size_t i = 0; i < n3; i++)
        if (!isfinite(hb->rest_points[i]) || !isfinite(hb->base[i]))
            return cd_fail(ctx, CD_ERR_INPUT, "%s: point %zu is not finite", name, i / 3);
    for (int32_t i = 0; i < 3 * hb->cage_vertex_count; i++)
        if (!isfinite(hb->rest_cage[i]))
            return cd_fail(ctx, CD_ERR_INPUT, "%s: cage vertex %d is not finite", name, i / 3);
    for (size_t i = 0; i < (size_t)hb->point_count * (size_t)hb->field_count; i++)
        if (!isfinite(hb->response[i]))
            return cd_fail(ctx, CD_ERR_INPUT, "%s: response %zu of point %zu is not finite", name,
                           i % (size_t)hb->field_count, i / (size_t)hb->field_count);
    if (!isfinite(hb->weight) || hb->weight <= 0)
        return cd_fail(ctx, CD_ERR_INPUT, "%s: handle weight %g is not a positive number", name, hb->weight);
    for (int32_t i = 0; i < hb->handle_count; i++)
        memcpy(hb->rest_targets + 3 * i, hb->rest_cage + 3 * (size_t)hb->handles[i], sizeof(double) * 3);
    return CD_OK;
}

static cd_status read_file(cd_context *ctx, const char *path, FILE *f, cd_handle_binding **out)
{
    unsigned char hdr[CD_HEADER_BYTES] = {0};
    size_t got = fread(hdr, 1, sizeof hdr, f);
    uint64_t total = got;
    if (got == sizeof hdr && fseek(f, 0, SEEK_END) == 0) {
        long end = ftell(f);
        total = end > 0 ? (uint64_t)end : 0;
        if (fseek(f, CD_HEADER_BYTES, SEEK_SET) != 0) return cd_fail(ctx, CD_ERR_IO, "cannot read %s", path);
    }
    cd_bind_header h;
    cd_status st = cd_bind_decode_header(ctx, path, hdr, total, &h);
    if (st == CD_OK) st = check_header(ctx, path, &h, total);
    if (st != CD_OK) return st;
    cd_handle_binding *hb = calloc(1, sizeof *hb);
    if (!hb) return cd_fail_alloc(ctx, "a handle-space binding", 1, sizeof *hb);
    hb->point_count = h.n;
    hb->cage_vertex_count = h.m;
    hb->cage_triangle_count = h.t;
    hb->handle_count = h.handles;
    hb->layout = h.layout;
    hb->field_count = h.layout == CD_HANDLE_LAYOUT_SEPARABLE ? h.handles : 9 * h.handles;
    hb->model_triangle_count = h.f;
    st = cd_handle_binding_alloc_arrays(ctx, hb);
    if (st == CD_OK && h.f) {
        hb->model_triangles = cd_malloc_array((size_t)h.f * 3, sizeof(int32_t));
        if (!hb->model_triangles) st = cd_fail_alloc(ctx, "the model triangles", (size_t)h.f * 3, sizeof(int32_t));
    }
    cd_bind_source src = {f, NULL, 0, 0, {NULL, NULL, 0, 0, FNV_OFFSET, {0}, 0, 0, NULL}};
    if (st == CD_OK) st = read_payload(ctx, path, &h, &src, hb);
    if (st == CD_OK) st = check_contents(ctx, path, hb);
    if (st != CD_OK) {
        cd_handle_binding_destroy(hb);
        return st;
    }
    *out = hb;
    return CD_OK;
}

cd_status cd_handle_binding_load(cd_context *ctx, const char *path, cd_handle_binding **out)
{
    if (!out) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_handle_binding_load: out is NULL");
    *out = NULL;
    if (!path) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_handle_binding_load: path is NULL");
    cd_status st;
    FILE *f = cd_bind_open_input(ctx, path, &st);
    if (!f) return st;
    setvbuf(f, NULL, _IOFBF, 1 << 20);
    st = read_file(ctx, path, f, out);
    fclose(f);
    return st;
}

cd_status cd_bind_file_kind(cd_context *ctx, const char *path, cd_bind_kind *kind)
{
    if (!path || !kind) return cd_fail(ctx, CD_ERR_ARGUMENT, "cd_bind_file_kind: NULL argument");
    cd_status st;
    FILE *f = cd_bind_open_input(ctx, path, &st);
    if (!f) return st;
    unsigned char hdr[CD_HEADER_BYTES] = {0};
    size_t got = fread(hdr, 1, sizeof hdr, f);
    fclose(f);
    cd_bind_header h;
    st = cd_bind_decode_header(ctx, path, hdr, got, &h);
    if (st != CD_OK) return st;
    if (h.version == 1) *kind = CD_BIND_KIND_WEIGHTS;
    else if (h.version == CD_HANDLE_FILE_VERSION && h.word12 == CD_HANDLE_FILE_KIND) *kind = CD_BIND_KIND_HANDLES;
    else if (h.version == CD_HANDLE_FILE_VERSION)
        return cd_fail(ctx, CD_ERR_INPUT,
                       "%s: bind file format version 2 with an unknown kind %u (this program reads "
                       "version 2 kind 1, handle-space bindings, and version 1, weights)",
                       path, h.word12);
    else
        return cd_fail(ctx, CD_ERR_INPUT, "%s: bind file format version %u, this program reads versions 1 and 2", path,
                       h.version);
    return CD_OK;
}
