/* `cagedeform autocage` and the --autocage option of other commands. */
#ifndef CD_CLI_AUTOCAGE_H
#define CD_CLI_AUTOCAGE_H
#include "common.h"

typedef struct cli_autocage_args {
    cd_autocage_options options;
    int autocage;            /* --autocage N given (then options.max_triangles = N) */
    const char *cage_output; /* --autocage-output PATH: also write the generated cage */
} cli_autocage_args;

/* Takes --triangles N, --margin M, --resolution R, --closing C and, if
 * allow_autocage, --autocage N and --autocage-output PATH out of argv (in
 * place, *argc updated).  Returns -1 on a usage error (already printed). */
int cli_autocage_take_options(int *argc, char **argv, cli_autocage_args *a, int allow_autocage);

/* Makes a cage for the model (as if loaded from a file: no weld map) and
 * prints a one-line summary unless quiet.  Writes it to a->cage_output if set. */
cd_status cli_autocage_make(cd_context *ctx, const cli_options *o, const cd_mesh *model, const char *model_path,
                            const cli_autocage_args *a, cli_mesh *out);

int cmd_autocage(int argc, char **argv);
#endif
