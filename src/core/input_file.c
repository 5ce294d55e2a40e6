/* Input files are regular files (input_file.h). */
#define _POSIX_C_SOURCE 200809L
#include "core/input_file.h"
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const char *kind_of(mode_t mode)
{
    return S_ISFIFO(mode)   ? "a FIFO"
           : S_ISCHR(mode)  ? "a character device"
           : S_ISBLK(mode)  ? "a block device"
           : S_ISSOCK(mode) ? "a socket"
                            : "not a file";
}

int cd_input_open(const char *path, int *why, char *err, size_t err_size)
{
    int fd;
    do { /* O_NONBLOCK: the open of a FIFO must not wait for a writer */
        fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    } while (fd < 0 && errno == EINTR);
    struct stat st;
    if (fd < 0 || fstat(fd, &st) != 0) {
        const int e = errno;
        if (fd >= 0) close(fd);
        snprintf(err, err_size, "cannot %s %s: %s", fd < 0 ? "open" : "read", path, strerror(e));
        *why = CD_INPUT_CANNOT_OPEN;
        return -1;
    }
    if (!S_ISREG(st.st_mode)) {
        close(fd);
        if (S_ISDIR(st.st_mode)) {
            snprintf(err, err_size, "cannot read %s: it is a directory", path);
            *why = CD_INPUT_DIRECTORY;
        } else {
            snprintf(err, err_size, "%s: not a regular file (%s): inputs are read from files", path,
                     kind_of(st.st_mode));
            *why = CD_INPUT_NOT_REGULAR;
        }
        return -1;
    }
    const int flags = fcntl(fd, F_GETFL);
    if (flags < 0 || fcntl(fd, F_SETFL, flags & ~O_NONBLOCK) != 0) {
        const int e = errno;
        close(fd);
        snprintf(err, err_size, "cannot read %s: %s", path, strerror(e));
        *why = CD_INPUT_CANNOT_OPEN;
        return -1;
    }
    return fd;
}

FILE *cd_input_fopen(const char *path, int *why, char *err, size_t err_size)
{
    const int fd = cd_input_open(path, why, err, err_size);
    FILE *f = fd >= 0 ? fdopen(fd, "rb") : NULL;
    if (fd >= 0 && !f) {
        snprintf(err, err_size, "cannot open %s: %s", path, strerror(errno));
        close(fd);
        *why = CD_INPUT_CANNOT_OPEN;
    }
    return f;
}
