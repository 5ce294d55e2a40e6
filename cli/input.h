/* Input files of the command line's own readers (handle files, scenes, point
 * clouds), opened by the library's rule (src/core/input_file.h): a regular
 * file; a FIFO is not waited on, a device not read.  A file of its own, so
 * that the fuzzers link it with the readers alone (fuzz/run.sh). */
#ifndef CD_CLI_INPUT_H
#define CD_CLI_INPUT_H
#include <stddef.h>
#include <stdio.h>

/* The FILE, or NULL with the message in err and *code 2 (cannot open it, a
 * directory) or 1 (not a regular file: bad input). */
FILE *cli_open_input(const char *path, int *code, char *err, size_t err_size);
#endif
