/* Output files that appear whole or not at all: written to a temporary
 * name in the same directory, renamed on success, removed on failure.
 * A target that exists and is not a regular file (a device such as
 * /dev/stdout or /dev/full, a FIFO) is written directly. */
#ifndef CD_ATOMIC_FILE_H
#define CD_ATOMIC_FILE_H
#include "internal.h"
#include "core/output_path.h"
#include <stdio.h>
#include <stdint.h>

typedef struct cd_atomic_file {
    FILE *file;
    char *temp_path; /* NULL when writing directly */
    char *target;    /* what the temporary is renamed onto (see cd_output_target) */
    const char *path;
} cd_atomic_file;

cd_status cd_atomic_open(cd_context *ctx, const char *path, cd_atomic_file *af);

/* cd_output_path_resolve (output_path.h: the one rule for every writer)
 * with its message in ctx: CD_OK, or CD_ERR_IO / CD_ERR_MEMORY naming path. */
cd_status cd_output_target(cd_context *ctx, const char *path, char **target, int *direct);
/* Closes (checking every error), then renames; on failure removes the
 * temporary and returns CD_ERR_IO naming the path. */
cd_status cd_atomic_commit(cd_context *ctx, cd_atomic_file *af, int write_failed, int saved_errno);
void cd_atomic_abort(cd_atomic_file *af);
/* The process umask, read without changing it (umask() is racy with threads). */
#include <sys/types.h>
mode_t cd_process_umask(void);
#endif
