/* Output files that appear whole or not at all: written to a temporary
 * name in the same directory, renamed on success, removed on failure.
 * A target that exists and is not a regular file (a device such as
 * /dev/stdout or /dev/full, a FIFO) is written directly. */
#ifndef CD_ATOMIC_FILE_H
#define CD_ATOMIC_FILE_H
#include "internal.h"
#include <stdio.h>
#include <stdint.h>

typedef struct cd_atomic_file {
    FILE *file;
    char *temp_path;   /* NULL when writing directly */
    char *target;      /* what the temporary is renamed onto (see cd_output_target) */
    const char *path;
} cd_atomic_file;

cd_status cd_atomic_open(cd_context *ctx, const char *path, cd_atomic_file *af);

/* Where an output goes, by one rule for every writer (README "Output
 * files"): a symbolic link is written through (its final target is
 * replaced, the link stays; a link to nothing is refused); a character
 * device or a FIFO is written in place (*direct = 1); a directory, block
 * device or socket is refused.  *target (malloc'd) is the path to replace
 * or to open.  CD_OK, or CD_ERR_IO with a message naming path. */
cd_status cd_output_target(cd_context *ctx, const char *path, char **target, int *direct);
/* Creates a temporary next to target, named so that it fits NAME_MAX (the
 * file name is shortened before ".tmp.XXXXXX" where needed), mode 0666 less
 * the umask.  Returns the descriptor and *temp (malloc'd), or -1 with errno. */
int cd_temp_create(const char *target, char **temp);
/* Closes (checking every error), then renames; on failure removes the
 * temporary and returns CD_ERR_IO naming the path. */
cd_status cd_atomic_commit(cd_context *ctx, cd_atomic_file *af, int write_failed, int saved_errno);
void cd_atomic_abort(cd_atomic_file *af);
/* The process umask, read without changing it (umask() is racy with threads). */
#include <sys/types.h>
mode_t cd_process_umask(void);
#endif
