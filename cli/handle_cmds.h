/* bind --handles and apply --handles (handle-space bindings). */
#ifndef CD_CLI_HANDLE_CMDS_H
#define CD_CLI_HANDLE_CMDS_H
#include "common.h"

/* Binds the model to o->handles_path's handles and saves the handle-space binding to o->output. */
int cli_bind_handles(cd_context *ctx, const cli_options *o, const cd_cage *cage, const cd_mesh *model,
                     const char *model_path);
/* Poses the handle-space binding at bind_path from o->handles_path's targets into o->output. */
int cli_apply_handles(cd_context *ctx, const cli_options *o, const char *bind_path);
/* What the bind file holds (message printed on failure); returns an exit code. */
int cli_bind_kind(cd_context *ctx, const char *path, cd_bind_kind *kind);
#endif
