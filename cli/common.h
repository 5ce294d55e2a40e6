/* Shared pieces of the command-line front end. */
#ifndef CD_CLI_COMMON_H
#define CD_CLI_COMMON_H
#include "cagedeform.h"
#include <signal.h>
#include <stdio.h>

/* The command line's one pi (it uses only the public API, so not the library's CD_PI). */
#define CLI_PI 3.14159265358979323846

/* Values in a deformed cage of binding b: the length of cage arrays the CLI
 * sizes from the binding (after cd_binding_check_cage). */
#define CAGE_LEN(b) (3 * (size_t)cd_binding_cage_vertex_count(b))
/* the same for solver targets and mesh positions */
#define TARGETS_LEN(s) (3 * (size_t)cd_solver_handle_count(s))
#define MESH_LEN(m) (3 * (size_t)cd_mesh_vertex_count(m))

/* Exit codes (docs/cli.md "Exit codes"). */
enum {
    EXIT_OK = 0,
    EXIT_USAGE = 2,    /* bad command line */
    EXIT_INPUT = 3,    /* bad input file or data */
    EXIT_RESOURCE = 4, /* I/O, memory, OpenCL device */
    EXIT_INTERNAL = 5, /* a bug */
    EXIT_CANCELLED = 6
};

typedef struct cli_options {
    const char *output;
    const char *model_path;   /* apply --model */
    const char *handles_path; /* deform --handles */
    cd_context_options ctx;
    cd_solver_options solver;
    int quiet;
    int timings; /* --timings: the full breakdown */
    int weld;
    int list_devices;
    int streaming; /* --streaming: never the dense weight matrix */
    /* set by a signal handler: the library's next progress report cancels
     * its work (the command then removes its temporary and exits 6) */
    volatile sig_atomic_t *interrupted;
} cli_options;

extern const char *cli_program;

int cli_exit_code(cd_status st);
/* Prints "cagedeform: <message>" and returns the exit code for st. */
int cli_report(cd_context *ctx, cd_status st, const char *what);
int cli_usage_error(const char *fmt, ...);
void cli_note(const cli_options *o, const char *fmt, ...);
double cli_now(void);
/* Holds SIGINT/SIGTERM/SIGHUP while an output file is written (a few
 * seconds at most), so an interrupt cannot leave a temporary behind: the
 * first signal is recorded and takes effect (raised again) when
 * cli_release_signals restores the previous handlers; a second one in
 * between ends the process at once. */
void cli_hold_signals(void);
void cli_release_signals(void);
/* For work too long to hold signals over: SIGINT/SIGTERM/SIGHUP set
 * o->interrupted, so that the library's next progress report cancels it
 * (its output's temporary is removed); a second signal ends the process at
 * once.  cli_release_interrupts restores the handlers (old: 3 entries). */
void cli_catch_interrupts(cli_options *o, struct sigaction *old);
void cli_release_interrupts(const struct sigaction *old);

/* Parses common options out of argv (in place); positional arguments are
 * compacted to the front.  Returns -1 on a usage error (already printed). */
int cli_parse(int argc, char **argv, cli_options *o, int *npos);
/* A byte count with an optional binary unit: 2000000, 800M, 1.5G, 2GiB. */
int cli_parse_size(const char *s, uint64_t *out);
cd_status cli_context(cli_options *o, cd_context **ctx);

/* Loads an OBJ as a cage (welding coincident vertices with --weld). */
typedef struct cli_mesh {
    cd_mesh *mesh;
    double *vertices;   /* after welding (owned) */
    int32_t *triangles; /* after welding (owned) */
    int32_t vertex_count, triangle_count;
    int32_t *weld_map; /* original vertex -> welded vertex, NULL if not welded */
    int32_t original_vertex_count;
} cli_mesh;
cd_status cli_load_cage_mesh(cd_context *ctx, const char *path, int weld, const cli_mesh *weld_like, cli_mesh *out);
void cli_mesh_free(cli_mesh *m);
/* The command line's hint after a failed cage check ("" if none): --weld for an open cage. */
const char *cli_cage_hint(cd_context *ctx, int welded);
cd_status cli_make_cage(cd_context *ctx, const cli_options *o, const char *path, const cli_mesh *m, cd_cage **cage);
/* Binds the model's vertices, reporting outside points and a timing line
 * for the bind. */
cd_status cli_bind_model(cd_context *ctx, const cli_options *o, const cd_cage *cage, const cd_mesh *model,
                         const char *model_path, cd_binding **out);
/* The same, recording the bind's and the outside test's timings in *t for
 * the command's own timing line (cli_timings_report; nothing printed). */
struct cli_timings;
cd_status cli_bind_model_timed(cd_context *ctx, const cli_options *o, const cd_cage *cage, const cd_mesh *model,
                               const char *model_path, cd_binding **out, struct cli_timings *t);

/* Index of the first non-finite value of v[0..n), or -1: results that
 * overflow (float on the OpenCL backend, float in PC2 caches) are bad
 * input, never inf in an output. */
int64_t cli_first_nonfinite(const double *v, size_t n);
int64_t cli_first_nonfinite_float(const float *v, size_t n);

int cmd_bind(int argc, char **argv);
int cmd_apply(int argc, char **argv);
int cmd_deform(int argc, char **argv);
int cmd_cage(int argc, char **argv);
int cmd_devices(int argc, char **argv);
int cmd_demo(int argc, char **argv);
int cmd_check(int argc, char **argv);
int cmd_warm(int argc, char **argv);
#endif
