/* The output rule and temporaries (see output_path.h). */
#define _XOPEN_SOURCE 700 /* realpath */
#include "core/output_path.h"
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

int cd_output_path_resolve(const char *path, char **target, int *direct, char *err, size_t err_size)
{
    *target = NULL;
    *direct = 0;
    struct stat ls, st;
    char *resolved = NULL;
    if (lstat(path, &ls) == 0 && S_ISLNK(ls.st_mode)) {
        if (stat(path, &st) != 0) {
            snprintf(err, err_size, "cannot write %s: it is a symbolic link to a missing file (%s)", path,
                     strerror(errno));
            return CD_OUTPUT_PATH_REFUSED;
        }
        resolved = realpath(path, NULL);
        if (!resolved) {
            snprintf(err, err_size, "cannot write %s: %s", path, strerror(errno));
            return CD_OUTPUT_PATH_REFUSED;
        }
    } else if (stat(path, &st) != 0) {
        st.st_mode = 0; /* a new file */
    }
    if (S_ISDIR(st.st_mode) || S_ISBLK(st.st_mode) || S_ISSOCK(st.st_mode)) {
        free(resolved);
        snprintf(err, err_size, "cannot write %s: it is a %s", path,
                 S_ISDIR(st.st_mode)   ? "directory"
                 : S_ISBLK(st.st_mode) ? "block device (refused)"
                                       : "socket");
        return CD_OUTPUT_PATH_REFUSED;
    }
    *direct = S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode);
    *target = resolved ? resolved : strdup(path);
    if (!*target) {
        snprintf(err, err_size, "cannot write %s: out of memory", path);
        return CD_OUTPUT_PATH_NO_MEMORY;
    }
    return CD_OUTPUT_PATH_OK;
}

int cd_temp_create(const char *target, char **temp)
{
    static const char chars[] = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789";
    static const char suffix[] = ".tmp.XXXXXX";
    const size_t sl = sizeof suffix - 1;
    size_t len = strlen(target);
    const char *slash = strrchr(target, '/');
    size_t base = slash ? (size_t)(slash + 1 - target) : 0, name = len - base;
    if (name + sl > NAME_MAX) name = NAME_MAX - sl; /* a long name: its start, then the suffix */
    *temp = malloc(base + name + sl + 1);
    if (!*temp) {
        errno = ENOMEM;
        return -1;
    }
    memcpy(*temp, target, base + name);
    memcpy(*temp + base + name, suffix, sl + 1);
    char *x = *temp + base + name + 5;
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    uint64_t r = (uint64_t)ts.tv_nsec * 0x9E3779B97F4A7C15ull ^ (uint64_t)getpid() << 32 ^ (uint64_t)(uintptr_t)temp;
    int fd = -1;
    for (int attempt = 0; attempt < 1000 && fd < 0; attempt++) {
        for (int i = 0; i < 6; i++) {
            r ^= r << 13;
            r ^= r >> 7;
            r ^= r << 17;
            x[i] = chars[r % 62];
        }
        /* 0666: the kernel applies the umask (never changed: other threads) */
        fd = open(*temp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
        if (fd < 0 && errno != EEXIST) break;
    }
    if (fd < 0) {
        int e = errno;
        free(*temp);
        *temp = NULL;
        errno = e;
    }
    return fd;
}
