/* Atomic output files (see atomic_file.h). */
#include "core/atomic_file.h"
#include <errno.h>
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

cd_status cd_atomic_open(cd_context *ctx, const char *path, cd_atomic_file *af)
{
    memset(af, 0, sizeof *af);
    af->path = path;
    struct stat st;
    if (stat(path, &st) == 0 && !S_ISREG(st.st_mode)) {
        if (S_ISDIR(st.st_mode)) return cd_fail(ctx, CD_ERR_IO, "cannot write %s: it is a directory", path);
        af->file = fopen(path, "wb");
        if (!af->file) return cd_fail(ctx, CD_ERR_IO, "cannot write %s: %s", path, strerror(errno));
        return CD_OK;
    }
    size_t len = strlen(path);
    af->temp_path = malloc(len + 16);
    if (!af->temp_path) return cd_fail(ctx, CD_ERR_MEMORY, "out of memory");
    snprintf(af->temp_path, len + 16, "%s.tmp.XXXXXX", path);
    int fd = mkstemp(af->temp_path);
    if (fd < 0) {
        cd_status s = cd_fail(ctx, CD_ERR_IO, "cannot write %s: %s", path, strerror(errno));
        free(af->temp_path);
        af->temp_path = NULL;
        return s;
    }
    /* mkstemp makes 0600: give the file the permissions fopen would */
    if (fchmod(fd, 0666 & ~cd_process_umask()) != 0) { /* best effort */ }
    af->file = fdopen(fd, "wb");
    if (!af->file) {
        cd_status s = cd_fail(ctx, CD_ERR_IO, "cannot write %s: %s", path, strerror(errno));
        close(fd);
        unlink(af->temp_path);
        free(af->temp_path);
        af->temp_path = NULL;
        return s;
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
    else if (af->temp_path && rename(af->temp_path, af->path) != 0)
        st = cd_fail(ctx, CD_ERR_IO, "cannot create %s: %s", af->path, strerror(errno));
    if (st != CD_OK && af->temp_path) unlink(af->temp_path);
    free(af->temp_path);
    af->temp_path = NULL;
    return st;
}

void cd_atomic_abort(cd_atomic_file *af)
{
    if (af->file) fclose(af->file);
    if (af->temp_path) {
        unlink(af->temp_path);
        free(af->temp_path);
    }
    memset(af, 0, sizeof *af);
}
