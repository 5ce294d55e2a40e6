/* libFuzzer harness for the OBJ reader (src/obj_io.cpp through
 * cd_mesh_load_obj), the cage checks (src/cage.c) and the OBJ writer
 * (src/mesh.c).
 *
 * Each input is an OBJ file.  It is handed to the reader through a memfd
 * (/proc/self/fd/N, a regular file that never touches the disk).  Findings
 * besides sanitizer reports and crashes (abort() so libFuzzer saves them):
 *  - CD_ERR_INTERNAL from the reader (the validating scan and tinyobjloader
 *    disagree), or a refusal whose message does not name the file;
 *  - an accepted mesh with a triangle index out of range or a non-finite
 *    coordinate;
 *  - an accepted mesh that, written back with cd_mesh_save_obj, cannot be
 *    read again or reads back different (positions bit for bit, triangles).
 * An accepted mesh is also checked as a cage and, when small, its winding
 * numbers and a reference-backend bind are computed (hostile geometry for
 * src/cage.c and the double/quad reference). */
#define _GNU_SOURCE
#include "cagedeform.h"
#define CAGE_LEN(b) (3 * (size_t)cd_binding_cage_vertex_count(b))
/* the same for solver targets and mesh positions */
#define TARGETS_LEN(s) (3 * (size_t)cd_solver_handle_count(s))
#define MESH_LEN(m) (3 * (size_t)cd_mesh_vertex_count(m))
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

static int memfd = -1;
static char in_path[64];
static char out_path[512];
static char out_dir[400];
static cd_context *ctx;

static void remove_out_dir(void)
{
    unlink(out_path);
    rmdir(out_dir);
}

static void finding(const char *what, const char *detail)
{
    fprintf(stderr, "fuzz_obj: FINDING: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    abort();
}

static void setup(void)
{
    memfd = memfd_create("fuzz_obj_input", 0);
    if (memfd < 0) {
        perror("memfd_create");
        exit(1);
    }
    snprintf(in_path, sizeof in_path, "/proc/self/fd/%d", memfd);
    const char *base = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp";
    snprintf(out_dir, sizeof out_dir, "%s/fuzz_obj.XXXXXX", base);
    if (!mkdtemp(out_dir)) {
        perror("mkdtemp");
        exit(1);
    }
    snprintf(out_path, sizeof out_path, "%s/out.obj", out_dir);
    atexit(remove_out_dir);
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = CD_BACKEND_REFERENCE; /* no OpenCL in the fuzzer */
    o.precision = CD_PRECISION_DOUBLE;
    char err[256];
    if (cd_context_create(&o, &ctx, err, sizeof err) != CD_OK) {
        fprintf(stderr, "%s\n", err);
        exit(1);
    }
}

static int write_input(const uint8_t *data, size_t size)
{
    if (ftruncate(memfd, 0) != 0) return 0;
    size_t off = 0;
    while (off < size) {
        ssize_t w = pwrite(memfd, data + off, size - off, (off_t)off);
        if (w <= 0) return 0;
        off += (size_t)w;
    }
    return 1;
}

static void check_mesh(const cd_mesh *m)
{
    int32_t nv = cd_mesh_vertex_count(m), nt = cd_mesh_triangle_count(m);
    const double *v = cd_mesh_vertices(m);
    const int32_t *t = cd_mesh_triangles(m);
    if (nv <= 0 || nt <= 0 || !v || !t) finding("accepted mesh without vertices or triangles", NULL);
    for (int64_t i = 0; i < 3 * (int64_t)nv; i++)
        if (!isfinite(v[i])) finding("accepted mesh with a non-finite coordinate", NULL);
    for (int64_t i = 0; i < 3 * (int64_t)nt; i++)
        if (t[i] < 0 || t[i] >= nv) finding("accepted mesh with a triangle index out of range", NULL);
}

static void round_trip(const cd_mesh *m)
{
    cd_status st = cd_mesh_save_obj(ctx, m, NULL, 0, out_path);
    if (st != CD_OK) finding("cd_mesh_save_obj failed on an accepted mesh", cd_last_error(ctx));
    cd_mesh *back = NULL;
    st = cd_mesh_load_obj(ctx, out_path, &back);
    if (st != CD_OK) finding("the written OBJ cannot be read back", cd_last_error(ctx));
    int32_t nv = cd_mesh_vertex_count(m), nt = cd_mesh_triangle_count(m);
    if (cd_mesh_vertex_count(back) != nv || cd_mesh_triangle_count(back) != nt)
        finding("the written OBJ reads back with other counts", NULL);
    if (memcmp(cd_mesh_vertices(back), cd_mesh_vertices(m), sizeof(double) * 3 * (size_t)nv) != 0)
        finding("the written OBJ reads back with other positions", NULL);
    if (memcmp(cd_mesh_triangles(back), cd_mesh_triangles(m), sizeof(int32_t) * 3 * (size_t)nt) != 0)
        finding("the written OBJ reads back with other triangles", NULL);
    cd_mesh_destroy(back);
    unlink(out_path);
}

static void as_cage(const cd_mesh *m)
{
    int32_t nv = cd_mesh_vertex_count(m), nt = cd_mesh_triangle_count(m);
    cd_cage *cage = NULL;
    cd_cage_report rep = {.struct_size = sizeof rep};
    cd_status st = cd_cage_create(ctx, cd_mesh_vertices(m), nv, cd_mesh_triangles(m), nt, &cage, &rep);
    if (st != CD_OK) {
        if (st != CD_ERR_INPUT && st != CD_ERR_MEMORY) finding("cd_cage_create: unexpected status", cd_last_error(ctx));
        if (!cd_last_error(ctx)[0]) finding("cd_cage_create refused without a message", NULL);
        return;
    }
    if (!(rep.volume > 0) || !(rep.diagonal > 0)) finding("accepted cage without volume", NULL);
    /* small cages: winding numbers and a bind of a few points (the mesh's
     * own vertices, on the surface, and the centroid) */
    if (nt <= 200) {
        double pts[3 * 9];
        int np = 0;
        const double *v = cd_mesh_vertices(m);
        double c[3] = {0, 0, 0};
        for (int32_t i = 0; i < nv; i++)
            for (int k = 0; k < 3; k++) c[k] += v[3 * i + k] / nv;
        memcpy(pts, c, sizeof c);
        np = 1;
        for (int32_t i = 0; i < nv && np < 9; i += 1 + nv / 8, np++)
            memcpy(pts + 3 * np, v + 3 * i, 3 * sizeof(double));
        double w[9];
        int64_t outside = 0;
        st = cd_cage_winding(ctx, cage, pts, np, w, &outside);
        if (st != CD_OK) finding("cd_cage_winding failed on a valid cage", cd_last_error(ctx));
        cd_binding *b = NULL;
        st = cd_bind(ctx, cage, pts, np, &b);
        if (st != CD_OK && st != CD_ERR_MEMORY) finding("cd_bind failed on a valid cage", cd_last_error(ctx));
        if (b) {
            double out[3 * 9];
            st = cd_evaluate(ctx, b, cd_cage_vertices(cage), CAGE_LEN(b), out, sizeof out / sizeof *out);
            if (st != CD_OK) finding("cd_evaluate failed", cd_last_error(ctx));
            cd_binding_destroy(b);
        }
    }
    cd_cage_destroy(cage);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (memfd < 0) setup();
    if (!write_input(data, size)) return 0;
    cd_mesh *m = NULL;
    cd_status st = cd_mesh_load_obj(ctx, in_path, &m);
    if (st != CD_OK) {
        const char *msg = cd_last_error(ctx);
        if (st == CD_ERR_INTERNAL) finding("reader internal error", msg);
        if (st != CD_ERR_INPUT && st != CD_ERR_MEMORY) finding("reader: unexpected status", msg);
        if (m) finding("reader set *out on failure", NULL);
        if (!strstr(msg, in_path)) finding("refusal without the file name", msg);
        return 0;
    }
    check_mesh(m);
    round_trip(m);
    as_cage(m);
    cd_mesh_destroy(m);
    return 0;
}
