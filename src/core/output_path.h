/* Where an output file goes, by one rule for every writer of the library and
 * of the command line (docs/cli.md, "Robustness"): a symbolic link is written
 * through (its final target is replaced, the link stays; a link to nothing is
 * refused); a character device or a FIFO is written in place; a directory,
 * block device or socket is refused.  Plain POSIX, no library state: the
 * command line, which otherwise uses only the public API, links this file's
 * object itself (the public libraries keep its symbols local). */
#ifndef CD_OUTPUT_PATH_H
#define CD_OUTPUT_PATH_H
#include <stddef.h>

enum { CD_OUTPUT_PATH_OK = 0, CD_OUTPUT_PATH_REFUSED = 1, CD_OUTPUT_PATH_NO_MEMORY = 2 };

/* *target (malloc'd) is the path to replace or to open; *direct = 1 when it
 * is written in place.  Returns CD_OUTPUT_PATH_OK, or another code with a
 * message naming path in err (err_size bytes). */
int cd_output_path_resolve(const char *path, char **target, int *direct, char *err, size_t err_size);
/* Creates a temporary next to target, named so that it fits NAME_MAX (the
 * file name is shortened before ".tmp.XXXXXX" where needed), mode 0666 less
 * the umask.  Returns the descriptor and *temp (malloc'd), or -1 with errno. */
int cd_temp_create(const char *target, char **temp);
#endif
