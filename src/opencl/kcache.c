/* Was the kernel build a compilation or a cache hit?  PoCL keeps compiled
 * programs in a cache directory (POCL_CACHE_DIR, else
 * $XDG_CACHE_HOME/pocl/kcache, else $HOME/.cache/pocl/kcache), one
 * directory per program (TOP/XX/REST) holding a directory per kernel, and
 * a subdirectory per compiled work-group variant.  A build that compiles
 * creates or extends one of those; a cache hit writes none of them (only
 * the file last_accessed, in place).  So: any of those directories modified
 * since the build started means PoCL compiled. */
#include "opencl/runtime.h"
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

static int cache_directory(char *buf, size_t size)
{
    const char *dir = getenv("POCL_CACHE_DIR"), *xdg = getenv("XDG_CACHE_HOME"), *home = getenv("HOME");
    int n;
    if (dir && dir[0]) n = snprintf(buf, size, "%s", dir);
    else if (xdg && xdg[0]) n = snprintf(buf, size, "%s/pocl/kcache", xdg);
    else if (home && home[0]) n = snprintf(buf, size, "%s/.cache/pocl/kcache", home);
    else n = snprintf(buf, size, "/tmp/pocl/kcache");
    return n > 0 && (size_t)n < size;
}

static int modified_since(const char *path, double since, int *is_dir)
{
    struct stat st;
    *is_dir = 0;
    if (stat(path, &st) != 0) return 0;
    *is_dir = S_ISDIR(st.st_mode);
    double t = (double)st.st_mtim.tv_sec + 1e-9 * (double)st.st_mtim.tv_nsec;
    /* file times lag the clock by up to a tick; a compilation writes long after it starts */
    return *is_dir && t >= since - 0.01;
}

/* 1 if a directory down to depth levels below path was modified since `since`. */
static int scan(const char *path, int depth, double since)
{
    DIR *d = opendir(path);
    if (!d) return 0;
    int found = 0;
    struct dirent *e;
    char child[4096];
    while (!found && (e = readdir(d)) != NULL) {
        if (e->d_name[0] == '.') continue;
        if (depth == 3 && strlen(e->d_name) != 2) continue; /* TOP/XX: skips PoCL's temporary files */
        int n = snprintf(child, sizeof child, "%s/%s", path, e->d_name), is_dir;
        if (n < 0 || (size_t)n >= sizeof child) continue;
        if (modified_since(child, since, &is_dir)) found = 1;
        else if (is_dir && depth > 1) found = scan(child, depth - 1, since);
    }
    closedir(d);
    return found;
}

cd_kernel_cache cd_cl_kernel_cache_state(const struct cd_cl_state *cl, double since)
{
    if (!cl->is_pocl) return CD_KERNELS_UNKNOWN;
    const char *enabled = getenv("POCL_KERNEL_CACHE");
    if (enabled && !strcmp(enabled, "0")) return CD_KERNELS_BUILT; /* caching disabled: always compiled */
    char top[4096];
    struct stat st;
    if (!cache_directory(top, sizeof top) || stat(top, &st) != 0 || !S_ISDIR(st.st_mode)) return CD_KERNELS_UNKNOWN;
    return scan(top, 3, since) ? CD_KERNELS_BUILT : CD_KERNELS_CACHED;
}
