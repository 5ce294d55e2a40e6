/* `cagedeform warm`: builds every kernel once (bind, normalisation,
 * interpolation, batches, winding numbers; float and, where the device has
 * it, double) on a tiny cube, so that PoCL's kernel cache holds them and the
 * first real command does not pay for the compiler.  `make demo` and
 * `make install` run it. */
#include "common.h"
#include "timings.h"
#include <stdlib.h>
#include <string.h>

static const double cube_v[] = {-1, -1, -1, 1, -1, -1, 1, 1, -1, -1, 1, -1, -1, -1, 1, 1, -1, 1, 1, 1, 1, -1, 1, 1};
static const int32_t cube_t[] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                 2, 3, 7, 2, 7, 6, 1, 2, 6, 1, 6, 5, 3, 0, 4, 3, 4, 7};

/* One precision: bind, the interpolations and (float) the winding kernel. */
static cd_status warm_precision(cli_options *o, cd_precision precision, cd_bind_timings *t, double *seconds)
{
    o->ctx.precision = precision;
    cd_context *ctx;
    if (cli_context(o, &ctx) != CD_OK) return CD_ERR_ARGUMENT;
    const double started = cli_now();
    double points[3 * 16], out[3 * 16], frames[2 * 24];
    float outf[2 * 3 * 16];
    for (int i = 0; i < 3 * 16; i++) points[i] = 0.9 * ((i * 7 % 11) / 5.0 - 1);
    for (int i = 0; i < 2 * 24; i++) frames[i] = cube_v[i % 24] * (i < 24 ? 1.1 : 0.9);
    cd_cage *cage = NULL;
    cd_binding *b = NULL;
    cd_status st = cd_cage_create(ctx, cube_v, 8, cube_t, 12, &cage, NULL);
    if (st == CD_OK) st = cd_bind(ctx, cage, points, 16, &b);
    if (st == CD_OK) st = cd_binding_timings(ctx, b, t);
    if (st == CD_OK) st = cd_evaluate(ctx, b, frames, 24, out, 3 * 16);
    if (st == CD_OK) st = cd_evaluate_f(ctx, b, frames, 24, outf, 3 * 16);
    if (st == CD_OK) st = cd_evaluate_batch(ctx, b, 2, frames, 48, outf, 2 * 3 * 16);
    if (st == CD_OK && precision == CD_PRECISION_SINGLE) st = cd_cage_winding(ctx, cage, points, 16, NULL, NULL);
    *seconds = cli_now() - started;
    if (st != CD_OK && precision == CD_PRECISION_SINGLE) cli_report(ctx, st, "warm");
    cd_binding_destroy(b);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    return st;
}

int cmd_warm(int argc, char **argv)
{
    cli_options o;
    int npos;
    if (cli_parse(argc, argv, &o, &npos) < 0) return EXIT_USAGE;
    if (npos) return cli_usage_error("warm takes no file arguments");
    if (o.ctx.backend == CD_BACKEND_REFERENCE) {
        cli_note(&o, "warm: the reference backend has no kernels\n");
        return EXIT_OK;
    }
    cd_bind_timings t[2] = {{.struct_size = sizeof t[0]}, {.struct_size = sizeof t[1]}};
    double seconds[2] = {0, 0};
    cd_status st = warm_precision(&o, CD_PRECISION_SINGLE, &t[0], &seconds[0]);
    if (st != CD_OK) return cli_exit_code(st);
    /* double precision needs cl_khr_fp64: without it there is nothing to build */
    cd_status dst = warm_precision(&o, CD_PRECISION_DOUBLE, &t[1], &seconds[1]);
    cli_note(&o, "warm: kernels ready: single precision %s (%.2f s)", cli_kernel_cache_name(t[0].kernel_cache),
             seconds[0]);
    if (dst == CD_OK)
        cli_note(&o, ", double precision %s (%.2f s)\n", cli_kernel_cache_name(t[1].kernel_cache), seconds[1]);
    else cli_note(&o, "; double precision: not available on this device\n");
    return EXIT_OK;
}
