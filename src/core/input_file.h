/* Opening an input file by one rule for every reader of the library and of
 * the command line (docs/cli.md, "Robustness"): inputs are regular files.  A
 * FIFO is not waited on (its open and its reads would block until some
 * writer came), a device such as /dev/zero is not read to the end of
 * memory, and a bind file or point cache is read at offsets.  Plain POSIX,
 * no library state: the command line links this file's object itself, as
 * output_path.c's. */
#ifndef CD_INPUT_FILE_H
#define CD_INPUT_FILE_H
#include <stddef.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

enum { CD_INPUT_CANNOT_OPEN = 1, CD_INPUT_DIRECTORY = 2, CD_INPUT_NOT_REGULAR = 3 };

/* A descriptor open for reading (blocking, close-on-exec) on path, or -1 with
 * *why one of the codes above and a message naming path in err: the system's
 * reason, "it is a directory", or "not a regular file (a FIFO)" and so on. */
int cd_input_open(const char *path, int *why, char *err, size_t err_size);
/* The same as a FILE ("rb"), or NULL with *why and err as above. */
FILE *cd_input_fopen(const char *path, int *why, char *err, size_t err_size);

#ifdef __cplusplus
}
#endif
#endif
