/* Input files of the command line's own readers (input.h). */
#include "input.h"
#include "core/input_file.h"
#include <errno.h>
#include <string.h>
#include <unistd.h>

FILE *cli_open_input(const char *path, int *code, char *err, size_t err_size)
{
    int why = 0;
    const int fd = cd_input_open(path, &why, err, err_size);
    FILE *f = fd >= 0 ? fdopen(fd, "rb") : NULL;
    if (fd >= 0 && !f) {
        snprintf(err, err_size, "cannot open %s: %s", path, strerror(errno));
        close(fd);
    }
    *code = why == CD_INPUT_NOT_REGULAR ? 1 : 2;
    return f;
}
