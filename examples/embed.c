/* Embedding cagedeform: a cube cage and a few model points from arrays; bind,
 * lift and widen the cage's top face over four frames, print the points.
 * Build:  cc -std=c99 embed.c $(pkg-config --cflags --libs cagedeform)
 * Run:    ./embed [opencl|reference]                                      */
#include <cagedeform.h>
#include <stdio.h>
#include <string.h>

#define TRY(call)                                                   \
    do {                                                            \
        cd_status st_ = (call);                                     \
        if (st_ != CD_OK) {                                         \
            fprintf(stderr, "%s: %s\n", #call, cd_last_error(ctx)); \
            goto done;                                              \
        }                                                           \
    } while (0)

int main(int argc, char **argv)
{
    static const double cage_xyz[8 * 3] = {-1, -1, -1, 1, -1, -1, 1, 1, -1, -1, 1, -1,
                                           -1, -1, 1,  1, -1, 1,  1, 1, 1,  -1, 1, 1};
    static const int32_t cage_tris[12 * 3] = {0, 3, 2, 0, 2, 1, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                              1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};
    static const double points[4 * 3] = {0, 0, 0, 0.5, 0, 0.5, -0.5, 0.5, 0.9, 0.2, -0.3, -0.8};
    static const int32_t handles[4] = {4, 5, 6, 7}; /* the top face */
    double targets[4 * 3], cage_now[8 * 3], out[4 * 3];
    cd_context_options opt;
    cd_context_options_init(&opt);
    if (argc > 1 && !strcmp(argv[1], "reference")) opt.backend = CD_BACKEND_REFERENCE;
    cd_context *ctx = NULL;
    cd_cage *cage = NULL;
    cd_binding *bind = NULL;
    cd_solver *solver = NULL;
    int rc = 1;
    char err[256];
    if (cd_context_create(&opt, &ctx, err, sizeof err) != CD_OK) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    printf("cagedeform %s (header %d.%d.%d)\n", cd_version(), CAGEDEFORM_VERSION_MAJOR, CAGEDEFORM_VERSION_MINOR,
           CAGEDEFORM_VERSION_PATCH);
    TRY(cd_cage_create(ctx, cage_xyz, 8, cage_tris, 12, &cage, NULL));
    TRY(cd_bind(ctx, cage, points, 4, &bind));
    cd_solver_options so;
    cd_solver_options_init(&so);
    so.exact = 1; /* the handles are met exactly; the bottom face follows */
    TRY(cd_solver_create(ctx, cage, handles, 4, &so, &solver));
    for (int frame = 0; frame < 4; frame++) {
        double s = 1 + 0.25 * frame; /* top face: widened by s, lifted by 0.5 per frame */
        for (int h = 0; h < 4; h++) {
            const double *p = cage_xyz + 3 * handles[h];
            targets[3 * h] = s * p[0], targets[3 * h + 1] = s * p[1], targets[3 * h + 2] = p[2] + 0.5 * frame;
        }
        TRY(cd_solver_solve(ctx, solver, targets, 4 * 3, cage_now, 8 * 3));
        TRY(cd_evaluate(ctx, bind, cage_now, 8 * 3, out, 4 * 3));
        for (int i = 0; i < 4; i++)
            printf("frame %d point %d: %.6f %.6f %.6f\n", frame, i, out[3 * i], out[3 * i + 1], out[3 * i + 2]);
    }
    rc = 0;
done:
    cd_solver_destroy(solver);
    cd_binding_destroy(bind);
    cd_cage_destroy(cage);
    cd_context_destroy(ctx);
    return rc;
}
