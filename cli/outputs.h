/* Output files of the command line, checked before anything is written
 * (docs/cli.md, "Robustness"):
 *  - every output is resolved and compared with every other output and with
 *    every input by file identity (device and inode; for a file that does
 *    not exist yet, the resolved folder plus the name), so that no spelling
 *    (o/./m.pc2, o//m.pc2, a symbolic link, a hard link) and no frame
 *    pattern lets one output replace another or an input;
 *  - one rule for where an output goes, the library's own
 *    (src/core/output_path.h, linked into the command line): a symbolic
 *    link is written through (its target is replaced, the link stays; a
 *    link to nothing is refused), a character device or a FIFO is written
 *    in place, a directory, block device or socket is refused.  Character devices may be named more than once
 *    (/dev/null for every output).
 * The writers in cli/ (PC2, PNG) use cd_output_path_resolve and
 * cd_temp_create from there, as the library's writers do. */
#ifndef CD_CLI_OUTPUTS_H
#define CD_CLI_OUTPUTS_H
#include <stddef.h>
#include <sys/types.h>

typedef struct cli_path_entry {
    const char *label; /* "the cage", "-o", "outputs.obj" (not owned) */
    char *path;        /* as spelled (owned) */
    int frame;         /* the frame a pattern was expanded for, or INT_MIN */
    int output;
    int stream; /* a character device: may repeat */
    int exists;
    dev_t dev;
    ino_t ino;
    char *resolved; /* where it does not exist yet (owned) */
} cli_path_entry;

typedef struct cli_paths {
    cli_path_entry *e;
    size_t count, cap;
    char *dir_cache, *dir_resolved; /* the last folder resolved */
} cli_paths;

void cli_paths_init(cli_paths *p);
void cli_paths_free(cli_paths *p);
/* Adds an input (it must exist to be compared; one that does not is left
 * to its reader's message).  Returns 0, or -1 out of memory. */
int cli_paths_input(cli_paths *p, const char *label, const char *path);
/* Adds an output (frame: INT_MIN if not a frame of a sequence).  Refuses
 * what cd_output_path_resolve refuses, and a FIFO where !fifo_ok (PC2 caches are
 * written at offsets).  Returns 0, or 1 with a message in err. */
int cli_paths_output(cli_paths *p, const char *label, const char *path, int frame, int fifo_ok, char *err,
                     size_t err_size);
/* Compares everything added.  Returns 0, or 1 with a message naming both
 * paths (and their roles) of the first collision. */
int cli_paths_check(cli_paths *p, char *err, size_t err_size);

/* For a command's files (label/path pairs, each list ended by NULL; a NULL
 * path is skipped): 0 when the outputs can be written, else prints
 * "cagedeform: CMD: why" and returns the exit code: 2 for a collision (the
 * command line names one file twice), 4 for an output that cannot be one. */
int cli_check_command_files(const char *cmd, const char *const *inputs, const char *const *outputs);
#endif
