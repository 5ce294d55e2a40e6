/* The timing line and table of bind, deform and apply (see timings.h). */
#include "timings.h"
#include <stdlib.h>
#include <string.h>

void cli_timings_start(cli_timings *t)
{
    *t = (cli_timings){0};
    t->start = cli_now();
    t->bind.struct_size = sizeof t->bind;
}

double cli_lap(double *mark)
{
    double now = cli_now(), d = now - *mark;
    *mark = now;
    return d;
}

const char *cli_kernel_cache_name(cd_kernel_cache c)
{
    switch (c) {
    case CD_KERNELS_CACHED: return "cached";
    case CD_KERNELS_BUILT: return "built";
    case CD_KERNELS_UNKNOWN: return "built or cached";
    default: return "none";
    }
}

typedef struct {
    double setup, other, total;
} sums;

static sums add_up(const cli_timings *t)
{
    sums s;
    s.total = cli_now() - t->start;
    const double measured = t->read + t->autocage + t->checks + t->solve + t->device + t->bind.device +
                            t->bind.kernels + t->outside;
    const double rest = t->bind.bind + t->interpolation + t->write;
    s.other = s.total - measured - rest; /* what no phase measured: allocations, messages */
    if (s.other < 0) s.other = 0;
    s.setup = measured + s.other;
    return s;
}

static void summary(const cli_options *o, const cli_timings *t, sums s)
{
    char bind[128] = "";
    if (t->has_bind)
        snprintf(bind, sizeof bind, "bind %.3f s (%.1f M pairs/s); ", t->bind.bind,
                 t->bind.bind > 0 ? (double)t->bind.pairs / t->bind.bind / 1e6 : 0.0);
    char solve[80] = "", interp[80] = "";
    if (t->autocage > 0) snprintf(solve, sizeof solve, ", autocage %.3f", t->autocage);
    if (t->solve > 0) snprintf(solve + strlen(solve), sizeof solve - strlen(solve), ", cage solve %.3f", t->solve);
    if (t->has_interpolation)
        snprintf(interp, sizeof interp, "; interpolation %.3f s%s", t->interpolation,
                 t->interpolation_builds ? " (with the kernel build)" : "");
    char parts[256];
    if (t->has_bind)
        snprintf(parts, sizeof parts, "read %.3f, checks %.3f%s, device %.3f, kernels %.3f (%s), outside test %.3f",
                 t->read, t->checks, solve, t->bind.device + t->device, t->bind.kernels,
                 cli_kernel_cache_name(t->bind.kernel_cache), t->outside);
    else snprintf(parts, sizeof parts, "read %.3f, checks %.3f%s, device %.3f", t->read, t->checks, solve, t->device);
    cli_note(o, "%sset-up %.3f s: %s, other %.3f%s; write %.3f s; total %.3f s\n", bind, s.setup, parts, s.other,
             interp, t->write, s.total);
}

static void table(const cli_options *o, const cli_timings *t, sums s)
{
    const cd_bind_timings *b = &t->bind;
    cli_note(o, "timings (seconds):\n  %-15s %8.3f  wall time of the command\n", "total", s.total);
    if (t->has_bind) {
        cli_note(o, "  %-15s %8.3f  %.1f M pairs/s over %lld pairs (%lld points x %d cage triangles)\n", "bind",
                 b->bind, b->bind > 0 ? (double)b->pairs / b->bind / 1e6 : 0.0, (long long)b->pairs,
                 (long long)t->points, t->points ? (int)(b->pairs / t->points) : 0);
        cli_note(o, "    %-13s %8.3f  input checks, copies of points and cage, cage geometry\n", "prepare", b->prepare);
        cli_note(o, "    %-13s %8.3f  mean value coordinates of all pairs (%s)\n", "kernel", b->kernel,
                 o->ctx.backend == CD_BACKEND_REFERENCE ? "reference backend, double precision"
                                                        : "OpenCL; single precision on a CPU device: host kernel");
        cli_note(o, "    %-13s %8.3f  careful host path: %lld pairs (%.2f%%) in double/quad precision\n", "careful",
                 b->careful, (long long)b->careful_pairs,
                 b->pairs ? 100.0 * (double)b->careful_pairs / (double)b->pairs : 0.0);
        cli_note(o, "    %-13s %8.3f  normalisation; %lld points recomputed whole\n", "normalize", b->normalize,
                 (long long)b->recomputed_points);
    }
    cli_note(o, "  %-15s %8.3f\n", "set-up", s.setup);
    cli_note(o, "    %-13s %8.3f  reading the input files\n", "read", t->read);
    cli_note(o, "    %-13s %8.3f  cage checks: topology, geometry, orientation\n", "checks", t->checks);
    if (t->autocage > 0) cli_note(o, "    %-13s %8.3f  making the cage from the model\n", "autocage", t->autocage);
    if (t->solve > 0) cli_note(o, "    %-13s %8.3f  cage solve from the handles\n", "cage solve", t->solve);
    cli_note(o, "    %-13s %8.3f  OpenCL platform, device, context and queue\n", "device", b->device + t->device);
    if (t->has_bind) {
        cli_note(o, "    %-13s %8.3f  %s: kernel build and first run on one tile%s\n", "kernels", b->kernels,
                 cli_kernel_cache_name(b->kernel_cache),
                 b->kernel_cache == CD_KERNELS_BUILT    ? " (PoCL compiled them: its cache was cold)"
                 : b->kernel_cache == CD_KERNELS_CACHED ? " (from PoCL's kernel cache)"
                                                        : "");
        cli_note(o,
                 "    %-13s %8.3f  %lld of %lld points outside the cage (winding numbers for %lld points, the "
                 "bind's weight sums told the side of the others)\n",
                 "outside test", t->outside, (long long)t->outside_count, (long long)t->points,
                 (long long)t->outside_winding);
    }
    cli_note(o, "    %-13s %8.3f  not measured apart (allocations, messages)\n", "other", s.other);
    if (t->has_interpolation)
        cli_note(o, "  %-15s %8.3f  deformed positions%s\n", "interpolation", t->interpolation,
                 t->interpolation_builds ? ", with the kernel build (first kernel use of the process)" : "");
    cli_note(o, "  %-15s %8.3f  writing the output\n", "write", t->write);
}

void cli_timings_report(const cli_options *o, const cli_timings *t)
{
    sums s = add_up(t);
    summary(o, t, s);
    if (o->timings || getenv("CAGEDEFORM_VERBOSE")) table(o, t, s);
}
