/* Choosing between the dense weight matrix and streamed evaluation, and the
 * streamed `deform`. */
#ifndef CD_CLI_STREAMED_H
#define CD_CLI_STREAMED_H
#include "common.h"

/* 1 if `cmd` should stream (--streaming, or dense_bytes above the context's
 * memory limit), 0 for the dense path; says which, and why, in one line. */
int cli_use_streaming(const cli_options *o, cd_context *ctx, const char *cmd, uint64_t dense_bytes);

/* Streamed positions (double) of the model for one deformed cage into pos
 * (vertex count x 3), with the outside-the-cage warning of a dense bind. */
cd_status cli_stream_deform(cd_context *ctx, const cli_options *o, const cd_cage *cage, const cd_mesh *model,
                            const char *model_path, const double *deformed, double *pos);
#endif
