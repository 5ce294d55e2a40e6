/* A program that passes deformed cages shorter than the bound one to the
 * five evaluate functions, with exactly sized heap arrays so that valgrind
 * (tests/api_tests.sh) sees any read past them.  Every call must return
 * CD_ERR_ARGUMENT with a message and leave the output untouched; exits 1
 * otherwise.  Both backends: the length is checked before any evaluation. */
#include <cagedeform.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures;

static void expect(cd_context *ctx, const char *what, cd_status st)
{
    const char *msg = cd_last_error(ctx);
    if (st != CD_ERR_ARGUMENT || !msg[0]) {
        fprintf(stderr, "%s: status %s, message '%s' (expected invalid argument)\n", what, cd_status_name(st), msg);
        failures++;
    }
}

/* a cube cage (8 vertices): the deformed "cage" passed is a tetrahedron's 12 values */
static const double cube[24] = {-1, -1, -1, 1, -1, -1, 1, 1, -1, -1, 1, -1, -1, -1, 1, 1, -1, 1, 1, 1, 1, -1, 1, 1};
static const int32_t tris[36] = {0, 3, 2, 0, 2, 1, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                 1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};

static void run(cd_backend backend)
{
    cd_context_options o;
    cd_context_options_init(&o);
    o.backend = backend;
    cd_context *ctx = NULL, *ref = NULL;
    char err[CD_ERROR_SIZE];
    cd_context_options r = o;
    r.backend = CD_BACKEND_REFERENCE; /* binds without OpenCL, so that valgrind stays quiet and fast */
    if (cd_context_create(&o, &ctx, err, sizeof err) != CD_OK || cd_context_create(&r, &ref, err, sizeof err)) {
        fprintf(stderr, "context: %s\n", err);
        exit(2);
    }
    double points[6] = {0, 0, 0, 0.5, 0.2, -0.1};
    cd_cage *cage = NULL;
    cd_binding *b = NULL;
    if (cd_cage_create(ref, cube, 8, tris, 12, &cage, NULL) != CD_OK || cd_bind(ref, cage, points, 2, &b) != CD_OK) {
        fprintf(stderr, "bind: %s\n", cd_last_error(ref));
        exit(2);
    }
    const size_t short_len = 12, out_len = 6 * 2;
    double *cd = malloc(short_len * sizeof *cd), *od = malloc(out_len * sizeof *od);
    float *cf = malloc(short_len * sizeof *cf), *of = malloc(out_len * sizeof *of);
    for (size_t i = 0; i < short_len; i++) cd[i] = cube[i], cf[i] = (float)cube[i];
    for (size_t i = 0; i < out_len; i++) od[i] = 7, of[i] = 7;
    expect(ctx, "cd_evaluate", cd_evaluate(ctx, b, cd, short_len, od, out_len));
    expect(ctx, "cd_evaluate_f", cd_evaluate_f(ctx, b, cd, short_len, of, out_len));
    expect(ctx, "cd_evaluate_ff", cd_evaluate_ff(ctx, b, cf, short_len, of, out_len));
    expect(ctx, "cd_evaluate_batch", cd_evaluate_batch(ctx, b, 2, cd, short_len, of, out_len));
    expect(ctx, "cd_evaluate_batch_ff", cd_evaluate_batch_ff(ctx, b, 2, cf, short_len, of, out_len));
    for (size_t i = 0; i < out_len; i++)
        if (od[i] != 7 || of[i] != 7) {
            fprintf(stderr, "output value %zu was written\n", i);
            failures++;
            break;
        }
    free(cd), free(od), free(cf), free(of);
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ref);
    cd_context_destroy(ctx);
}

int main(void)
{
    run(CD_BACKEND_REFERENCE);
    run(CD_BACKEND_OPENCL);
    if (failures) return 1;
    printf("short deformed cages: invalid argument from all five evaluate functions on both backends\n");
    return 0;
}
