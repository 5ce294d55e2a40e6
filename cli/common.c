/* Command-line plumbing: options, context, messages, progress, cage loading. */
#include "common.h"
#include "outputs.h"
#include <errno.h>
#include <limits.h>
#include "timings.h"
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <unistd.h>

const char *cli_program = "cagedeform";

int cli_exit_code(cd_status st)
{
    switch (st) {
    case CD_OK: return EXIT_OK;
    case CD_ERR_ARGUMENT: return EXIT_USAGE;
    case CD_ERR_INPUT:
    case CD_ERR_SOLVER: return EXIT_INPUT;
    case CD_ERR_IO:
    case CD_ERR_MEMORY:
    case CD_ERR_DEVICE: return EXIT_RESOURCE;
    case CD_ERR_CANCELLED: return EXIT_CANCELLED;
    default: return EXIT_INTERNAL;
    }
}

int cli_report(cd_context *ctx, cd_status st, const char *what)
{
    const char *msg = ctx ? cd_last_error(ctx) : "";
    if (what) fprintf(stderr, "%s: %s: %s\n", cli_program, what, msg[0] ? msg : cd_status_name(st));
    else fprintf(stderr, "%s: %s\n", cli_program, msg[0] ? msg : cd_status_name(st));
    return cli_exit_code(st);
}

int cli_usage_error(const char *fmt, ...)
{
    va_list ap;
    fprintf(stderr, "%s: ", cli_program);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fprintf(stderr, "\n(run '%s --help' for usage)\n", cli_program);
    return EXIT_USAGE;
}

void cli_note(const cli_options *o, const char *fmt, ...)
{
    if (o && o->quiet) return;
    va_list ap;
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
}

double cli_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static const int caught_signals[3] = {SIGINT, SIGTERM, SIGHUP};

/* A handler for the process, not a blocked mask: a mask is the calling
 * thread's, and PoCL's, OpenBLAS's and the pool's threads, started before,
 * took the signal and its default action, leaving the temporary behind. */
static volatile sig_atomic_t held_signal;
static struct sigaction held_previous[3];
static void on_held_signal(int sig)
{
    if (!held_signal) held_signal = sig;
}

/* handler for SIGINT, SIGTERM and SIGHUP, once: a second signal has the default action */
static void catch_once(void (*handler)(int), struct sigaction *old)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = handler;
    sa.sa_flags = SA_RESTART | SA_RESETHAND;
    sigemptyset(&sa.sa_mask);
    for (int i = 0; i < 3; i++) sigaction(caught_signals[i], &sa, &old[i]);
}

void cli_hold_signals(void)
{
    held_signal = 0;
    catch_once(on_held_signal, held_previous);
}

void cli_release_signals(void)
{
    for (int i = 0; i < 3; i++) sigaction(caught_signals[i], &held_previous[i], NULL);
    if (held_signal) raise(held_signal);
}

static volatile sig_atomic_t interrupt_caught;
static void on_interrupt(int sig)
{
    (void)sig;
    interrupt_caught = 1;
}

void cli_catch_interrupts(cli_options *o, struct sigaction *old)
{
    interrupt_caught = 0;
    o->interrupted = &interrupt_caught;
    catch_once(on_interrupt, old);
}

void cli_release_interrupts(const struct sigaction *old)
{
    for (int i = 0; i < 3; i++) sigaction(caught_signals[i], &old[i], NULL);
}

typedef struct {
    double start, last;
    int shown;
} progress_state;
static progress_state progress;

/* Shown on a terminal only, and only once the work has taken a second;
 * returns 1 (cancel) once an interrupt was caught. */
static int show_progress(void *user, const char *what, double fraction)
{
    const cli_options *o = user;
    if (o->interrupted && *o->interrupted) return 1;
    if (o->quiet || !isatty(2)) return 0;
    double t = cli_now();
    if (fraction <= 0 || progress.start == 0) {
        progress.start = t;
        progress.last = 0;
        progress.shown = 0;
    }
    if (t - progress.start < 1.0) return 0;
    if (fraction < 1 && t - progress.last < 0.2) return 0;
    progress.last = t;
    double elapsed = t - progress.start;
    double left = fraction > 0 ? elapsed * (1 - fraction) / fraction : 0;
    fprintf(stderr, "\r%s: %5.1f%%  %.1f s elapsed, %.1f s left   ", what, 100 * fraction, elapsed, left);
    progress.shown = 1;
    if (fraction >= 1) {
        fprintf(stderr, "\n");
        progress.start = 0;
        progress.shown = 0;
    }
    return 0;
}

static void show_log(void *user, cd_log_level level, const char *msg)
{
    const cli_options *o = user;
    if (level == CD_LOG_WARNING) fprintf(stderr, "%s: warning: %s\n", cli_program, msg);
    else if (o && !o->quiet && getenv("CAGEDEFORM_VERBOSE")) fprintf(stderr, "%s: %s\n", cli_program, msg);
}

static int parse_double(const char *s, double *out)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end || !isfinite(v)) return 0;
    *out = v;
    return 1;
}

int cli_parse_size(const char *s, uint64_t *out)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || !isfinite(v) || v <= 0) return 0;
    double unit = 1;
    switch (*end) {
    case 'k':
    case 'K':
        unit = 1024.0;
        end++;
        break;
    case 'm':
    case 'M':
        unit = 1048576.0;
        end++;
        break;
    case 'g':
    case 'G':
        unit = 1073741824.0;
        end++;
        break;
    case 't':
    case 'T':
        unit = 1099511627776.0;
        end++;
        break;
    default: break;
    }
    if (unit > 1 && *end == 'i') end++;
    if (*end == 'B' || *end == 'b') end++;
    if (*end || v * unit >= 1.8e19 || v * unit < 1) return 0;
    *out = (uint64_t)(v * unit);
    return 1;
}

static int parse_int(const char *s, int *out)
{
    char *end;
    long v = strtol(s, &end, 10);
    if (end == s || *end || v < -1 || v > 1000000) return 0;
    *out = (int)v;
    return 1;
}

int cli_parse(int argc, char **argv, cli_options *o, int *npos)
{
    memset(o, 0, sizeof *o);
    cd_context_options_init(&o->ctx);
    cd_solver_options_init(&o->solver);
    int n = 0;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        const char *val = i + 1 < argc ? argv[i + 1] : NULL;
#define NEED_VALUE()                                       \
    do {                                                   \
        if (!val) {                                        \
            cli_usage_error("option %s needs a value", a); \
            return -1;                                     \
        }                                                  \
        i++;                                               \
    } while (0)
        if (!strcmp(a, "-o") || !strcmp(a, "--output")) {
            NEED_VALUE();
            o->output = val;
        } else if (!strcmp(a, "--model")) {
            NEED_VALUE();
            o->model_path = val;
        } else if (!strcmp(a, "--handles")) {
            NEED_VALUE();
            o->handles_path = val;
        } else if (!strcmp(a, "--quiet") || !strcmp(a, "-q")) o->quiet = 1;
        else if (!strcmp(a, "--timings")) o->timings = 1;
        else if (!strcmp(a, "--weld")) o->weld = 1;
        else if (!strcmp(a, "--streaming")) o->streaming = 1;
        else if (!strcmp(a, "--memory-limit")) {
            NEED_VALUE();
            uint64_t bytes;
            if (!cli_parse_size(val, &bytes)) {
                cli_usage_error("--memory-limit needs a size such as 1.5G, 800M or 2000000000, not '%s'", val);
                return -1;
            }
            o->ctx.memory_limit = (size_t)bytes;
        } else if (!strcmp(a, "--list-devices")) o->list_devices = 1;
        else if (!strcmp(a, "--backend")) {
            NEED_VALUE();
            if (!strcmp(val, "opencl")) o->ctx.backend = CD_BACKEND_OPENCL;
            else if (!strcmp(val, "reference")) o->ctx.backend = CD_BACKEND_REFERENCE;
            else {
                cli_usage_error("--backend must be opencl or reference, not '%s'", val);
                return -1;
            }
        } else if (!strcmp(a, "--precision")) {
            NEED_VALUE();
            if (!strcmp(val, "single") || !strcmp(val, "float")) o->ctx.precision = CD_PRECISION_SINGLE;
            else if (!strcmp(val, "double")) o->ctx.precision = CD_PRECISION_DOUBLE;
            else {
                cli_usage_error("--precision must be single or double, not '%s'", val);
                return -1;
            }
        } else if (!strcmp(a, "--device")) {
            NEED_VALUE();
            if (!strcmp(val, "list")) o->list_devices = 1;
            else if (!parse_int(val, &o->ctx.device_index)) {
                cli_usage_error("--device needs a device number (see --device list), not '%s'", val);
                return -1;
            }
        } else if (!strcmp(a, "--weight")) {
            NEED_VALUE();
            if (!parse_double(val, &o->solver.weight) || o->solver.weight <= 0) {
                cli_usage_error("--weight needs a positive number, not '%s'", val);
                return -1;
            }
        } else if (!strcmp(a, "--laplacian")) {
            NEED_VALUE();
            if (!strcmp(val, "uniform")) o->solver.laplacian = CD_LAPLACIAN_UNIFORM;
            else if (!strcmp(val, "cotan")) o->solver.laplacian = CD_LAPLACIAN_COTAN;
            else {
                cli_usage_error("--laplacian must be uniform or cotan, not '%s'", val);
                return -1;
            }
        } else if (!strcmp(a, "--method")) {
            NEED_VALUE();
            if (!strcmp(val, "laplacian")) o->solver.method = CD_METHOD_LAPLACIAN;
            else if (!strcmp(val, "arap")) o->solver.method = CD_METHOD_ARAP;
            else {
                cli_usage_error("--method must be laplacian or arap, not '%s'", val);
                return -1;
            }
        } else if (!strcmp(a, "--exact")) o->solver.exact = 1;
        else if (!strcmp(a, "--iterations")) {
            NEED_VALUE();
            if (!parse_int(val, &o->solver.arap_iterations) || o->solver.arap_iterations < 1) {
                cli_usage_error("--iterations needs a positive integer, not '%s'", val);
                return -1;
            }
        } else if (!strcmp(a, "--tolerance")) {
            NEED_VALUE();
            if (!parse_double(val, &o->solver.arap_tolerance) || o->solver.arap_tolerance < 0) {
                cli_usage_error("--tolerance needs a non-negative number, not '%s'", val);
                return -1;
            }
        } else if (a[0] == '-' && a[1]) {
            cli_usage_error("unknown option '%s'", a);
            return -1;
        } else argv[n++] = argv[i];
#undef NEED_VALUE
    }
    *npos = n;
    return 0;
}

cd_status cli_context(cli_options *o, cd_context **ctx)
{
    o->ctx.log = show_log;
    o->ctx.log_user = o;
    o->ctx.progress = show_progress;
    o->ctx.progress_user = o;
    char err[512];
    cd_status st = cd_context_create(&o->ctx, ctx, err, sizeof err);
    if (st != CD_OK) fprintf(stderr, "%s: %s\n", cli_program, err);
    return st;
}

void cli_mesh_free(cli_mesh *m)
{
    if (!m) return;
    cd_mesh_destroy(m->mesh);
    free(m->vertices);
    free(m->triangles);
    free(m->weld_map);
    memset(m, 0, sizeof *m);
}

typedef struct {
    double p[3];
    int32_t index;
} keyed_vertex;

static int cmp_vertex(const void *a, const void *b)
{
    const keyed_vertex *x = a, *y = b;
    for (int j = 0; j < 3; j++)
        if (x->p[j] != y->p[j]) return x->p[j] < y->p[j] ? -1 : 1;
    return x->index < y->index ? -1 : x->index > y->index;
}

cd_status cli_load_cage_mesh(cd_context *ctx, const char *path, int weld, const cli_mesh *like, cli_mesh *out)
{
    memset(out, 0, sizeof *out);
    cd_status st = cd_mesh_load_obj(ctx, path, &out->mesh);
    if (st != CD_OK) return st;
    int32_t nv = cd_mesh_vertex_count(out->mesh), nt = cd_mesh_triangle_count(out->mesh);
    const double *v = cd_mesh_vertices(out->mesh);
    const int32_t *t = cd_mesh_triangles(out->mesh);
    out->original_vertex_count = nv;
    out->vertices = malloc(sizeof(double) * 3 * (size_t)(nv ? nv : 1));
    out->triangles = malloc(sizeof(int32_t) * 3 * (size_t)(nt ? nt : 1));
    if (!out->vertices || !out->triangles) {
        cli_mesh_free(out);
        return CD_ERR_MEMORY;
    }
    if (!weld && !(like && like->weld_map)) {
        memcpy(out->vertices, v, sizeof(double) * 3 * (size_t)nv);
        memcpy(out->triangles, t, sizeof(int32_t) * 3 * (size_t)nt);
        out->vertex_count = nv;
        out->triangle_count = nt;
        return CD_OK;
    }
    out->weld_map = malloc(sizeof(int32_t) * (size_t)(nv ? nv : 1));
    if (!out->weld_map) {
        cli_mesh_free(out);
        return CD_ERR_MEMORY;
    }
    int32_t nw = 0;
    if (like && like->weld_map) {
        /* a deformed cage follows the rest cage's welding, vertex for vertex */
        if (nv != like->original_vertex_count) {
            out->vertex_count = nv; /* the topology check reports the mismatch */
            memcpy(out->vertices, v, sizeof(double) * 3 * (size_t)nv);
            memcpy(out->triangles, t, sizeof(int32_t) * 3 * (size_t)nt);
            out->triangle_count = nt;
            free(out->weld_map);
            out->weld_map = NULL;
            return CD_OK;
        }
        memcpy(out->weld_map, like->weld_map, sizeof(int32_t) * (size_t)nv);
        nw = like->vertex_count;
        for (int32_t i = 0; i < nv; i++) memcpy(out->vertices + 3 * out->weld_map[i], v + 3 * i, sizeof(double) * 3);
    } else {
        keyed_vertex *k = malloc(sizeof *k * (size_t)(nv ? nv : 1));
        if (!k) {
            cli_mesh_free(out);
            return CD_ERR_MEMORY;
        }
        for (int32_t i = 0; i < nv; i++) {
            memcpy(k[i].p, v + 3 * i, sizeof k[i].p);
            k[i].index = i;
        }
        qsort(k, (size_t)nv, sizeof *k, cmp_vertex);
        /* first, assign each group of identical positions its lowest index */
        int32_t *rep = malloc(sizeof(int32_t) * (size_t)(nv ? nv : 1));
        if (!rep) {
            free(k);
            cli_mesh_free(out);
            return CD_ERR_MEMORY;
        }
        for (int32_t i = 0; i < nv; i++) {
            int32_t first = i;
            while (first > 0 && !memcmp(k[first - 1].p, k[i].p, sizeof k[i].p)) first--;
            rep[k[i].index] = k[first].index;
        }
        for (int32_t i = 0; i < nv; i++) {
            if (rep[i] == i) {
                out->weld_map[i] = nw;
                memcpy(out->vertices + 3 * nw, v + 3 * i, sizeof(double) * 3);
                nw++;
            }
        }
        for (int32_t i = 0; i < nv; i++) out->weld_map[i] = out->weld_map[rep[i]];
        free(rep);
        free(k);
    }
    out->vertex_count = nw;
    int32_t kept = 0;
    for (int32_t f = 0; f < nt; f++) {
        int32_t a = out->weld_map[t[3 * f]], b = out->weld_map[t[3 * f + 1]], c = out->weld_map[t[3 * f + 2]];
        out->triangles[3 * kept] = a;
        out->triangles[3 * kept + 1] = b;
        out->triangles[3 * kept + 2] = c;
        kept++;
    }
    out->triangle_count = kept;
    return CD_OK;
}

const char *cli_cage_hint(cd_context *ctx, int welded)
{
    /* published cages are often closed only once coincident vertices are merged */
    if (!welded && strstr(cd_last_error(ctx), "the cage is not closed"))
        return " (if the cage has coincident duplicate vertices, weld them first: --weld)";
    return "";
}

cd_status cli_make_cage(cd_context *ctx, const cli_options *o, const char *path, const cli_mesh *m, cd_cage **cage)
{
    cd_cage_report rep = {.struct_size = sizeof rep};
    cd_status st = cd_cage_create(ctx, m->vertices, m->vertex_count, m->triangles, m->triangle_count, cage, &rep);
    if (st != CD_OK) {
        char msg[2300];
        snprintf(msg, sizeof msg, "%s: %s", path, cd_last_error(ctx));
        fprintf(stderr, "%s: cage %s%s\n", cli_program, msg, cli_cage_hint(ctx, o->weld));
        return st;
    }
    if (m->weld_map && m->vertex_count != m->original_vertex_count)
        cli_note(o, "cage %s: welded %d coincident vertices\n", path, m->original_vertex_count - m->vertex_count);
    if (rep.flipped) cli_note(o, "cage %s was oriented inward; flipped it\n", path);
    return CD_OK;
}

cd_status cli_bind_model_timed(cd_context *ctx, const cli_options *o, const cd_cage *cage, const cd_mesh *model,
                               const char *model_path, cd_binding **out, cli_timings *t)
{
    int32_t n = cd_mesh_vertex_count(model);
    const double *pts = cd_mesh_vertices(model);
    int64_t outside = 0;
    uint64_t bytes = cd_binding_bytes(n, cd_cage_vertex_count(cage), o->ctx.precision);
    cli_note(o, "binding %d vertices to %d cage vertices (%d triangles): %.1f MiB of weights\n", n,
             cd_cage_vertex_count(cage), cd_cage_triangle_count(cage), bytes / 1048576.0);
    cd_status st = cd_bind(ctx, cage, pts, n, out);
    if (st != CD_OK) return st;
    if (cd_binding_timings(ctx, *out, &t->bind) != CD_OK) return CD_ERR_INTERNAL;
    t->has_bind = 1;
    t->points = n;
    /* after the bind, so that a bind that cannot fit fails at once */
    double mark = cli_now();
    st = cd_binding_outside(ctx, *out, &outside, &t->outside_winding, NULL, 0);
    t->outside = cli_lap(&mark);
    if (st != CD_OK) {
        cd_binding_destroy(*out);
        *out = NULL;
        return st;
    }
    t->outside_count = outside;
    if (outside > 0)
        fprintf(stderr,
                "%s: warning: %lld of %d vertices of %s lie outside the cage; their coordinates are "
                "still defined (they follow the cage more loosely)\n",
                cli_program, (long long)outside, n, model_path);
    st = cd_binding_set_triangles(ctx, *out, cd_mesh_triangles(model), cd_mesh_triangle_count(model));
    if (st != CD_OK) {
        cd_binding_destroy(*out);
        *out = NULL;
    }
    return st;
}

int cli_check_command_files(const char *cmd, const char *const *inputs, const char *const *outputs)
{
    cli_paths p;
    cli_paths_init(&p);
    char err[8192];
    int code = 0;
    for (int i = 0; inputs && inputs[i] && !code; i += 2)
        if (inputs[i + 1] && cli_paths_input(&p, inputs[i], inputs[i + 1])) {
            snprintf(err, sizeof err, "out of memory");
            code = EXIT_RESOURCE;
        }
    for (int i = 0; outputs && outputs[i] && !code; i += 2)
        if (outputs[i + 1] && !outputs[i + 1][0]) {
            snprintf(err, sizeof err, "%s names no file (an empty path)", outputs[i]);
            code = EXIT_USAGE;
        } else if (outputs[i + 1] && cli_paths_output(&p, outputs[i], outputs[i + 1], INT_MIN, 1, err, sizeof err))
            code = EXIT_RESOURCE;
    if (!code && cli_paths_check(&p, err, sizeof err)) code = EXIT_USAGE;
    if (code) fprintf(stderr, "%s: %s: %s\n", cli_program, cmd, err);
    cli_paths_free(&p);
    return code;
}

int64_t cli_first_nonfinite(const double *v, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i])) return (int64_t)i;
    return -1;
}

int64_t cli_first_nonfinite_float(const float *v, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i])) return (int64_t)i;
    return -1;
}

cd_status cli_bind_model(cd_context *ctx, const cli_options *o, const cd_cage *cage, const cd_mesh *model,
                         const char *model_path, cd_binding **out)
{
    cli_timings t;
    cli_timings_start(&t);
    cd_status st = cli_bind_model_timed(ctx, o, cage, model, model_path, out, &t);
    if (st != CD_OK) return st;
    const cd_bind_timings *b = &t.bind;
    cli_note(o, "bind %.3f s (%.1f M pairs/s); set-up %.3f s: device %.3f, kernels %.3f (%s), outside test %.3f\n",
             b->bind, b->bind > 0 ? (double)b->pairs / b->bind / 1e6 : 0.0, b->device + b->kernels + t.outside,
             b->device, b->kernels, cli_kernel_cache_name(b->kernel_cache), t.outside);
    return CD_OK;
}
