/* What a command spent its time on, printed as one line (or, with
 * --timings or CAGEDEFORM_VERBOSE, a table): every figure names the work
 * it measured, and a rate is computed over the work it names. */
#ifndef CD_CLI_TIMINGS_H
#define CD_CLI_TIMINGS_H
#include "common.h"

typedef struct cli_timings {
    double start;         /* cli_now() when the command started */
    double read;          /* reading the input files */
    double checks;        /* cage checks (topology, geometry; welding) */
    double autocage;      /* making the cage from the model (deform --autocage) */
    double solve;         /* cage solve from handles */
    double device;        /* OpenCL set-up outside a bind (apply) */
    double outside;       /* the outside-the-cage test */
    double interpolation; /* cd_evaluate */
    double write;         /* writing the output */
    int has_bind, has_interpolation;
    int interpolation_builds; /* the interpolation is the context's first kernel use (apply) */
    cd_bind_timings bind;     /* the library's breakdown of the bind */
    int64_t points;           /* model points */
    int64_t outside_count;    /* points found outside */
    int64_t outside_winding;  /* points the outside test gave a winding number */
} cli_timings;

void cli_timings_start(cli_timings *t);
/* Seconds since *mark, and moves the mark to now. */
double cli_lap(double *mark);
/* Prints the summary line (stderr, unless --quiet); the table as well with
 * --timings or CAGEDEFORM_VERBOSE. */
void cli_timings_report(const cli_options *o, const cli_timings *t);
const char *cli_kernel_cache_name(cd_kernel_cache c);
#endif
