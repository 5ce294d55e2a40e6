/* cagedeform command-line front end: a thin layer over the library. */
#include "common.h"
#include "scene.h"
#include "autocage_cmd.h"
#include "process.h"
#include <errno.h>
#include <string.h>

static const char *help =
    "cagedeform %s: deform triangle meshes through a closed cage (mean value coordinates)\n"
    "\n"
    "usage:\n"
    "  cagedeform demo [-o DIR]                      generated model + cage, three poses (default DIR demo_out)\n"
    "  cagedeform bind MODEL.obj CAGE.obj -o MODEL.cgb\n"
    "                                                compute the weights once, save a bind file\n"
    "  cagedeform apply MODEL.cgb DEFORMED_CAGE.obj -o OUT.obj [--model MODEL.obj]\n"
    "                                                deform with a saved binding (--model keeps the model's\n"
    "                                                texture coordinates, groups and materials)\n"
    "  cagedeform bind MODEL.obj CAGE.obj --handles HANDLES.txt -o MODEL_H.cgb\n"
    "  cagedeform apply MODEL_H.cgb --handles TARGETS.txt -o OUT.obj [--model MODEL.obj]\n"
    "                                                handle-space binding: the model's response to the handles\n"
    "                                                (linear solver, options fixed at bind time), posed from targets\n"
    "  cagedeform deform MODEL.obj CAGE.obj DEFORMED_CAGE.obj -o OUT.obj\n"
    "  cagedeform deform MODEL.obj CAGE.obj --handles HANDLES.txt -o OUT.obj\n"
    "                                                bind and deform in one go (cage from handles: see cage)\n"
    "  cagedeform cage CAGE.obj HANDLES.txt -o DEFORMED_CAGE.obj\n"
    "                                                deform the cage from handle targets (Laplacian or ARAP)\n"
    "  cagedeform check CAGE.obj [MODEL.obj]         validate a cage; count model vertices outside it\n"
    "  cagedeform autocage MODEL.obj -o CAGE.obj [--triangles N] [--margin M] [--resolution R] [--closing C]\n"
    "                                                make a tight cage: closed, manifold, no self-intersections,\n"
    "                                                at most N triangles (default 300), every model vertex inside\n"
    "                                                with clearance M x diagonal (default 0.01); deform also takes\n"
    "                                                --autocage N [--autocage-output CAGE.obj] instead of CAGE.obj\n"
    "  cagedeform devices                            list OpenCL devices\n"
    "  cagedeform warm                               build every OpenCL kernel once, so that PoCL's kernel\n"
    "                                                cache holds them (make demo and make install run it)\n"
    "  cagedeform animate SCENE.json [--frames A:B] [-o DIR] [--autocage N]\n"
    "                                                keyframed handles -> PC2 point caches and OBJ sequences\n"
    "                                                (scene format: docs/formats.md)\n"
    "  cagedeform render SCENE.json [--frame F] [--cage] -o OUT.png\n"
    "  cagedeform render MESH.obj [CAGE.obj] -o OUT.png\n"
    "                                                preview picture (PNG): shaded model, cage as wireframe\n"
    "  cagedeform pc2-merge OUT.pc2 PART.pc2...      join the point caches of consecutive frame ranges\n"
    "  cagedeform pc2-info FILE.pc2...               print point cache headers\n"
    "\n"
    "options:\n"
    "  -o, --output PATH        output file (directory for demo; for animate the directory that relative\n"
    "                           output paths start from, default the scene's directory)\n"
    "  --backend opencl|reference   OpenCL kernels (default) or the double-precision C reference\n"
    "  --precision single|double    weights in float (default) or double (OpenCL needs cl_khr_fp64)\n"
    "  --device N|list          OpenCL device number from 'devices' (default: first CPU device);\n"
    "                           --device list (or --list-devices) lists them\n"
    "  --weld                   merge cage vertices with identical coordinates before checking\n"
    "  --memory-limit SIZE      bytes the weights may take (e.g. 1.5G, 800M; default: the available memory);\n"
    "                           deform, animate and render stream past it: the weights are computed tile by\n"
    "                           tile and never held whole (the run says which path it took and why)\n"
    "  --streaming              stream even when the dense weights would fit\n"
    "  -q, --quiet              no progress or timing notes (warnings and errors still shown)\n"
    "  --timings                after the one-line timing summary (bind rate, set-up: read, checks, device,\n"
    "                           kernels cached or built, outside test; write; total), the full breakdown\n"
    "                           (also with CAGEDEFORM_VERBOSE set)\n"
    "  cage solver (cage, deform --handles):\n"
    "  --method laplacian|arap  Laplacian least squares (default) or as-rigid-as-possible\n"
    "  --laplacian uniform|cotan    Laplacian weights (default uniform)\n"
    "  --weight W               handle weight of the penalty form (default 1)\n"
    "  --exact                  meet the handles exactly (eliminate them)\n"
    "  --iterations N           ARAP iterations at most (default 10)\n"
    "  --tolerance T            ARAP stops when the relative change is below T (default 1e-6)\n"
    "\n"
    "  animate:\n"
    "  --frames A:B             only frames A to B (inclusive; scene frame numbers), e.g. one machine's share\n"
    "  --evaluation auto|direct|affine   model positions per frame by the weights (cd_evaluate_batch) or by\n"
    "                           the precomputed affine response (laplacian solver only); auto: the cheaper\n"
    "  --threads N              writer threads (default: CPUs when writing OBJ files, else 1)\n"
    "  render:\n"
    "  --frame F                scene frame to draw (default the first)\n"
    "  --cage                   draw the deformed cage as a wireframe, handles in red\n"
    "  --size WxH               picture size in pixels (default 480x360)\n"
    "  --view AZ,EL             viewing direction in degrees (default 30,20; 0,0 looks along -z, y up)\n"
    "\n"
    "HANDLES.txt: one handle a line, 'INDEX X Y Z' (0-based cage vertex, target); '#' starts a comment.\n"
    "exit codes: 0 ok, 2 usage, 3 bad input, 4 resource (file, memory, OpenCL device), 5 internal,\n"
    "            6 cancelled.\n";

static int run(int argc, char **argv);

int main(int argc, char **argv)
{
    cli_process_init(argv);
    int code = run(argc, argv);
    /* what a command printed must have reached its reader (pc2-info > /dev/full, a closed stdout) */
    errno = 0;
    if (fflush(stdout) != 0 || ferror(stdout)) {
        fprintf(stderr, "%s: cannot write the standard output: %s\n", cli_program, strerror(errno ? errno : EIO));
        if (code == EXIT_OK) code = EXIT_RESOURCE;
    }
    cli_process_done();
    return code;
}

static int run(int argc, char **argv)
{
    if (argc < 2 || !strcmp(argv[1], "-h") || !strcmp(argv[1], "--help") || !strcmp(argv[1], "help")) {
        printf(help, cd_version());
        return argc < 2 ? EXIT_USAGE : EXIT_OK;
    }
    if (!strcmp(argv[1], "--version")) {
        printf("cagedeform %s\n", cd_version());
        return EXIT_OK;
    }
    for (int i = 2; i < argc; i++)
        if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            printf(help, cd_version());
            return EXIT_OK;
        }
    for (int i = 2; i < argc; i++)
        if (!strcmp(argv[i], "--list-devices") ||
            (!strcmp(argv[i], "--device") && i + 1 < argc && !strcmp(argv[i + 1], "list")))
            return cmd_devices(0, NULL);
    const char *cmd = argv[1];
    argc -= 2;
    argv += 2;
    if (!strcmp(cmd, "bind")) return cmd_bind(argc, argv);
    if (!strcmp(cmd, "apply")) return cmd_apply(argc, argv);
    if (!strcmp(cmd, "deform")) return cmd_deform(argc, argv);
    if (!strcmp(cmd, "cage")) return cmd_cage(argc, argv);
    if (!strcmp(cmd, "check")) return cmd_check(argc, argv);
    if (!strcmp(cmd, "autocage")) return cmd_autocage(argc, argv);
    if (!strcmp(cmd, "devices")) return cmd_devices(argc, argv);
    if (!strcmp(cmd, "demo")) return cmd_demo(argc, argv);
    if (!strcmp(cmd, "warm")) return cmd_warm(argc, argv);
    if (!strcmp(cmd, "animate")) return cmd_animate(argc, argv);
    if (!strcmp(cmd, "render")) return cmd_render(argc, argv);
    if (!strcmp(cmd, "pc2-merge")) return cmd_pc2_merge(argc, argv);
    if (!strcmp(cmd, "pc2-info")) return cmd_pc2_info(argc, argv);
    return cli_usage_error("unknown command '%s'", cmd);
}
