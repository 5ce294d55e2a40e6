/* API 0.2: the evaluate family checks the length of the deformed cage,
 * float deformed cages, versioned option and report structs. */
#include "cagedeform.h"
#include "geometry.h"
#include "test.h"
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static cd_context *context_for(cd_backend backend)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    cd_context *ctx = NULL;
    if (cd_context_create(&o, &ctx, NULL, 0) != CD_OK) return NULL;
    if (backend == CD_BACKEND_OPENCL) {
        char name[256];
        if (cd_device_name(ctx, name, sizeof name, NULL) != CD_OK) {
            cd_context_destroy(ctx);
            return NULL;
        }
    }
    return ctx;
}

/* points inside the unit icosphere (42 vertices) */
static double *inner_points(int n)
{
    double *p = malloc(sizeof(double) * 3 * (size_t)n);
    unsigned s = 7;
    for (int i = 0; i < 3 * n; i++) p[i] = geom_random(&s, -0.4, 0.4);
    return p;
}

static int untouched(const float *f, const double *d, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if ((f && f[i] != 12345.0f) || (d && d[i] != 12345.0)) return 0;
    return 1;
}

/* The case of the issue: a cube's 24 values for a binding to a 42-vertex
 * cage, and one value short: CD_ERR_ARGUMENT with a message naming both
 * lengths, nothing written, for all five functions. */
static void test_short_deformed_cage(void)
{
    test_mesh ico = geom_icosphere(1), cube = geom_cube();
    const int n = 50;
    double *p = inner_points(n);
    for (int be = 0; be < 2; be++) {
        cd_context *ctx = context_for(be ? CD_BACKEND_OPENCL : CD_BACKEND_REFERENCE);
        if (!ctx) {
            test_skip("no OpenCL device");
            continue;
        }
        cd_cage *cage = NULL;
        cd_binding *b = NULL;
        CHECK(cd_cage_create(ctx, ico.v, ico.nv, ico.t, ico.nt, &cage, NULL) == CD_OK);
        CHECK(cd_bind(ctx, cage, p, n, &b) == CD_OK);
        size_t need = 3 * (size_t)ico.nv, outn = 3 * (size_t)n * 2;
        double *od = malloc(sizeof(double) * outn);
        float *of = malloc(sizeof(float) * outn);
        float *cube_f = malloc(sizeof(float) * 24);
        for (int i = 0; i < 24; i++) cube_f[i] = (float)cube.v[i];
        double *twod = malloc(sizeof(double) * 2 * need);
        float *twof = malloc(sizeof(float) * 2 * need);
        for (size_t i = 0; i < 2 * need; i++) twod[i] = ico.v[i % need], twof[i] = (float)ico.v[i % need];
        for (int k = 0; k < 2; k++) {
            size_t len = k ? need - 1 : 24; /* the cube's 24 values, then one value short */
            const double *cd = k ? ico.v : cube.v;
            const float *cf = k ? twof : cube_f;
            for (size_t i = 0; i < outn; i++) od[i] = 12345.0, of[i] = 12345.0f;
            CHECK(cd_evaluate(ctx, b, cd, len, od, outn) == CD_ERR_ARGUMENT);
            CHECK(strstr(cd_last_error(ctx), "values") != NULL);
            CHECK(cd_evaluate_f(ctx, b, cd, len, of, outn) == CD_ERR_ARGUMENT);
            CHECK(cd_evaluate_ff(ctx, b, cf, len, of, outn) == CD_ERR_ARGUMENT);
            /* two frames: the second cage one value short */
            size_t blen = k ? 2 * need - 1 : need + 24;
            CHECK(cd_evaluate_batch(ctx, b, 2, twod, blen, of, outn) == CD_ERR_ARGUMENT);
            CHECK(strstr(cd_last_error(ctx), "2 frames") != NULL);
            CHECK(cd_evaluate_batch_ff(ctx, b, 2, twof, blen, of, outn) == CD_ERR_ARGUMENT);
            CHECK(untouched(of, od, outn));
        }
        /* exactly the length (and more) is accepted */
        CHECK(cd_evaluate(ctx, b, ico.v, need, od, outn) == CD_OK);
        CHECK(cd_evaluate(ctx, b, twod, 2 * need, od, outn) == CD_OK);
        CHECK(cd_evaluate_batch(ctx, b, 2, twod, 2 * need, of, outn) == CD_OK);
        CHECK(cd_evaluate(ctx, b, NULL, need, od, outn) == CD_ERR_ARGUMENT);
        CHECK(cd_evaluate_ff(ctx, b, NULL, need, of, outn) == CD_ERR_ARGUMENT);
        CHECK(cd_evaluate_batch_ff(ctx, b, 0, NULL, 0, of, 0) == CD_OK);
        free(od), free(of), free(cube_f), free(twod), free(twof);
        cd_binding_destroy(b);
        cd_cage_destroy(cage);
        cd_context_destroy(ctx);
    }
    free(p);
    geom_free(&ico);
    geom_free(&cube);
}

/* float deformed cages give what the same values as doubles give */
static void test_float_deformed_cage(void)
{
    test_mesh ico = geom_icosphere(1);
    const int n = 40, frames = 3;
    double *p = inner_points(n);
    size_t need = 3 * (size_t)ico.nv;
    float *cf = malloc(sizeof(float) * need * frames);
    double *cd = malloc(sizeof(double) * need * frames);
    unsigned s = 3;
    for (size_t i = 0; i < need * frames; i++) {
        cf[i] = (float)(ico.v[i % need] * (1 + 0.2 * (double)(i / need)) + geom_random(&s, -0.05, 0.05));
        cd[i] = (double)cf[i];
    }
    for (int be = 0; be < 2; be++) {
        cd_context *ctx = context_for(be ? CD_BACKEND_OPENCL : CD_BACKEND_REFERENCE);
        if (!ctx) {
            test_skip("no OpenCL device");
            continue;
        }
        cd_cage *cage = NULL;
        cd_binding *b = NULL;
        CHECK(cd_cage_create(ctx, ico.v, ico.nv, ico.t, ico.nt, &cage, NULL) == CD_OK);
        CHECK(cd_bind(ctx, cage, p, n, &b) == CD_OK);
        size_t outn = 3 * (size_t)n * frames;
        float *a = malloc(sizeof(float) * outn), *c = malloc(sizeof(float) * outn);
        CHECK(cd_evaluate_f(ctx, b, cd + need, need, a, outn) == CD_OK);
        CHECK(cd_evaluate_ff(ctx, b, cf + need, need, c, outn) == CD_OK);
        CHECK(memcmp(a, c, sizeof(float) * 3 * (size_t)n) == 0);
        CHECK(cd_evaluate_batch(ctx, b, frames, cd, need * frames, a, outn) == CD_OK);
        CHECK(cd_evaluate_batch_ff(ctx, b, frames, cf, need * frames, c, outn) == CD_OK);
        CHECK(memcmp(a, c, sizeof(float) * outn) == 0);
        int moved = 0;
        for (size_t i = 0; i < 3 * (size_t)n; i++) moved += a[i] != (float)p[i];
        CHECK(moved > 0); /* the frames do deform */
        cf[5] = (float)NAN;
        CHECK(cd_evaluate_ff(ctx, b, cf, need, c, outn) == CD_ERR_INPUT);
        cf[5] = (float)cd[5];
        free(a), free(c);
        cd_binding_destroy(b);
        cd_cage_destroy(cage);
        cd_context_destroy(ctx);
    }
    free(p), free(cf), free(cd);
    geom_free(&ico);
}

/* struct_size: 0 and larger than the library's are refused with a message,
 * the 0.2.0 size and the full size are accepted. */
static void test_struct_sizes(void)
{
    char err[512];
    cd_context *ctx = NULL;
    cd_context_options o;
    cd_context_options_init(&o);
    CHECK(o.struct_size == sizeof o);
    o.backend = CD_BACKEND_REFERENCE;
    o.struct_size = 0;
    CHECK(cd_context_create(&o, &ctx, err, sizeof err) == CD_ERR_ARGUMENT && ctx == NULL);
    CHECK(strstr(err, "struct_size is 0") != NULL);
    o.struct_size = sizeof o + 16;
    CHECK(cd_context_create(&o, &ctx, err, sizeof err) == CD_ERR_ARGUMENT && ctx == NULL);
    CHECK(strstr(err, "newer") != NULL);
    o.struct_size = offsetof(cd_context_options, memory_limit) + sizeof o.memory_limit;
    CHECK(cd_context_create(&o, &ctx, err, sizeof err) == CD_OK && ctx != NULL);
    cd_context_destroy(ctx);
    o.struct_size = sizeof o;
    CHECK(cd_context_create(&o, &ctx, err, sizeof err) == CD_OK && ctx != NULL);

    test_mesh cube = geom_cube();
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ctx, cube.v, cube.nv, cube.t, cube.nt, &cage, NULL) == CD_OK);
    int32_t handles[1] = {0};
    cd_solver_options so;
    cd_solver_options_init(&so);
    CHECK(so.struct_size == sizeof so);
    cd_solver *solver = NULL;
    so.struct_size = 3;
    CHECK(cd_solver_create(ctx, cage, handles, 1, &so, &solver) == CD_ERR_ARGUMENT && solver == NULL);
    CHECK(strstr(cd_last_error(ctx), "struct_size") != NULL);
    so.struct_size = sizeof so;
    CHECK(cd_solver_create(ctx, cage, handles, 1, &so, &solver) == CD_OK);
    cd_solver_destroy(solver);

    cd_autocage_options ao;
    cd_autocage_options_init(&ao);
    CHECK(ao.struct_size == sizeof ao);
    ao.struct_size = sizeof ao * 2;
    double *cv = NULL;
    int32_t *ct = NULL;
    int64_t cnv = 0, cnt = 0;
    CHECK(cd_autocage(ctx, cube.v, cube.nv, cube.t, cube.nt, &ao, &cv, &cnv, &ct, &cnt, NULL) == CD_ERR_ARGUMENT);
    CHECK(cv == NULL && ct == NULL);
    /* a report of the oldest size is filled up to its size only */
    cd_autocage_options_init(&ao);
    ao.max_triangles = 12;
    size_t old = offsetof(cd_autocage_report, seconds_validation) + sizeof(double);
    unsigned char *raw = malloc(sizeof(cd_autocage_report) + 8);
    memset(raw, 0xAB, sizeof(cd_autocage_report) + 8);
    memcpy(raw, &old, sizeof old);
    CHECK(cd_autocage(ctx, cube.v, cube.nv, cube.t, cube.nt, &ao, &cv, &cnv, &ct, &cnt, (cd_autocage_report *)raw) ==
          CD_OK);
    cd_autocage_report rep;
    memcpy(&rep, raw, sizeof rep);
    CHECK(rep.struct_size == old && rep.triangle_count == cnt && rep.vertex_count == cnv);
    int intact = 1;
    for (size_t i = old; i < sizeof(cd_autocage_report) + 8; i++) intact &= raw[i] == 0xAB;
    CHECK(intact);
    free(raw);
    cd_free(cv);
    cd_free(ct);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    geom_free(&cube);
}

/* failures that had no message have one now; counts above CD_MAX_COUNT */
static void test_messages_and_counts(void)
{
    cd_context *ctx = context_for(CD_BACKEND_REFERENCE);
    test_mesh ico = geom_icosphere(1);
    double *p = inner_points(10);
    cd_cage *cage = NULL;
    cd_binding *b = NULL;
    CHECK(cd_cage_create(ctx, ico.v, ico.nv, ico.t, ico.nt, &cage, NULL) == CD_OK);
    CHECK(cd_bind(ctx, cage, p, 10, &b) == CD_OK);
    double row[64];
    CHECK(cd_binding_weights(ctx, b, 10, row, 64) == CD_ERR_ARGUMENT);
    CHECK(strstr(cd_last_error(ctx), "point 10") != NULL);
    CHECK(cd_binding_weights(ctx, b, 0, row, 3) == CD_ERR_ARGUMENT);
    CHECK(strstr(cd_last_error(ctx), "42 needed") != NULL);
    CHECK(cd_binding_weights(NULL, b, 0, row, 64) == CD_OK);
    double sum = 0;
    for (int i = 0; i < ico.nv; i++) sum += row[i];
    CHECK(fabs(sum - 1) < 1e-6);
    /* counts are int64_t: one above CD_MAX_COUNT is refused before anything is read */
    cd_cage *big = NULL;
    CHECK(cd_cage_create(ctx, ico.v, (int64_t)CD_MAX_COUNT + 1, ico.t, ico.nt, &big, NULL) == CD_ERR_ARGUMENT);
    CHECK(big == NULL && strstr(cd_last_error(ctx), "CD_MAX_COUNT") != NULL);
    CHECK(cd_write_obj(ctx, "/nonexistent/x.obj", ico.v, ico.nv, ico.t, (int64_t)1 << 40) == CD_ERR_ARGUMENT);
    CHECK(cd_binding_check_cage(ctx, b, ico.v, (int64_t)ico.nv + ((int64_t)1 << 32), NULL, 0) == CD_ERR_INPUT);
    CHECK(cd_cage_vertex_count(cage) == ico.nv && cd_binding_cage_vertex_count(b) == ico.nv);
    /* solver targets have their length too */
    int32_t handles[2] = {0, 5};
    cd_solver *solver = NULL;
    CHECK(cd_solver_create(ctx, cage, handles, 2, NULL, &solver) == CD_OK);
    CHECK(cd_solver_handle_count(solver) == 2);
    double *out = malloc(sizeof(double) * 3 * (size_t)ico.nv);
    double targets[6] = {0, 0, 1, 0, 1, 0};
    CHECK(cd_solver_solve(ctx, solver, targets, 5, out, 3 * (size_t)ico.nv) == CD_ERR_ARGUMENT);
    CHECK(strstr(cd_last_error(ctx), "5 values") != NULL);
    CHECK(cd_solver_solve(ctx, solver, targets, 6, out, 3 * (size_t)ico.nv) == CD_OK);
    free(out);
    cd_solver_destroy(solver);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    free(p);
    geom_free(&ico);
}

/* in-memory normals: radial on a sphere, equal to what cd_mesh_save_obj writes */
static void test_normals(void)
{
    cd_context *ctx = context_for(CD_BACKEND_REFERENCE);
    test_mesh s = geom_icosphere(2);
    double *n = malloc(sizeof(double) * 3 * (size_t)s.nv);
    CHECK(cd_vertex_normals(ctx, s.v, s.nv, s.t, s.nt, n, 3 * (size_t)s.nv - 1) == CD_ERR_ARGUMENT);
    CHECK(cd_vertex_normals(ctx, s.v, s.nv, s.t, s.nt, n, 3 * (size_t)s.nv) == CD_OK);
    double worst = 1;
    for (int i = 0; i < s.nv; i++) {
        const double *v = s.v + 3 * i, *m = n + 3 * i;
        double len = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        worst = fmin(worst, (v[0] * m[0] + v[1] * m[1] + v[2] * m[2]) / len);
    }
    CHECK(worst > 0.99); /* outward and close to radial */
    /* a quad mesh with a normal: the saved vn lines are cd_mesh_normals */
    char in[512], outp[512];
    snprintf(in, sizeof in, "%s/quad_normals.obj", test_tmpdir());
    snprintf(outp, sizeof outp, "%s/quad_normals_out.obj", test_tmpdir());
    FILE *f = fopen(in, "w");
    fprintf(f, "v 0 0 0\nv 1 0 0\nv 1 1 0.5\nv 0 1 0\nv 2 0 1\nvn 0 0 1\nf 1//1 2//1 3//1 4//1\nf 2//1 5//1 3//1\n");
    fclose(f);
    cd_mesh *mesh = NULL;
    CHECK(cd_mesh_load_obj(ctx, in, &mesh) == CD_OK);
    double pos[15], mn[15];
    memcpy(pos, cd_mesh_vertices(mesh), sizeof pos);
    pos[14] = 2; /* move a vertex: normals follow the new positions */
    CHECK(cd_mesh_normals(ctx, mesh, pos, 14, mn, 15) == CD_ERR_ARGUMENT);
    CHECK(cd_mesh_normals(ctx, mesh, pos, 15, mn, 14) == CD_ERR_ARGUMENT);
    CHECK(cd_mesh_normals(ctx, mesh, pos, 15, mn, 15) == CD_OK);
    CHECK(cd_mesh_save_obj(ctx, mesh, pos, 15, outp) == CD_OK);
    f = fopen(outp, "r");
    char line[256];
    int k = 0;
    double err = 0;
    while (f && fgets(line, sizeof line, f)) {
        double x, y, z;
        if (sscanf(line, "vn %lf %lf %lf", &x, &y, &z) == 3 && k < 5) {
            err = fmax(err, fabs(x - mn[3 * k]) + fabs(y - mn[3 * k + 1]) + fabs(z - mn[3 * k + 2]));
            k++;
        }
    }
    if (f) fclose(f);
    CHECK(k == 5 && err < 1e-7);
    CHECK(fabs(mn[2] - 1) > 1e-3); /* the quad is not flat: vertex 1's normal is tilted */
    cd_mesh_destroy(mesh);
    free(n);
    geom_free(&s);
    cd_context_destroy(ctx);
}

void register_api_lengths_tests(void)
{
    test_register("api/short_deformed_cage", test_short_deformed_cage);
    test_register("api/float_deformed_cage", test_float_deformed_cage);
    test_register("api/struct_sizes", test_struct_sizes);
    test_register("api/messages_and_counts", test_messages_and_counts);
    test_register("api/normals", test_normals);
}
