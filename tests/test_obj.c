/* OBJ reading and writing: cd_mesh_load_obj, cd_mesh_save_obj, cd_write_obj. */
#include "test.h"
#include "cagedeform.h"

#include <dirent.h>
#include <locale.h>
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

/* ------------------------------------------------------------------ */
/* Helpers                                                              */

static cd_context *new_ctx(void)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = CD_BACKEND_REFERENCE;
    cd_context *ctx = NULL;
    if (cd_context_create(&o, &ctx, NULL, 0) != CD_OK) {
        fprintf(stderr, "cannot create a context\n");
        exit(2);
    }
    return ctx;
}

static void tmp_path(char *out, size_t size, const char *name) { snprintf(out, size, "%s/%s", test_tmpdir(), name); }

static void write_bytes(const char *path, const char *data, size_t len)
{
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(data, 1, len, f) != len || fclose(f) != 0) {
        fprintf(stderr, "cannot write %s\n", path);
        exit(2);
    }
}

/* Writes text into the temporary directory; path receives its name. */
static void put_file(char *path, size_t size, const char *name, const char *text)
{
    tmp_path(path, size, name);
    write_bytes(path, text, strlen(text));
}

/* Whole file as a NUL-terminated string (NULL if it cannot be read). */
static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    size_t cap = 1 << 16, len = 0;
    char *b = malloc(cap);
    size_t r;
    while (b && (r = fread(b + len, 1, cap - len - 1, f)) > 0) {
        len += r;
        if (len + 1 == cap) {
            char *nb = realloc(b, cap *= 2);
            if (!nb) {
                free(b);
                b = NULL;
            }
            b = nb;
        }
    }
    fclose(f);
    if (b) b[len] = 0;
    return b;
}

static int file_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

/* Number of entries of dir whose name starts with prefix. */
static int count_prefixed(const char *dir, const char *prefix)
{
    DIR *d = opendir(dir);
    if (!d) return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        if (strncmp(e->d_name, prefix, strlen(prefix)) == 0) n++;
    closedir(d);
    return n;
}

static int same_doubles(const double *a, const double *b, size_t n) { return memcmp(a, b, n * sizeof(double)) == 0; }

/* Loads text; returns the mesh (or NULL with a printed message). */
static cd_mesh *load_text(cd_context *ctx, const char *name, const char *text)
{
    char path[512];
    put_file(path, sizeof path, name, text);
    cd_mesh *m = NULL;
    cd_status st = cd_mesh_load_obj(ctx, path, &m);
    if (st != CD_OK) fprintf(stderr, "    load %s: %s\n", name, cd_last_error(ctx));
    CHECK(st == CD_OK);
    return m;
}

static int tris_equal(const cd_mesh *m, const int32_t *expect, int32_t count)
{
    return cd_mesh_triangle_count(m) == count &&
           memcmp(cd_mesh_triangles(m), expect, (size_t)count * 3 * sizeof(int32_t)) == 0;
}

/* xorshift64* */
static uint64_t rng_state = 0x9e3779b97f4a7c15ULL;
static uint64_t rnd(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ULL;
}

/* ------------------------------------------------------------------ */
/* Round trips                                                          */

static double awkward_value(int i)
{
    static const double fixed[] = {0.0,
                                   0.1,
                                   1.0 / 3.0,
                                   0.30000000000000004,
                                   1e-300,
                                   4.9e-324,
                                   2.2250738585072014e-308,
                                   1.7976931348623157e308,
                                   1e22,
                                   1e23,
                                   123456789.125,
                                   0.000123,
                                   1e15,
                                   999999999999999.9,
                                   3.0e-5,
                                   0.6470680000000001};
    int nfixed = (int)(sizeof fixed / sizeof fixed[0]);
    if (i < nfixed) return (i % 2 ? -1 : 1) * fixed[i];
    if (i == nfixed) return -0.0;
    uint64_t r = rnd();
    switch (i % 4) {
    case 0: { /* any finite double */
        double d;
        do {
            uint64_t bits = rnd();
            memcpy(&d, &bits, sizeof d);
        } while (!isfinite(d));
        return d;
    }
    case 1: return (double)(int64_t)(r % 2000001 - 1000000) / 1000.0;             /* short decimals */
    case 2: return (double)(float)((double)(r >> 11) / 9007199254740992.0 - 0.5); /* floats */
    default: return ((double)(r >> 11) / 9007199254740992.0 - 0.5) * 200.0;       /* full doubles */
    }
}

static void test_roundtrip_generated(void)
{
    cd_context *ctx = new_ctx();
    enum { NV = 2000, NT = 3000 };
    double *v = malloc(sizeof(double) * 3 * NV), *v2 = malloc(sizeof(double) * 3 * NV);
    int32_t *t = malloc(sizeof(int32_t) * 3 * NT);
    for (int i = 0; i < 3 * NV; i++) v[i] = awkward_value(i);
    for (int i = 0; i < 3 * NV; i++) v2[i] = awkward_value(i + 17);
    for (int i = 0; i < 3 * NT; i++) t[i] = (int32_t)(rnd() % NV);
    t[0] = t[1] = t[2] = 5; /* a degenerate triangle is allowed in a model */

    char path[512], path2[512], path3[512];
    tmp_path(path, sizeof path, "gen.obj");
    tmp_path(path2, sizeof path2, "gen2.obj");
    tmp_path(path3, sizeof path3, "gen3.obj");
    CHECK(cd_write_obj(ctx, path, v, NV, t, NT) == CD_OK);
    cd_mesh *m = NULL;
    CHECK(cd_mesh_load_obj(ctx, path, &m) == CD_OK);
    if (m) {
        CHECK(cd_mesh_vertex_count(m) == NV);
        CHECK(same_doubles(cd_mesh_vertices(m), v, 3 * NV));
        CHECK(tris_equal(m, t, NT));
        CHECK(signbit(cd_mesh_vertices(m)[16]) && cd_mesh_vertices(m)[16] == 0); /* -0.0 */

        /* own positions, then new ones */
        CHECK(cd_mesh_save_obj(ctx, m, NULL, 0, path2) == CD_OK);
        CHECK(cd_mesh_save_obj(ctx, m, v2, MESH_LEN(m), path3) == CD_OK);
        cd_mesh *a = NULL, *b = NULL;
        CHECK(cd_mesh_load_obj(ctx, path2, &a) == CD_OK);
        CHECK(cd_mesh_load_obj(ctx, path3, &b) == CD_OK);
        if (a) {
            CHECK(same_doubles(cd_mesh_vertices(a), v, 3 * NV));
            CHECK(tris_equal(a, t, NT));
        }
        if (b) {
            CHECK(same_doubles(cd_mesh_vertices(b), v2, 3 * NV));
            CHECK(tris_equal(b, t, NT));
        }
        cd_mesh_destroy(a);
        cd_mesh_destroy(b);
    }
    cd_mesh_destroy(m);
    free(v);
    free(v2);
    free(t);
    cd_context_destroy(ctx);
}

/* Coordinates are read exactly as strtod reads them. */
static void test_numbers_exact(void)
{
    static const char *const nums[] = {
        "0.1",
        "0.30000000000000004",
        "1.7976931348623157e308",
        "4.9e-324",
        "2.2250738585072014e-308",
        "123456789012345678901234567890",
        "0.000000000000000000000000000001",
        "-0",
        "+1e22",
        "1e23",
        "9007199254740993",
        "0.6470680000000000000000001",
        "0.647068",
        "-0.0503644",
        ".5",
        "5.",
        "1E-3",
        "3.14159265358979323846264338327950288",
        "1e-400",
        "0."
        "00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000"
        "00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000"
        "00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000004"
        "9406564584124654"};
    int n = (int)(sizeof nums / sizeof nums[0]);
    char text[8192];
    size_t len = 0;
    for (int i = 0; i < n; i++) len += (size_t)snprintf(text + len, sizeof text - len, "v %s 1 %s\n", nums[i], nums[i]);
    snprintf(text + len, sizeof text - len, "f 1 2 3\n");
    cd_context *ctx = new_ctx();
    cd_mesh *m = load_text(ctx, "numbers.obj", text);
    if (m) {
        CHECK(cd_mesh_vertex_count(m) == n);
        int bad = 0;
        for (int i = 0; i < n; i++) {
            double want = strtod(nums[i], NULL);
            if (memcmp(&cd_mesh_vertices(m)[3 * i], &want, sizeof want) != 0 ||
                memcmp(&cd_mesh_vertices(m)[3 * i + 2], &want, sizeof want) != 0) {
                fprintf(stderr, "    %s read as %.17g, strtod %.17g\n", nums[i], cd_mesh_vertices(m)[3 * i], want);
                bad++;
            }
        }
        CHECK(bad == 0);
        /* and written back unchanged */
        char out[512];
        tmp_path(out, sizeof out, "numbers_out.obj");
        CHECK(cd_mesh_save_obj(ctx, m, NULL, 0, out) == CD_OK);
        cd_mesh *m2 = NULL;
        CHECK(cd_mesh_load_obj(ctx, out, &m2) == CD_OK);
        if (m2) CHECK(same_doubles(cd_mesh_vertices(m2), cd_mesh_vertices(m), 3 * (size_t)n));
        char *txt = slurp(out);
        CHECK(txt && strstr(txt, "\nv 0.1 1 0.1\n") && strstr(txt, "\nv -0.0503644 1 -0.0503644\n") &&
              strstr(txt, "\nv -0 1 -0\n"));
        free(txt);
        cd_mesh_destroy(m2);
    }
    cd_mesh_destroy(m);
    cd_context_destroy(ctx);
}

/* ------------------------------------------------------------------ */
/* Polygons and index forms                                             */

static void test_polygons_fan(void)
{
    char text[16384];
    size_t len = 0;
    /* 0..5 a hexagon's ring, 6.. a 300-gon (over tinyobjloader's 255) */
    for (int i = 0; i < 6; i++) len += (size_t)snprintf(text + len, sizeof text - len, "v %d %d 0\n", i, i * i);
    for (int i = 0; i < 300; i++)
        len += (size_t)snprintf(text + len, sizeof text - len, "v %g %g 1\n", cos(i * 0.0209), sin(i * 0.0209));
    len += (size_t)snprintf(text + len, sizeof text - len, "f 1 2 3 4\nf 2 3 4 5 6\nf 6 5 4\nf 1 2 3 4 5 6\nf");
    for (int i = 0; i < 300; i++) len += (size_t)snprintf(text + len, sizeof text - len, " %d", 7 + i);
    len += (size_t)snprintf(text + len, sizeof text - len, "\nf 1 3 5\n");

    cd_context *ctx = new_ctx();
    cd_mesh *m = load_text(ctx, "polys.obj", text);
    if (m) {
        int32_t expect[3 * (2 + 3 + 1 + 4 + 298 + 1)];
        int k = 0;
        int32_t quad[] = {0, 1, 2, 0, 2, 3};
        int32_t pent[] = {1, 2, 3, 1, 3, 4, 1, 4, 5};
        int32_t tri[] = {5, 4, 3};
        int32_t hex[] = {0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5};
        memcpy(expect + k, quad, sizeof quad);
        k += 6;
        memcpy(expect + k, pent, sizeof pent);
        k += 9;
        memcpy(expect + k, tri, sizeof tri);
        k += 3;
        memcpy(expect + k, hex, sizeof hex);
        k += 12;
        for (int j = 1; j + 1 < 300; j++) {
            expect[k++] = 6;
            expect[k++] = 6 + j;
            expect[k++] = 7 + j;
        }
        expect[k++] = 0;
        expect[k++] = 2;
        expect[k++] = 4;
        CHECK(k == (int)(sizeof expect / sizeof expect[0]));
        CHECK(cd_mesh_vertex_count(m) == 306);
        CHECK(tris_equal(m, expect, k / 3));

        /* the saved file keeps the polygons */
        char out[512];
        tmp_path(out, sizeof out, "polys_out.obj");
        CHECK(cd_mesh_save_obj(ctx, m, NULL, 0, out) == CD_OK);
        char *txt = slurp(out);
        CHECK(txt && strstr(txt, "\nf 1 2 3 4\nf 2 3 4 5 6\nf 6 5 4\nf 1 2 3 4 5 6\nf 7 8 9 "));
        CHECK(txt && strstr(txt, " 305 306\nf 1 3 5\n"));
        free(txt);
        cd_mesh *m2 = NULL;
        CHECK(cd_mesh_load_obj(ctx, out, &m2) == CD_OK);
        if (m2) CHECK(tris_equal(m2, expect, k / 3));
        cd_mesh_destroy(m2);
    }
    cd_mesh_destroy(m);
    cd_context_destroy(ctx);
}

static void test_negative_indices(void)
{
    const char *text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                       "f -4 -3 -2 -1\n"
                       "v 2 0 0\nv 2 1 0\nv 3 1 0\n"
                       "f -3 -2 -1\n"
                       "f 1 -1 -7\n"
                       "f -1/-1 -2/-1 -3/-2\n"
                       "vt 0 0\nvt 1 1\n";
    /* the last face refers to texcoords defined later: relative ones cannot */
    cd_context *ctx = new_ctx();
    char path[512];
    put_file(path, sizeof path, "neg_bad.obj", text);
    cd_mesh *m = NULL;
    CHECK(cd_mesh_load_obj(ctx, path, &m) == CD_ERR_INPUT);
    CHECK(strstr(cd_last_error(ctx), "line 11") != NULL);

    const char *good = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                       "f -4 -3 -2 -1\n"
                       "v 2 0 0\nv 2 1 0\nv 3 1 0\n"
                       "f -3 -2 -1\n"
                       "f 1 -1 -7\n"
                       "vt 0 0\nvt 1 1\n"
                       "f -1/-1 -2/-1 -3/-2\n";
    m = load_text(ctx, "neg.obj", good);
    if (m) {
        int32_t expect[] = {0, 1, 2, 0, 2, 3, 4, 5, 6, 0, 6, 0, 6, 5, 4};
        CHECK(tris_equal(m, expect, 5));
        char out[512];
        tmp_path(out, sizeof out, "neg_out.obj");
        CHECK(cd_mesh_save_obj(ctx, m, NULL, 0, out) == CD_OK);
        char *txt = slurp(out);
        CHECK(txt && strstr(txt, "\nf 1 2 3 4\nf 5 6 7\nf 1 7 1\nf 7/2 6/2 5/1\n"));
        free(txt);
    }
    cd_mesh_destroy(m);
    cd_context_destroy(ctx);
}

static void test_index_forms(void)
{
    const char *text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                       "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                       "vn 0 0 1\nvn 0 0 -1\n"
                       "f 1/1/1 2/2/1 3/3/1\n"
                       "f 1//2 3//2 4//2\n"
                       "f 4/4 1/1 3/3\n"
                       "f 2 3 4\n";
    cd_context *ctx = new_ctx();
    cd_mesh *m = load_text(ctx, "forms.obj", text);
    if (m) {
        int32_t expect[] = {0, 1, 2, 0, 2, 3, 3, 0, 2, 1, 2, 3};
        CHECK(tris_equal(m, expect, 4));
        char out[512];
        tmp_path(out, sizeof out, "forms_out.obj");
        CHECK(cd_mesh_save_obj(ctx, m, NULL, 0, out) == CD_OK);
        char *txt = slurp(out);
        /* normals are one per vertex now; texcoords kept */
        CHECK(txt && strstr(txt, "\nf 1/1/1 2/2/2 3/3/3\nf 1//1 3//3 4//4\nf 4/4 1/1 3/3\nf 2 3 4\n"));
        CHECK(txt && strstr(txt, "\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"));
        int vn = 0;
        for (const char *p = txt; p && (p = strstr(p, "\nvn ")); p++) vn++;
        CHECK(vn == 4);
        free(txt);
    }
    cd_mesh_destroy(m);
    cd_context_destroy(ctx);
}

/* ------------------------------------------------------------------ */
/* Texture coordinates, groups, materials                               */

static void test_metadata_survives(void)
{
    const char *text = "# a test\n"
                       "mtllib missing_materials.mtl other.mtl\n"
                       "o thing\n"
                       "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\n"
                       "vt 0.25 0.75\nvt 0.5 0.125\nvt 1 1\n"
                       "g head left\n"
                       "usemtl skin\n"
                       "s 1\n"
                       "f 1/1 2/2 3/3\n"
                       "f 1/1 3/3 4/2\n"
                       "usemtl eyes\n"
                       "s off\n"
                       "f 2/2 5/3 3/1\n"
                       "g body\n"
                       "f 4 3 5\n";
    cd_context *ctx = new_ctx();
    cd_mesh *m = load_text(ctx, "meta.obj", text);
    if (m) {
        char out[512], out2[512];
        tmp_path(out, sizeof out, "meta_out.obj");
        tmp_path(out2, sizeof out2, "meta_out2.obj");
        CHECK(cd_mesh_save_obj(ctx, m, NULL, 0, out) == CD_OK);
        char *txt = slurp(out);
        CHECK(txt != NULL);
        if (txt) {
            CHECK(strstr(txt, "\nmtllib missing_materials.mtl other.mtl\n") != NULL);
            CHECK(strstr(txt, "\nvt 0.25 0.75\nvt 0.5 0.125\nvt 1 1\n") != NULL);
            const char *seq[] = {"\no thing\n",
                                 "\ng head left\n",
                                 "\nusemtl skin\n",
                                 "\ns 1\n",
                                 "\nf 1/1 2/2 3/3\nf 1/1 3/3 4/2\n",
                                 "\nusemtl eyes\n",
                                 "\ns off\n",
                                 "\nf 2/2 5/3 3/1\n",
                                 "\ng body\n",
                                 "\nf 4 3 5\n"};
            const char *p = txt;
            for (size_t i = 0; i < sizeof seq / sizeof seq[0]; i++) {
                const char *q = p ? strstr(p, seq[i]) : NULL;
                if (!q) fprintf(stderr, "    missing or out of order: %s", seq[i] + 1);
                CHECK(q != NULL);
                p = q;
            }
            CHECK(strstr(txt, "vn ") == NULL); /* the input had no normals */
        }
        /* saving what was saved gives the same text */
        cd_mesh *m2 = NULL;
        CHECK(cd_mesh_load_obj(ctx, out, &m2) == CD_OK);
        if (m2) {
            CHECK(same_doubles(cd_mesh_vertices(m2), cd_mesh_vertices(m), 15));
            CHECK(tris_equal(m2, cd_mesh_triangles(m), cd_mesh_triangle_count(m)));
            CHECK(cd_mesh_save_obj(ctx, m2, NULL, 0, out2) == CD_OK);
            char *txt2 = slurp(out2);
            CHECK(txt && txt2 && strcmp(txt, txt2) == 0);
            free(txt2);
        }
        cd_mesh_destroy(m2);
        free(txt);
    }
    cd_mesh_destroy(m);
    cd_context_destroy(ctx);
}

/* Parses the "vn" lines of a file. */
static int read_normals(const char *txt, double *n, int max)
{
    int k = 0;
    for (const char *p = txt; p && (p = strstr(p, "\nvn ")) && k < max; p++) {
        if (sscanf(p + 4, "%lf %lf %lf", &n[3 * k], &n[3 * k + 1], &n[3 * k + 2]) == 3) k++;
    }
    return k;
}

static void test_normals_recomputed(void)
{
    /* a flat 3x3-vertex grid of quads in z = 0, wound counter-clockwise
     * seen from +z; the input normals are deliberately wrong */
    char text[4096];
    size_t len = 0;
    for (int y = 0; y < 3; y++)
        for (int x = 0; x < 3; x++) len += (size_t)snprintf(text + len, sizeof text - len, "v %d %d 0\n", x, y);
    len += (size_t)snprintf(text + len, sizeof text - len, "vn 1 0 0\n");
    for (int y = 0; y < 2; y++)
        for (int x = 0; x < 2; x++) {
            int a = y * 3 + x + 1;
            len += (size_t)snprintf(text + len, sizeof text - len, "f %d//1 %d//1 %d//1 %d//1\n", a, a + 1, a + 4,
                                    a + 3);
        }
    cd_context *ctx = new_ctx();
    cd_mesh *m = load_text(ctx, "flat.obj", text);
    if (m) {
        const double th = 0.5;
        double c = cos(th), s = sin(th);
        double moved[27], n[3 * 16];
        const double *v = cd_mesh_vertices(m);
        for (int i = 0; i < 9; i++) { /* rotate about x, then shift */
            moved[3 * i] = v[3 * i] + 5;
            moved[3 * i + 1] = c * v[3 * i + 1] - s * v[3 * i + 2] - 2;
            moved[3 * i + 2] = s * v[3 * i + 1] + c * v[3 * i + 2] + 1;
        }
        char out[512];
        tmp_path(out, sizeof out, "flat_out.obj");
        CHECK(cd_mesh_save_obj(ctx, m, NULL, 0, out) == CD_OK);
        char *txt = slurp(out);
        int k = txt ? read_normals(txt, n, 16) : 0;
        CHECK(k == 9);
        for (int i = 0; i < k; i++) {
            CHECK_NEAR(n[3 * i], 0, 1e-7);
            CHECK_NEAR(n[3 * i + 1], 0, 1e-7);
            CHECK_NEAR(n[3 * i + 2], 1, 1e-7);
        }
        free(txt);

        CHECK(cd_mesh_save_obj(ctx, m, moved, MESH_LEN(m), out) == CD_OK);
        txt = slurp(out);
        k = txt ? read_normals(txt, n, 16) : 0;
        CHECK(k == 9);
        for (int i = 0; i < k; i++) { /* R (0,0,1) = (0, -sin, cos) */
            CHECK_NEAR(n[3 * i], 0, 1e-7);
            CHECK_NEAR(n[3 * i + 1], -s, 1e-7);
            CHECK_NEAR(n[3 * i + 2], c, 1e-7);
        }
        CHECK(txt && strstr(txt, "\nf 1//1 2//2 5//5 4//4\n") != NULL);
        free(txt);
        cd_mesh *m2 = NULL;
        CHECK(cd_mesh_load_obj(ctx, out, &m2) == CD_OK);
        if (m2) CHECK(same_doubles(cd_mesh_vertices(m2), moved, 27));
        cd_mesh_destroy(m2);
    }
    cd_mesh_destroy(m);
    cd_context_destroy(ctx);
}

/* ------------------------------------------------------------------ */
/* Refused input                                                        */

typedef struct bad_case {
    const char *name;
    const char *text;
    size_t len;        /* 0: strlen(text) */
    int line;          /* line the message must name (0: only the file) */
    const char *words; /* must also appear in the message */
} bad_case;

#define TRI "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
#define BINARY(name, lit, line, words)          \
    {                                           \
        name, lit, sizeof(lit) - 1, line, words \
    }

static const bad_case bad_cases[] = {
    {"empty.obj", "", 0, 1, "no vertices"},
    {"comments.obj", "# nothing\n\n# here\n", 0, 3, "no vertices"},
    {"nofaces.obj", TRI, 0, 3, "no faces"},
    {"index0.obj", TRI "f 0 1 2\n", 0, 4, "index 0"},
    {"index0vt.obj", TRI "vt 0 0\nf 1/0 2/1 3/1\n", 0, 5, "index 0"},
    {"range.obj", TRI "f 1 2 4\n", 0, 4, "out of range"},
    {"range_big.obj", TRI "f 1 2 99999999999999999999\n", 0, 4, "out of range"},
    {"range_later.obj", TRI "f 1 2 3\nf 1 2 3\nf 3 2 7\nf 1 2 3\n", 0, 6, "out of range"},
    {"range_rel.obj", TRI "f -1 -2 -4\n", 0, 4, "out of range"},
    {"range_vt.obj", TRI "vt 0 0\nf 1/1 2/2 3/1\n", 0, 5, "texture coordinate index 2"},
    {"range_vt_none.obj", TRI "f 1/1 2/1 3/1\n", 0, 4, "out of range"},
    {"range_vn.obj", TRI "vn 0 0 1\nf 1//1 2//1 3//3\n", 0, 5, "normal index 3"},
    {"range_line.obj", TRI "f 1 2 3\nl 1 9\n", 0, 5, "out of range"},
    {"token_alpha.obj", TRI "f 1 2 3a\n", 0, 4, "malformed"},
    {"token_word.obj", TRI "f 1 x 3\n", 0, 4, "malformed"},
    {"token_slash.obj", TRI "f 1 2 3/\n", 0, 4, "malformed"},
    {"token_2slash.obj", TRI "f 1 2// 3\n", 0, 4, "malformed"},
    {"token_4.obj", TRI "vt 0 0\nvn 0 0 1\nf 1/1/1/1 2 3\n", 0, 6, "malformed"},
    {"token_lead.obj", TRI "f /1 2 3\n", 0, 4, "malformed"},
    {"token_float.obj", TRI "f 1 2 3.0\n", 0, 4, "malformed"},
    {"token_sign.obj", TRI "f 1 2 --3\n", 0, 4, "malformed"},
    {"token_glued.obj", TRI "f 1 2 3#x\n", 0, 4, "malformed"},
    {"face2.obj", TRI "f 1 2\n", 0, 4, "2 vertices"},
    {"face0.obj", TRI "f 1 2 3\nf\n", 0, 5, "0 vertices"},
    {"v2.obj", "v 0 0 0\nv 1 2\nv 0 1 0\nf 1 2 3\n", 0, 2, "2 coordinates"},
    {"v0.obj", "v\nf 1 1 1\n", 0, 1, "0 coordinates"},
    {"v_alpha.obj", "v 0 0 0\nv 1 abc 0\nv 0 1 0\nf 1 2 3\n", 0, 2, "not a number"},
    {"v_comma.obj", "v 0 0 0\nv 1,5 0 0\nv 0 1 0\nf 1 2 3\n", 0, 2, "not a number"},
    {"v_hex.obj", "v 0 0 0\nv 0x10 0 0\nv 0 1 0\nf 1 2 3\n", 0, 2, "not a number"},
    {"v_exp.obj", "v 0 0 0\nv 1e 0 0\nv 0 1 0\nf 1 2 3\n", 0, 2, "not a number"},
    {"v_nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", 0, 2, "finite"},
    {"v_inf.obj", "v 0 0 0\nv 0 -inf 0\nv 0 1 0\nf 1 2 3\n", 0, 2, "finite"},
    {"v_infinity.obj", "v 0 0 0\nv 0 0 Infinity\nv 0 1 0\nf 1 2 3\n", 0, 2, "finite"},
    {"v_overflow.obj", "v 0 0 0\nv 0 0 1e999\nv 0 1 0\nf 1 2 3\n", 0, 2, "finite"},
    {"v_many.obj", "v 0 0 0\nv 1 2 3 4 5 6 7 8\nv 0 1 0\nf 1 2 3\n", 0, 2, "more than"},
    {"vt_alpha.obj", TRI "vt 0 u\nf 1 2 3\n", 0, 4, "not a number"},
    {"vn_short.obj", TRI "vn 0 1\nf 1 2 3\n", 0, 4, "2 values"},
    {"vn_nan.obj", TRI "vn 0 NaN 1\nf 1 2 3\n", 0, 4, "finite"},
    BINARY("nul.obj", "v 0 0 0\nv 1 0\0 0\nv 0 1 0\nf 1 2 3\n", 2, "binary"),
    {"ctrl.obj", "v 0 0 0\nv 0 1 0\nv 1 0 0\n\x01\x02\x03\nf 1 2 3\n", 0, 4, "binary"},
    BINARY("png.obj", "\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 2, "binary"),
    {"crlf_bad.obj", "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 0\r\n", 0, 4, "index 0"},
    {"cr_bad.obj", "v 0 0 0\rv 1 0 0\rv 0 1 0\rf 1 2 9\r", 0, 4, "out of range"},
};

static void test_refused_inputs(void)
{
    cd_context *ctx = new_ctx();
    for (size_t i = 0; i < sizeof bad_cases / sizeof bad_cases[0]; i++) {
        const bad_case *b = &bad_cases[i];
        char path[512], line[64];
        tmp_path(path, sizeof path, b->name);
        write_bytes(path, b->text, b->len ? b->len : strlen(b->text));
        cd_mesh *m = (cd_mesh *)&m; /* must be reset to NULL */
        cd_status st = cd_mesh_load_obj(ctx, path, &m);
        const char *msg = cd_last_error(ctx);
        snprintf(line, sizeof line, "line %d", b->line);
        int ok = st == CD_ERR_INPUT && m == NULL && strstr(msg, path) && (b->line == 0 || strstr(msg, line)) &&
                 strstr(msg, b->words);
        if (!ok)
            fprintf(stderr, "    %s: status %d, message \"%s\" (want %s, \"%s\")\n", b->name, (int)st, msg, line,
                    b->words);
        CHECK(ok);
    }

    /* missing file, directory */
    char path[512];
    tmp_path(path, sizeof path, "does_not_exist.obj");
    cd_mesh *m = NULL;
    CHECK(cd_mesh_load_obj(ctx, path, &m) == CD_ERR_IO && m == NULL);
    CHECK(strstr(cd_last_error(ctx), path) != NULL);
    CHECK(strstr(cd_last_error(ctx), strerror(ENOENT)) != NULL);
    CHECK(cd_mesh_load_obj(ctx, test_tmpdir(), &m) == CD_ERR_IO && m == NULL);
    CHECK(strstr(cd_last_error(ctx), test_tmpdir()) != NULL);
    CHECK(cd_mesh_load_obj(ctx, NULL, &m) == CD_ERR_ARGUMENT);
    CHECK(cd_mesh_load_obj(ctx, path, NULL) == CD_ERR_ARGUMENT);
    /* a device (endless data) is not read: inputs are regular files */
    if (access("/dev/zero", R_OK) == 0) {
        CHECK(cd_mesh_load_obj(ctx, "/dev/zero", &m) == CD_ERR_INPUT);
        CHECK(strstr(cd_last_error(ctx), "/dev/zero: not a regular file (a character device)"));
    }
    /* random bytes */
    char junk[4096];
    for (size_t i = 0; i < sizeof junk; i++) junk[i] = (char)(rnd() >> 56);
    tmp_path(path, sizeof path, "junk.obj");
    write_bytes(path, junk, sizeof junk);
    CHECK(cd_mesh_load_obj(ctx, path, &m) == CD_ERR_INPUT && m == NULL);
    CHECK(strstr(cd_last_error(ctx), path) && strstr(cd_last_error(ctx), "line "));
    cd_context_destroy(ctx);
}

/* What real files contain and must keep loading. */
static void test_accepted_variants(void)
{
    cd_context *ctx = new_ctx();
    const char *texts[] = {
        /* CRLF, tabs, trailing blanks, no final newline */
        "v 0 0 0\r\nv\t1 0 0 \r\n  v 0 1 0\t\r\n\r\nf 1 2 3",
        /* old Mac line ends, byte order mark, trailing comments */
        "\xef\xbb\xbfv 0 0 0\rv 1 0 0 # x\rv 0 1 0\rf 1 2 3 # a triangle\r",
        /* faces before vertices, unknown statements, l and p, w and colours */
        "f 1 2 3\nvp 0.5 0.5\ncstype bezier\nvw 0 -1 0.5\nt x 8192/8192/8192\n"
        "v 0 0 0 1\nv 1 0 0 0.5 0.5 0.5\nv 0 1 0\nl 1 2 3\np 1\nl 1/1 2/1\nvt 0\n"
        "s 1\ns off\ns\ng\no\nusemtl\nmtllib\n\x1a",
        /* signs, exponents, leading dot, degenerate triangle */
        "v +0 -0.0 .0\nv 1e0 0. 0E+0\nv 0 1000e-3 0\nf 1 2 3\nf 1 1 2\n",
    };
    for (size_t i = 0; i < sizeof texts / sizeof texts[0]; i++) {
        char name[64];
        snprintf(name, sizeof name, "variant%zu.obj", i);
        cd_mesh *m = load_text(ctx, name, texts[i]);
        if (!m) continue;
        static const double want[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
        int32_t tri[3] = {0, 1, 2};
        CHECK(cd_mesh_vertex_count(m) == 3);
        const double *v = cd_mesh_vertices(m);
        int same = 1;
        for (int k = 0; k < 9; k++) same &= v[k] == want[k];
        CHECK(same);
        CHECK(cd_mesh_triangle_count(m) >= 1 && memcmp(cd_mesh_triangles(m), tri, sizeof tri) == 0);
        cd_mesh_destroy(m);
    }
    cd_context_destroy(ctx);
}

/* ------------------------------------------------------------------ */
/* Writing: errors, atomicity                                           */

static void test_save_failures(void)
{
    cd_context *ctx = new_ctx();
    double v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    int32_t t[3] = {0, 1, 2};
    char dir[512], path[600];
    tmp_path(dir, sizeof dir, "no_such_dir");
    snprintf(path, sizeof path, "%s/out.obj", dir);
    CHECK(cd_write_obj(ctx, path, v, 3, t, 1) == CD_ERR_IO);
    CHECK(strstr(cd_last_error(ctx), path) != NULL);
    CHECK(!file_exists(path) && !file_exists(dir));

    cd_mesh *m = load_text(ctx, "tri.obj", TRI "f 1 2 3\n");
    if (m) {
        CHECK(cd_mesh_save_obj(ctx, m, NULL, 0, path) == CD_ERR_IO);
        CHECK(strstr(cd_last_error(ctx), path) != NULL);
        CHECK(!file_exists(path));

        /* a directory in the way: the rename fails, the temporary goes */
        char sub[600];
        tmp_path(sub, sizeof sub, "a_directory");
        CHECK(mkdir(sub, 0755) == 0);
        CHECK(cd_mesh_save_obj(ctx, m, NULL, 0, sub) == CD_ERR_IO);
        CHECK(strstr(cd_last_error(ctx), sub) != NULL);
        CHECK(count_prefixed(test_tmpdir(), "a_directory.tmp.") == 0);

        /* non-finite positions are refused before anything is written */
        double bad[9] = {0, 0, 0, 1, NAN, 0, 0, 1, 0};
        char out[512];
        tmp_path(out, sizeof out, "nan_out.obj");
        CHECK(cd_mesh_save_obj(ctx, m, bad, MESH_LEN(m), out) == CD_ERR_ARGUMENT && !file_exists(out));
        bad[4] = INFINITY;
        CHECK(cd_write_obj(ctx, out, bad, 3, t, 1) == CD_ERR_ARGUMENT && !file_exists(out));
        CHECK(count_prefixed(test_tmpdir(), "nan_out.obj") == 0);

        /* mode as for a new file, not mkstemp's 0600 */
        tmp_path(out, sizeof out, "mode_out.obj");
        mode_t mask = umask(022);
        umask(mask);
        struct stat st;
        CHECK(cd_mesh_save_obj(ctx, m, NULL, 0, out) == CD_OK);
        CHECK(stat(out, &st) == 0 && (st.st_mode & 0777) == (0666 & ~mask));
    }
    cd_mesh_destroy(m);

    /* bad arguments */
    int32_t far[3] = {0, 1, 3};
    tmp_path(path, sizeof path, "arg_out.obj");
    CHECK(cd_write_obj(ctx, path, v, 3, far, 1) == CD_ERR_ARGUMENT);
    CHECK(cd_write_obj(ctx, path, v, -1, t, 1) == CD_ERR_ARGUMENT);
    CHECK(cd_write_obj(ctx, path, NULL, 3, t, 1) == CD_ERR_ARGUMENT);
    CHECK(cd_write_obj(ctx, NULL, v, 3, t, 1) == CD_ERR_ARGUMENT);
    CHECK(cd_mesh_save_obj(ctx, NULL, NULL, 0, path) == CD_ERR_ARGUMENT);
    CHECK(!file_exists(path));
    cd_context_destroy(ctx);
}

/* A full disk (file size limit): CD_ERR_IO from both writers, the old file
 * intact, no temporary left.  Runs in a child, which reports through its
 * exit code. */
static void test_disk_full(void)
{
    enum { NV = 20000 };
    char path[512], src[512];
    tmp_path(path, sizeof path, "full.obj");
    tmp_path(src, sizeof src, "full_source.obj");
    const char *old = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    write_bytes(path, old, strlen(old));
    cd_context *ctx = new_ctx();
    double *v = malloc(sizeof(double) * 3 * NV);
    int32_t t[3] = {0, 1, 2};
    for (int i = 0; i < 3 * NV; i++) v[i] = awkward_value(i + 100);
    CHECK(cd_write_obj(ctx, src, v, NV, t, 1) == CD_OK); /* about 1 MB */
    fflush(NULL);
    pid_t pid = fork();
    CHECK(pid >= 0);
    if (pid == 0) {
        int bad = 0;
        signal(SIGXFSZ, SIG_IGN);
        struct rlimit rl = {65536, 65536};
        if (setrlimit(RLIMIT_FSIZE, &rl) != 0) _exit(100);
        if (cd_write_obj(ctx, path, v, NV, t, 1) != CD_ERR_IO) bad |= 1;
        if (!strstr(cd_last_error(ctx), path)) bad |= 2;
        cd_mesh *m = NULL;
        if (cd_mesh_load_obj(ctx, src, &m) == CD_OK) {
            if (cd_mesh_save_obj(ctx, m, NULL, 0, path) != CD_ERR_IO) bad |= 4;
            if (!strstr(cd_last_error(ctx), path)) bad |= 2;
        } else {
            bad |= 4;
        }
        cd_mesh_destroy(m);
        char *txt = slurp(path);
        if (!txt || strcmp(txt, old) != 0) bad |= 8;
        free(txt);
        if (count_prefixed(test_tmpdir(), "full.obj.tmp.") != 0) bad |= 16;
        _exit(bad);
    }
    int status = 0;
    CHECK(waitpid(pid, &status, 0) == pid);
    CHECK(WIFEXITED(status));
    free(v);
    cd_context_destroy(ctx);
    if (WIFEXITED(status) && WEXITSTATUS(status) == 100) {
        test_skip("setrlimit(RLIMIT_FSIZE) failed");
        return;
    }
    if (WIFEXITED(status) && WEXITSTATUS(status))
        fprintf(stderr, "    child found problems 0x%x\n", WEXITSTATUS(status));
    CHECK(WIFEXITED(status) && WEXITSTATUS(status) == 0);
}

/* A locale with a decimal comma changes neither reading nor writing. */
static void test_locale_independent(void)
{
    static const char *const names[] = {"de_DE.UTF-8", "de_DE.utf8",  "fr_FR.UTF-8", "fr_FR.utf8",
                                        "ru_RU.UTF-8", "nl_NL.UTF-8", NULL};
    const char *set = NULL;
    for (int i = 0; names[i] && !set; i++) set = setlocale(LC_NUMERIC, names[i]);
    if (!set || strcmp(localeconv()->decimal_point, ",") != 0) {
        setlocale(LC_NUMERIC, "C");
        test_skip("no locale with a decimal comma installed");
        return;
    }
    cd_context *ctx = new_ctx();
    double v[9] = {0.1, 1.0 / 3.0, -2.5e-300, 1e300 / 7, 3.0, 0.30000000000000004, 7, 8, 9};
    int32_t t[3] = {0, 1, 2};
    char path[512];
    tmp_path(path, sizeof path, "locale.obj");
    CHECK(cd_write_obj(ctx, path, v, 3, t, 1) == CD_OK);
    char *txt = slurp(path);
    CHECK(txt && strchr(txt, ',') == NULL);
    free(txt);
    cd_mesh *m = NULL;
    CHECK(cd_mesh_load_obj(ctx, path, &m) == CD_OK);
    if (m) CHECK(same_doubles(cd_mesh_vertices(m), v, 9));
    cd_mesh_destroy(m);
    setlocale(LC_NUMERIC, "C");
    cd_context_destroy(ctx);
}

/* ------------------------------------------------------------------ */
/* Real data                                                            */

static const struct orig_case {
    const char *orig, *staged;
    int32_t vertices, triangles;
} orig_cases[] = {
    /* from ../shared/data/manifest.json: orig file, staged fan triangulation, V, F */
    {"models/orig/spot.obj", "models/spot.obj", 11533, 23062},
    {"pairs/qmvc_beast/orig/Beast_Cage.obj", "pairs/qmvc_beast/cage_qmvc.obj", 152, 300},
    {"pairs/qmvc_beast/orig/Beast_Cage_Deformed.obj", "pairs/qmvc_beast/cage_qmvc_deformed.obj", 152, 300},
    {"pairs/qmvc_bench/orig/Bench.obj", "pairs/qmvc_bench/model.obj", 65430, 130812},
    {"pairs/qmvc_bench/orig/Bench_Cage.obj", "pairs/qmvc_bench/cage_qmvc.obj", 24, 44},
    {"pairs/qmvc_bench/orig/Bench_Cage_Deformed.obj", "pairs/qmvc_bench/cage_qmvc_deformed.obj", 24, 44},
    {"pairs/qmvc_firehydrant/orig/FireHydrant_Cage.obj", "pairs/qmvc_firehydrant/cage_qmvc.obj", 48, 92},
    {"pairs/qmvc_firehydrant/orig/FireHydrant_Cage_Deformed.obj", "pairs/qmvc_firehydrant/cage_qmvc_deformed.obj", 48,
     92},
    {"pairs/qmvc_firehydrant/orig/cage.obj", "pairs/qmvc_firehydrant/cage_pgc.obj", 68, 132},
    {"pairs/qmvc_manhead/orig/ManHead.obj", "pairs/qmvc_manhead/model.obj", 24658, 49220},
    {"pairs/qmvc_manhead/orig/ManHead_Cage.obj", "pairs/qmvc_manhead/cage_qmvc.obj", 12, 20},
    {"pairs/qmvc_manhead/orig/ManHead_Cage_Deformed.obj", "pairs/qmvc_manhead/cage_qmvc_deformed.obj", 12, 20},
    {"pairs/qmvc_ogre/orig/Ogre_Cage.obj", "pairs/qmvc_ogre/cage_qmvc.obj", 118, 232},
    {"pairs/qmvc_ogre/orig/Ogre_Cage_Deformed.obj", "pairs/qmvc_ogre/cage_qmvc_deformed.obj", 118, 232},
    {"pairs/qmvc_spikybox/orig/SpikyBox.obj", "pairs/qmvc_spikybox/model.obj", 60802, 121600},
    {"pairs/qmvc_spikybox/orig/SpikyBox_Cage.obj", "pairs/qmvc_spikybox/cage_qmvc.obj", 8, 12},
    {"pairs/qmvc_spikybox/orig/SpikyBox_Cage_Deformed.obj", "pairs/qmvc_spikybox/cage_qmvc_deformed.obj", 8, 12},
    {"pairs/qmvc_wiresphere/orig/WireSphere.obj", "pairs/qmvc_wiresphere/model.obj", 48964, 98304},
    {"pairs/qmvc_wiresphere/orig/WireSphere_Cage.obj", "pairs/qmvc_wiresphere/cage_qmvc.obj", 8, 12},
    {"pairs/qmvc_wiresphere/orig/WireSphere_Cage_Deformed.obj", "pairs/qmvc_wiresphere/cage_qmvc_deformed.obj", 8, 12},
    {"pairs/qmvc_wiresphere/orig/cage.obj", "pairs/qmvc_wiresphere/cage_pgc.obj", 8, 12},
    {"pairs/cactus/orig/Cactus_Cage.obj", "pairs/cactus/cage_qmvc.obj", 36, 68},
    {"pairs/cactus/orig/Cactus_Cage_Deformed.obj", "pairs/cactus/cage_qmvc_deformed.obj", 36, 68},
    {"pairs/pgc_elephant/orig/elephant.obj", "pairs/pgc_elephant/model.obj", 7460, 14916},
    {"pairs/pgc_giraffe/orig/giraffe.obj", "pairs/pgc_giraffe/model.obj", 8363, 16722},
    {"pairs/pgc_monkeyhead/orig/monkeyhead.obj", "pairs/pgc_monkeyhead/model.obj", 3365, 6668},
    {"pairs/pgc_shark/orig/shark.obj", "pairs/pgc_shark/model.obj", 2961, 5918},
    {"pairs/pgc_spring/orig/spring.obj", "pairs/pgc_spring/model.obj", 9619, 19199},
    {"pairs/pgc_streetlamp/orig/StreetLamp.obj", "pairs/pgc_streetlamp/model.obj", 884, 1752},
    {"pairs/pgc_trap/orig/trap.obj", "pairs/pgc_trap/model.obj", 602, 1044},
    {"pairs/pgc_umbrella/orig/umbrella.obj", "pairs/pgc_umbrella/model.obj", 1397, 2977},
    {"pairs/barral_horse2/orig/Horse_2.obj", "pairs/barral_horse2/model.obj", 2400, 4796},
    {"pairs/barral_horse2/orig/Horse_2_Cage.obj", "pairs/barral_horse2/cage_barral.obj", 144, 284},
    {"pairs/barral_human/orig/Human_Cage_V5.obj", "pairs/barral_human/cage_barral.obj", 176, 344},
    {"pairs/junyu_deer/orig/deer.obj", "pairs/junyu_deer/model.obj", 772, 1503},
    {"pairs/junyu_deer/orig/deer_cage.obj", "pairs/junyu_deer/cage.obj", 70, 136},
};

/* Each original (quads, polygons, vt, vn, groups) loads to exactly the
 * staged fan triangulation, and survives a save and a reload. */
static void test_shared_originals(void)
{
    const char *data = test_shared_data();
    if (!data) {
        test_skip("no ../shared/data");
        return;
    }
    cd_context *ctx = new_ctx();
    int found = 0;
    for (size_t i = 0; i < sizeof orig_cases / sizeof orig_cases[0]; i++) {
        const struct orig_case *c = &orig_cases[i];
        char orig[1024], staged[1024], out[512];
        snprintf(orig, sizeof orig, "%s/%s", data, c->orig);
        snprintf(staged, sizeof staged, "%s/%s", data, c->staged);
        if (access(orig, R_OK) != 0) continue;
        found++;
        cd_mesh *a = NULL, *b = NULL, *r = NULL;
        cd_status st = cd_mesh_load_obj(ctx, orig, &a);
        if (st != CD_OK) fprintf(stderr, "    %s\n", cd_last_error(ctx));
        CHECK(st == CD_OK);
        if (!a) continue;
        int ok = cd_mesh_vertex_count(a) == c->vertices && cd_mesh_triangle_count(a) == c->triangles;
        if (access(staged, R_OK) == 0 && cd_mesh_load_obj(ctx, staged, &b) == CD_OK) {
            ok &= cd_mesh_vertex_count(b) == c->vertices &&
                  same_doubles(cd_mesh_vertices(a), cd_mesh_vertices(b), 3 * (size_t)c->vertices);
            /* the deformed Beast cage lists its polygons in another order */
            if (!strstr(c->orig, "Beast_Cage_Deformed"))
                ok &= tris_equal(a, cd_mesh_triangles(b), cd_mesh_triangle_count(b));
        }
        snprintf(out, sizeof out, "%s/orig_%zu.obj", test_tmpdir(), i);
        ok &= cd_mesh_save_obj(ctx, a, NULL, 0, out) == CD_OK;
        if (cd_mesh_load_obj(ctx, out, &r) == CD_OK) {
            ok &= same_doubles(cd_mesh_vertices(a), cd_mesh_vertices(r), 3 * (size_t)c->vertices);
            ok &= tris_equal(r, cd_mesh_triangles(a), cd_mesh_triangle_count(a));
        } else {
            ok = 0;
        }
        if (!ok) fprintf(stderr, "    %s: mismatch\n", c->orig);
        CHECK(ok);
        if (strstr(c->orig, "deer.obj")) { /* vt, vn, o, usemtl, mtllib (no .mtl here) */
            char *txt = slurp(out);
            CHECK(txt && strstr(txt, "\nmtllib deer.mtl\n") && strstr(txt, "\no deer\n") &&
                  strstr(txt, "\nusemtl Mat\n") && strstr(txt, "\nvt 0.405029 0.233398\n") &&
                  strstr(txt, "\nf 1/1/1 2/2/2 3/3/3\n"));
            free(txt);
        }
        if (strstr(c->orig, "trap.obj")) { /* groups and their materials */
            char *txt = slurp(out);
            CHECK(txt && strstr(txt, "\ng Trap Base\nusemtl ________0\nf 238/384 284/494 242/392 241/390 237/381\n") &&
                  strstr(txt, "\ng Trap Second_half\n"));
            free(txt);
        }
        cd_mesh_destroy(a);
        cd_mesh_destroy(b);
        cd_mesh_destroy(r);
        remove(out);
    }
    if (!found) test_skip("no original OBJ files in the shared data");
    cd_context_destroy(ctx);
}

static void test_shared_big_model(void)
{
    const char *data = test_shared_data();
    char path[1024], out[512];
    if (!data) {
        test_skip("no ../shared/data");
        return;
    }
    snprintf(path, sizeof path, "%s/models/igea.obj", data);
    if (access(path, R_OK) != 0) {
        test_skip("no models/igea.obj");
        return;
    }
    cd_context *ctx = new_ctx();
    cd_mesh *m = NULL, *r = NULL;
    CHECK(cd_mesh_load_obj(ctx, path, &m) == CD_OK);
    if (m) {
        CHECK(cd_mesh_vertex_count(m) == 134345);
        CHECK(cd_mesh_triangle_count(m) == 268686);
        int32_t nv = cd_mesh_vertex_count(m);
        double *moved = malloc(sizeof(double) * 3 * (size_t)nv);
        for (size_t i = 0; i < 3 * (size_t)nv; i++) moved[i] = cd_mesh_vertices(m)[i] * 1.1 + 0.01;
        tmp_path(out, sizeof out, "igea_out.obj");
        CHECK(cd_mesh_save_obj(ctx, m, moved, MESH_LEN(m), out) == CD_OK);
        CHECK(cd_mesh_load_obj(ctx, out, &r) == CD_OK);
        if (r) {
            CHECK(same_doubles(cd_mesh_vertices(r), moved, 3 * (size_t)nv));
            CHECK(tris_equal(r, cd_mesh_triangles(m), cd_mesh_triangle_count(m)));
        }
        free(moved);
        remove(out);
    }
    cd_mesh_destroy(m);
    cd_mesh_destroy(r);
    cd_context_destroy(ctx);
}

void register_obj_tests(void)
{
    test_register("obj/roundtrip_generated", test_roundtrip_generated);
    test_register("obj/numbers_exact", test_numbers_exact);
    test_register("obj/polygons_fan", test_polygons_fan);
    test_register("obj/negative_indices", test_negative_indices);
    test_register("obj/index_forms", test_index_forms);
    test_register("obj/metadata_survives", test_metadata_survives);
    test_register("obj/normals_recomputed", test_normals_recomputed);
    test_register("obj/refused_inputs", test_refused_inputs);
    test_register("obj/accepted_variants", test_accepted_variants);
    test_register("obj/save_failures", test_save_failures);
    test_register("obj/disk_full", test_disk_full);
    test_register("obj/locale_independent", test_locale_independent);
    test_register("obj/shared_originals", test_shared_originals);
    test_register("obj/shared_big_model", test_shared_big_model);
}
