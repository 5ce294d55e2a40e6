/* Atomic output files (see atomic_file.h). */
#include "core/atomic_file.h"
#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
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
    char err[CD_ERROR_SIZE];
    int rc = cd_output_path_resolve(path, target, direct, err, sizeof err);
    if (rc == CD_OUTPUT_PATH_OK) return CD_OK;
    return cd_fail(ctx, rc == CD_OUTPUT_PATH_NO_MEMORY ? CD_ERR_MEMORY : CD_ERR_IO, "%s", err);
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
    if (!failed && fflush(af->file) != 0) {
        failed = 1;
        err = errno;
    }
    if (fclose(af->file) != 0 && !failed) {
        failed = 1;
        err = errno;
    }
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
