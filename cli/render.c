/* Software rasterizer and PNG writer for preview pictures (see render.h). */
#include "render.h"
#include "common.h"
#include "outputs.h"
#include "core/output_path.h"
#include <errno.h>
#include <fcntl.h>
#include <float.h>
#include <math.h>
#include <png.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define SS 2 /* supersampling per axis */

void render_options_init(render_options *o)
{
    o->width = 480;
    o->height = 360;
    o->azimuth = 30;
    o->elevation = 20;
    o->fit_wire = 1;
}

typedef struct camera {
    double eye[3], right[3], up[3], fwd[3];
    double scale, cx, cy; /* screen = (x/z * scale + cx, -y/z * scale + cy) */
} camera;

/* camera space: x right, y up, z forward (distance along the view) */
static void to_camera(const camera *c, const double *p, double out[3])
{
    double d[3] = {p[0] - c->eye[0], p[1] - c->eye[1], p[2] - c->eye[2]};
    out[0] = d[0] * c->right[0] + d[1] * c->right[1] + d[2] * c->right[2];
    out[1] = d[0] * c->up[0] + d[1] * c->up[1] + d[2] * c->up[2];
    out[2] = d[0] * c->fwd[0] + d[1] * c->fwd[1] + d[2] * c->fwd[2];
}

typedef struct raster {
    int w, h;
    float *color; /* w x h x 3 */
    float *inv_z; /* 1/z, larger is nearer; 0 = empty */
} raster;

/* Screen position (supersampled pixels) and 1/z of a camera-space point. */
static void project(const camera *c, const double q[3], double s[3])
{
    double iz = 1 / q[2];
    s[0] = q[0] * iz * c->scale + c->cx;
    s[1] = -q[1] * iz * c->scale + c->cy;
    s[2] = iz;
}

static void draw_triangle(raster *r, const double a[3], const double b[3], const double c[3], const float ia[3],
                          const float ib[3], const float ic[3])
{
    double area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if (area == 0 || !isfinite(area)) return;
    int x0 = (int)floor(fmin(a[0], fmin(b[0], c[0]))), x1 = (int)ceil(fmax(a[0], fmax(b[0], c[0])));
    int y0 = (int)floor(fmin(a[1], fmin(b[1], c[1]))), y1 = (int)ceil(fmax(a[1], fmax(b[1], c[1])));
    if (x0 < 0) x0 = 0;
    if (y0 < 0) y0 = 0;
    if (x1 > r->w - 1) x1 = r->w - 1;
    if (y1 > r->h - 1) y1 = r->h - 1;
    double inv = 1 / area;
    for (int y = y0; y <= y1; y++) {
        double py = y + 0.5;
        for (int x = x0; x <= x1; x++) {
            double px = x + 0.5;
            double w0 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) * inv;
            double w1 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) * inv;
            double w2 = 1 - w0 - w1;
            if (w0 < 0 || w1 < 0 || w2 < 0) continue;
            float iz = (float)(w0 * a[2] + w1 * b[2] + w2 * c[2]);
            size_t k = (size_t)y * (size_t)r->w + (size_t)x;
            if (iz <= r->inv_z[k]) continue;
            r->inv_z[k] = iz;
            for (int j = 0; j < 3; j++) r->color[3 * k + j] = (float)(w0 * ia[j] + w1 * ib[j] + w2 * ic[j]);
        }
    }
}

static void blend(raster *r, int x, int y, const float col[3], float alpha)
{
    if (x < 0 || y < 0 || x >= r->w || y >= r->h) return;
    size_t k = (size_t)y * (size_t)r->w + (size_t)x;
    for (int j = 0; j < 3; j++) r->color[3 * k + j] += alpha * (col[j] - r->color[3 * k + j]);
}

/* A line of about 1.5 output pixels, depth-tested against the surfaces:
 * hidden stretches are faint. */
static void draw_line(raster *r, const double a[3], const double b[3], const float col[3])
{
    double dx = b[0] - a[0], dy = b[1] - a[1];
    int steps = (int)ceil(fmax(fabs(dx), fabs(dy))) + 1;
    if (steps > 100000) steps = 100000;
    for (int i = 0; i <= steps; i++) {
        double t = (double)i / steps;
        double x = a[0] + t * dx, y = a[1] + t * dy, iz = a[2] + t * (b[2] - a[2]);
        int xi = (int)floor(x), yi = (int)floor(y);
        for (int oy = -1; oy <= 1; oy++)
            for (int ox = -1; ox <= 1; ox++) {
                int X = xi + ox, Y = yi + oy;
                if (X < 0 || Y < 0 || X >= r->w || Y >= r->h) continue;
                float z = r->inv_z[(size_t)Y * (size_t)r->w + (size_t)X];
                int hidden = z > 0 && iz < z * (1 - 2e-3);
                blend(r, X, Y, col, hidden ? 0.18f : 0.85f);
            }
    }
}

static void draw_dot(raster *r, const double a[3], const float col[3], int radius)
{
    int xi = (int)floor(a[0]), yi = (int)floor(a[1]);
    for (int oy = -radius; oy <= radius; oy++)
        for (int ox = -radius; ox <= radius; ox++) {
            if (ox * ox + oy * oy > radius * radius) continue;
            int X = xi + ox, Y = yi + oy;
            if (X < 0 || Y < 0 || X >= r->w || Y >= r->h) continue;
            float z = r->inv_z[(size_t)Y * (size_t)r->w + (size_t)X];
            int hidden = z > 0 && a[2] < z * (1 - 2e-3);
            blend(r, X, Y, col, hidden ? 0.3f : 1.0f);
        }
}

static void bbox_add(double lo[3], double hi[3], const double *v, int32_t n)
{
    for (int32_t i = 0; i < n; i++)
        for (int k = 0; k < 3; k++) {
            double x = v[3 * (size_t)i + k];
            if (x < lo[k]) lo[k] = x;
            if (x > hi[k]) hi[k] = x;
        }
}

static void normalize3(double v[3])
{
    double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (l > 0) {
        v[0] /= l;
        v[1] /= l;
        v[2] /= l;
    }
}

static void cross3(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

static void fit_projection(camera *c, const double *v, int32_t n, double *lo, double *hi)
{
    for (int32_t i = 0; i < n; i++) {
        double q[3];
        to_camera(c, v + 3 * (size_t)i, q);
        double x = q[0] / q[2], y = q[1] / q[2];
        if (x < lo[0]) lo[0] = x;
        if (x > hi[0]) hi[0] = x;
        if (y < lo[1]) lo[1] = y;
        if (y > hi[1]) hi[1] = y;
    }
}

/* A camera looking from (azimuth, elevation) at the bounding box of
 * everything drawn, its projected box fitted into the supersampled picture.
 * to_eye receives the unit direction towards the camera, dist its distance. */
static int setup_camera(const render_options *o, const render_mesh *meshes, int nm, const render_wire *wire,
                        camera *cam, double to_eye[3], double *dist, char *err, size_t n)
{
    double lo[3] = {DBL_MAX, DBL_MAX, DBL_MAX}, hi[3] = {-DBL_MAX, -DBL_MAX, -DBL_MAX};
    for (int m = 0; m < nm; m++) bbox_add(lo, hi, meshes[m].vertices, meshes[m].vertex_count);
    if (wire && o->fit_wire) bbox_add(lo, hi, wire->vertices, wire->vertex_count);
    if (!(lo[0] <= hi[0])) {
        snprintf(err, n, "nothing to draw");
        return 1;
    }
    double center[3], radius = 0;
    for (int k = 0; k < 3; k++) {
        center[k] = 0.5 * (lo[k] + hi[k]);
        radius += 0.25 * (hi[k] - lo[k]) * (hi[k] - lo[k]);
    }
    radius = sqrt(radius);
    if (!(radius > 0) || !isfinite(radius)) radius = 1;
    double az = o->azimuth * CLI_PI / 180, el = o->elevation * CLI_PI / 180;
    to_eye[0] = sin(az) * cos(el);
    to_eye[1] = sin(el);
    to_eye[2] = cos(az) * cos(el);
    *dist = 3.2 * radius; /* a moderate perspective */
    for (int k = 0; k < 3; k++) {
        cam->eye[k] = center[k] + *dist * to_eye[k];
        cam->fwd[k] = -to_eye[k];
    }
    double world_up[3] = {0, 1, 0};
    if (fabs(to_eye[1]) > 0.999) {
        world_up[1] = 0;
        world_up[2] = -1;
    }
    cross3(cam->fwd, world_up, cam->right);
    normalize3(cam->right);
    cross3(cam->right, cam->fwd, cam->up);
    /* fit the projected box of everything drawn */
    double plo[2] = {DBL_MAX, DBL_MAX}, phi[2] = {-DBL_MAX, -DBL_MAX};
    for (int m = 0; m < nm; m++) fit_projection(cam, meshes[m].vertices, meshes[m].vertex_count, plo, phi);
    if (wire && o->fit_wire) fit_projection(cam, wire->vertices, wire->vertex_count, plo, phi);
    int W = o->width * SS, H = o->height * SS;
    double spanx = fmax(phi[0] - plo[0], 1e-12), spany = fmax(phi[1] - plo[1], 1e-12);
    double margin = 0.92;
    cam->scale = margin * fmin(W / spanx, H / spany);
    cam->cx = W / 2.0 - cam->scale * 0.5 * (plo[0] + phi[0]);
    cam->cy = H / 2.0 + cam->scale * 0.5 * (plo[1] + phi[1]);
    return 0;
}

/* The supersampled raster with a soft vertical gradient as background. */
static int raster_create(raster *r, const render_options *o, char *err, size_t n)
{
    int W = o->width * SS, H = o->height * SS;
    r->w = W;
    r->h = H;
    r->color = malloc(sizeof(float) * 3 * (size_t)W * (size_t)H);
    r->inv_z = calloc((size_t)W * (size_t)H, sizeof(float));
    if (!r->color || !r->inv_z) {
        free(r->color);
        free(r->inv_z);
        snprintf(err, n, "out of memory allocating a %dx%d picture (%dx supersampled)", o->width, o->height, SS);
        return 1;
    }
    for (int y = 0; y < H; y++) {
        float t = (float)y / (float)H;
        float g0 = 0.97f - 0.17f * t, g1 = 0.98f - 0.15f * t, g2 = 1.0f - 0.10f * t;
        for (int x = 0; x < W; x++) {
            float *p = r->color + 3 * ((size_t)y * (size_t)W + (size_t)x);
            p[0] = g0;
            p[1] = g1;
            p[2] = g2;
        }
    }
    return 0;
}

static int valid_face(const int32_t *f, int32_t vertex_count)
{
    return f[0] >= 0 && f[1] >= 0 && f[2] >= 0 && f[0] < vertex_count && f[1] < vertex_count && f[2] < vertex_count;
}

/* Projects points into the raster (clamped in front of the camera). */
static void project_all(const camera *cam, const double *v, size_t nv, double dist, double *scr)
{
    for (size_t i = 0; i < nv; i++) {
        double cq[3];
        to_camera(cam, v + 3 * i, cq);
        if (cq[2] < 1e-9 * dist) cq[2] = 1e-9 * dist;
        project(cam, cq, scr + 3 * i);
    }
}

/* One shaded mesh: vertex normals from the faces, Lambert shading (two-sided) plus ambient light. */
static int draw_mesh(raster *r, const camera *cam, const render_mesh *M, const double light[3], double dist, char *err,
                     size_t n)
{
    const float ambient = 0.18f, diffuse = 0.82f;
    size_t nv = (size_t)M->vertex_count;
    double *nrm = calloc(nv ? nv * 3 : 1, sizeof(double));
    double *scr = malloc(sizeof(double) * 3 * (nv ? nv : 1));
    float *shade = malloc(sizeof(float) * 3 * (nv ? nv : 1));
    int rc = 0;
    if (!nrm || !scr || !shade) {
        snprintf(err, n, "out of memory allocating the normals of %zu vertices", nv);
        rc = 1;
    } else {
        for (int32_t t = 0; t < M->triangle_count; t++) {
            const int32_t *f = M->triangles + 3 * (size_t)t;
            if (!valid_face(f, M->vertex_count)) continue;
            const double *a = M->vertices + 3 * (size_t)f[0], *b = M->vertices + 3 * (size_t)f[1],
                         *c = M->vertices + 3 * (size_t)f[2];
            double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]},
                   fn[3];
            cross3(e1, e2, fn);
            for (int j = 0; j < 3; j++)
                for (int k = 0; k < 3; k++) nrm[3 * (size_t)f[j] + k] += fn[k];
        }
        for (size_t i = 0; i < nv; i++) {
            double *q = nrm + 3 * i;
            normalize3(q);
            double l = fabs(q[0] * light[0] + q[1] * light[1] + q[2] * light[2]); /* two-sided */
            float I = ambient + diffuse * (float)l;
            for (int k = 0; k < 3; k++) shade[3 * i + k] = fminf(1.0f, M->color[k] * I);
        }
        project_all(cam, M->vertices, nv, dist, scr);
        for (int32_t t = 0; t < M->triangle_count; t++) {
            const int32_t *f = M->triangles + 3 * (size_t)t;
            if (!valid_face(f, M->vertex_count)) continue;
            draw_triangle(r, scr + 3 * (size_t)f[0], scr + 3 * (size_t)f[1], scr + 3 * (size_t)f[2],
                          shade + 3 * (size_t)f[0], shade + 3 * (size_t)f[1], shade + 3 * (size_t)f[2]);
        }
    }
    free(nrm);
    free(scr);
    free(shade);
    return rc;
}

/* The wireframe: every edge once, handles (marked vertices) as red dots. */
static int draw_wire(raster *r, const camera *cam, const render_wire *wire, double dist, char *err, size_t n)
{
    size_t nv = (size_t)wire->vertex_count;
    double *scr = malloc(sizeof(double) * 3 * (nv ? nv : 1));
    if (!scr) {
        snprintf(err, n, "out of memory allocating the wireframe's %zu vertices", nv);
        return 1;
    }
    project_all(cam, wire->vertices, nv, dist, scr);
    const float edge[3] = {0.10f, 0.28f, 0.75f}, handle[3] = {0.85f, 0.12f, 0.10f}, free_v[3] = {0.10f, 0.28f, 0.75f};
    for (int32_t t = 0; t < wire->triangle_count; t++) {
        const int32_t *f = wire->triangles + 3 * (size_t)t;
        for (int j = 0; j < 3; j++) {
            int32_t a = f[j], b = f[(j + 1) % 3];
            if (a < 0 || b < 0 || a >= wire->vertex_count || b >= wire->vertex_count) continue;
            /* each edge once: from its smaller end, or both ways for a boundary edge (drawn twice: harmless) */
            if (a > b) continue;
            draw_line(r, scr + 3 * (size_t)a, scr + 3 * (size_t)b, edge);
        }
    }
    for (size_t i = 0; i < nv; i++)
        draw_dot(r, scr + 3 * i, wire->mark && wire->mark[i] ? handle : free_v,
                 wire->mark && wire->mark[i] ? 3 * SS / 2 + 1 : SS);
    free(scr);
    return 0;
}

/* Averages the SS x SS samples of every pixel into 8-bit RGB. */
static void downsample(const raster *r, const render_options *o, unsigned char *rgb)
{
    for (int y = 0; y < o->height; y++)
        for (int x = 0; x < o->width; x++)
            for (int k = 0; k < 3; k++) {
                float s = 0;
                for (int dy = 0; dy < SS; dy++)
                    for (int dx = 0; dx < SS; dx++)
                        s += r->color[3 * ((size_t)(y * SS + dy) * (size_t)r->w + (size_t)(x * SS + dx)) + k];
                s /= SS * SS;
                int v = (int)lrintf(s * 255);
                rgb[3 * ((size_t)y * (size_t)o->width + (size_t)x) + k] = (unsigned char)(v < 0     ? 0
                                                                                          : v > 255 ? 255
                                                                                                    : v);
            }
}

int render_draw(const render_options *o, const render_mesh *meshes, int nm, const render_wire *wire, unsigned char *rgb,
                char *err, size_t n)
{
    if (o->width < 8 || o->height < 8 || o->width > 8192 || o->height > 8192) {
        snprintf(err, n, "picture size %dx%d is out of range (8 to 8192)", o->width, o->height);
        return 1;
    }
    camera cam;
    double to_eye[3], dist;
    if (setup_camera(o, meshes, nm, wire, &cam, to_eye, &dist, err, n)) return 1;
    raster r;
    if (raster_create(&r, o, err, n)) return 1;
    /* headlight from the upper left of the camera */
    double light[3];
    for (int k = 0; k < 3; k++) light[k] = to_eye[k] * 0.8 + cam.up[k] * 0.45 - cam.right[k] * 0.35;
    normalize3(light);
    int rc = 0;
    for (int m = 0; m < nm && !rc; m++) rc = draw_mesh(&r, &cam, &meshes[m], light, dist, err, n);
    if (!rc && wire) rc = draw_wire(&r, &cam, wire, dist, err, n);
    if (!rc) downsample(&r, o, rgb);
    free(r.color);
    free(r.inv_z);
    return rc;
}

/* ------------------------------------------------------------------ */

typedef struct png_failure {
    jmp_buf jump;
    char msg[256];
} png_failure;

static void png_error_fn(png_structp png, png_const_charp msg)
{
    png_failure *f = png_get_error_ptr(png);
    snprintf(f->msg, sizeof f->msg, "%s", msg);
    longjmp(f->jump, 1);
}

static void png_warning_fn(png_structp png, png_const_charp msg)
{
    (void)png;
    (void)msg;
}

/* The PNG encoder writes into a FILE; separate so that no automatic
 * variable is modified between setjmp and longjmp. */
static int encode_png(FILE *f, const unsigned char *rgb, int w, int h, png_failure *fail)
{
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, fail, png_error_fn, png_warning_fn);
    if (!png) {
        snprintf(fail->msg, sizeof fail->msg, "out of memory");
        return 1;
    }
    png_infop info = png_create_info_struct(png);
    if (!info) {
        png_destroy_write_struct(&png, NULL);
        snprintf(fail->msg, sizeof fail->msg, "out of memory");
        return 1;
    }
    if (setjmp(fail->jump)) {
        png_destroy_write_struct(&png, &info);
        return 1;
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_compression_level(png, 9);
    png_write_info(png, info);
    for (int y = 0; y < h; y++) png_write_row(png, (png_const_bytep)(rgb + 3 * (size_t)y * (size_t)w));
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    return 0;
}

static int write_png(const char *path, const unsigned char *rgb, int w, int h, char *err, size_t n)
{
    char *tmp = NULL, *target = NULL;
    int direct = 0;
    if (cd_output_path_resolve(path, &target, &direct, err, n)) return 1;
    /* a device or FIFO is written in place, never replaced by a file */
    int fd = direct ? open(target, O_WRONLY | O_TRUNC) : cd_temp_create(target, &tmp);
    if (fd < 0) {
        snprintf(err, n, "cannot write %s: %s", path, strerror(errno));
        free(target);
        return 1;
    }
    FILE *f = fdopen(fd, "wb");
    if (!f) {
        snprintf(err, n, "cannot write %s: %s", path, strerror(errno));
        close(fd);
        if (tmp) unlink(tmp);
        free(tmp);
        free(target);
        return 1;
    }
    png_failure fail;
    fail.msg[0] = 0;
    errno = 0;
    int bad = encode_png(f, rgb, w, h, &fail);
    int e = 0;
    /* libpng says "Write Error"; the reason (EFBIG, ENOSPC) is in errno */
    if (bad && errno && ferror(f)) {
        e = errno;
        fail.msg[0] = 0;
    }
    if (!bad && (fflush(f) != 0 || ferror(f))) {
        bad = 1;
        e = errno;
    }
    if (!bad && !direct && fsync(fileno(f)) != 0 && errno != EINVAL) {
        bad = 1;
        e = errno;
    }
    if (fclose(f) != 0 && !bad) {
        bad = 1;
        e = errno;
    }
    if (!bad && !direct && rename(tmp, target) != 0) {
        bad = 1;
        e = errno;
    }
    if (bad) {
        snprintf(err, n, "cannot write %s: %s", path, fail.msg[0] ? fail.msg : strerror(e ? e : EIO));
        if (tmp) unlink(tmp);
    }
    free(tmp);
    free(target);
    return bad;
}

int render_write_png(const char *path, const unsigned char *rgb, int w, int h, char *err, size_t n)
{
    cli_hold_signals(); /* the picture is written whole or not at all */
    const int bad = write_png(path, rgb, w, h, err, n);
    cli_release_signals();
    return bad;
}
