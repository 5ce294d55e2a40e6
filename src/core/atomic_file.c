/* Atomic output files (see atomic_file.h). */
#define _XOPEN_SOURCE 700 /* realpath */
#include "core/atomic_file.h"
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

mode_t cd_process_umask(void)
{
    /* umask() cannot be read without setting it (racy with threads) */
    mode_t mask = 022;
    FILE *f = fopen("/proc/self/status", "r");
    if (f) {
        char line[256];
        while (fgets(line, sizeof line, f)) {
            unsigned int m;
            if (sscanf(line, "Umask: %o", &m) == 1) {
                mask = (mode_t)(m & 0777);
                break;
            }
        }
        fclose(f);
    }
    return mask;
}

cd_status cd_output_target(cd_context *ctx, const char *path, char **target, int *direct)
{
    *target = NULL;
    *direct = 0;
    struct stat ls, st;
    const char *use = path;
    char *resolved = NULL;
    if (lstat(path, &ls) == 0 && S_ISLNK(ls.st_mode)) {
        if (stat(path, &st) != 0)
            return cd_fail(ctx, CD_ERR_IO, "cannot write %s: it is a symbolic link to a missing file (%s)", path,
                           strerror(errno));
        resolved = realpath(path, NULL);
        if (!resolved) return cd_fail(ctx, CD_ERR_IO, "cannot write %s: %s", path, strerror(errno));
        use = resolved;
    } else if (stat(path, &st) != 0) {
        st.st_mode = 0; /* a new file */
    }
    if (S_ISDIR(st.st_mode) || S_ISBLK(st.st_mode) || S_ISSOCK(st.st_mode)) {
        free(resolved);
        return cd_fail(ctx, CD_ERR_IO, "cannot write %s: it is a %s", path,
                       S_ISDIR(st.st_mode) ? "directory" : S_ISBLK(st.st_mode) ? "block device (refused)" : "socket");
    }
    *direct = S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode);
    *target = resolved ? resolved : strdup(use);
    if (!*target) return cd_fail(ctx, CD_ERR_MEMORY, "cannot write %s: out of memory", path);
    return CD_OK;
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
    if (!*temp) { errno = ENOMEM; return -1; }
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

cd_status cd_atomic_open(cd_context *ctx, const char *path, cd_atomic_file *af)
{
    memset(af, 0, sizeof *af);
    af->path = path;
    char *target;
    int direct;
    cd_status st = cd_output_target(ctx, path, &target, &direct);
    if (st != CD_OK) return st;
    if (direct) {
        af->file = fopen(target, "wb");
        free(target);
        if (!af->file) return cd_fail(ctx, CD_ERR_IO, "cannot write %s: %s", path, strerror(errno));
        return CD_OK;
    }
    int fd = cd_temp_create(target, &af->temp_path);
    if (fd < 0) {
        st = cd_fail(ctx, CD_ERR_IO, "cannot write %s: %s", path, strerror(errno));
        free(target);
        return st;
    }
    af->target = target;
    struct stat old;
    if (stat(target, &old) == 0 && S_ISREG(old.st_mode)) (void)fchmod(fd, old.st_mode & 07777);
    af->file = fdopen(fd, "wb");
    if (!af->file) {
        st = cd_fail(ctx, CD_ERR_IO, "cannot write %s: %s", path, strerror(errno));
        close(fd);
        cd_atomic_abort(af);
        return st;
    }
    return CD_OK;
}

cd_status cd_atomic_commit(cd_context *ctx, cd_atomic_file *af, int write_failed, int saved_errno)
{
    int failed = write_failed;
    int err = saved_errno;
    if (!failed && fflush(af->file) != 0) { failed = 1; err = errno; }
    if (fclose(af->file) != 0 && !failed) { failed = 1; err = errno; }
    af->file = NULL;
    cd_status st = CD_OK;
    if (failed)
        st = cd_fail(ctx, CD_ERR_IO, "writing %s failed: %s%s", af->path, err ? strerror(err) : "write error",
                     af->temp_path ? " (nothing was written)" : "");
    else if (af->temp_path && rename(af->temp_path, af->target) != 0)
        st = cd_fail(ctx, CD_ERR_IO, "cannot create %s: %s", af->path, strerror(errno));
    if (st != CD_OK && af->temp_path) unlink(af->temp_path);
    free(af->temp_path);
    free(af->target);
    af->temp_path = af->target = NULL;
    return st;
}

void cd_atomic_abort(cd_atomic_file *af)
{
    if (af->file) fclose(af->file);
    if (af->temp_path) unlink(af->temp_path);
    free(af->temp_path);
    free(af->target);
    memset(af, 0, sizeof *af);
}
