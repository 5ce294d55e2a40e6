/* Process setup for the command line (see process.h). */
#define _XOPEN_SOURCE 700 /* nftw */
#include "process.h"
#include "common.h"
#include <dlfcn.h>
#include <errno.h>
#include <ftw.h>
#include <limits.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

extern char **environ;

/* OpenBLAS reads OPENBLAS_NUM_THREADS and starts its threads in its
 * constructor, before main; libc's own initialiser, which runs after any
 * .preinit_array entry, resets environ.  So the environment this process
 * needs (that variable, a writable PoCL cache) is set by running the program
 * again with it, once, a few milliseconds: the final image then changes its
 * environment no more (setenv there upset LeakSanitizer's scan).  The
 * markers CAGEDEFORM_BLAS_DEFAULT and CAGEDEFORM_TEMP_POCL_CACHE tell the
 * second image what the first one set. */
static int user_blas_threads; /* OPENBLAS_NUM_THREADS came from the user */

int cli_blas_threads(int threads)
{
    typedef void (*set_fn)(int);
    typedef int (*get_fn)(void);
    void *self = dlopen(NULL, RTLD_LAZY); /* the program and the libraries it loaded */
    set_fn set = self ? (set_fn)(uintptr_t)dlsym(self, "openblas_set_num_threads") : NULL;
    get_fn get = self ? (get_fn)(uintptr_t)dlsym(self, "openblas_get_num_threads") : NULL;
    if (!user_blas_threads && set) {
        long cpus = sysconf(_SC_NPROCESSORS_ONLN);
        set(threads > 0 ? threads : cpus > 0 ? (int)cpus : 1);
    }
    return get ? get() : 1;
}

/* ------------------------------------------------------------------ */
/* Aborts and library exits under resource limits                       */

static char limit_text[512];      /* "" when no address-space or data limit is set */
static char fsize_text[256];      /* "" when no file-size limit is set */
static char cache_dir[PATH_MAX];  /* PoCL's kernel cache in use */
static char temp_cache[PATH_MAX]; /* our temporary cache (removed at exit), or "" */
static volatile sig_atomic_t finished;

static void say(const char *s)
{
    ssize_t r = write(2, s, strlen(s));
    (void)r;
}

static void on_abort(int sig)
{
    if (limit_text[0]) {
        say(limit_text);
        _exit(EXIT_RESOURCE);
    }
    signal(sig, SIG_DFL);
    raise(sig);
}

static int remove_entry(const char *path, const struct stat *st, int flag, struct FTW *ftw)
{
    (void)st;
    (void)flag;
    (void)ftw;
    (void)remove(path);
    return 0;
}

static void remove_temp_cache(void)
{
    if (temp_cache[0]) nftw(temp_cache, remove_entry, 16, FTW_DEPTH | FTW_PHYS);
    temp_cache[0] = 0;
}

/* The temporary cache holds the kernels PoCL has loaded: it goes last, after
 * the atexit handlers (LeakSanitizer's scan among them), with the libraries'
 * own destructors. */
__attribute__((destructor)) static void at_unload(void) { remove_temp_cache(); }

static void at_exit(void)
{
    if (finished) return;
    /* exit() before main returned: a library gave up (LLVM's "LLVM ERROR"
     * when PoCL cannot write its cache, for one); say what it was */
    char msg[1024];
    if (fsize_text[0])
        snprintf(msg, sizeof msg,
                 "%s: a library ended the process (message above), most likely PoCL's kernel "
                 "compiler: it writes files of up to about 2 MiB (temporaries and its cache, in %.400s) on every "
                 "run, more than the file-size limit (%s) allows; raise the limit or use --backend reference\n",
                 cli_program, cache_dir, fsize_text);
    else if (limit_text[0]) snprintf(msg, sizeof msg, "%s", limit_text);
    else snprintf(msg, sizeof msg, "%s: a library ended the process (message above)\n", cli_program);
    say(msg);
    remove_temp_cache();
    _exit(EXIT_RESOURCE);
}

static void describe_limits(void)
{
    struct rlimit as, data, fs;
    rlim_t least = RLIM_INFINITY;
    const char *which = "ulimit -v";
    if (getrlimit(RLIMIT_AS, &as) == 0 && as.rlim_cur != RLIM_INFINITY) least = as.rlim_cur;
    if (getrlimit(RLIMIT_DATA, &data) == 0 && data.rlim_cur != RLIM_INFINITY && data.rlim_cur < least) {
        least = data.rlim_cur;
        which = "ulimit -d";
    }
    if (least != RLIM_INFINITY)
        snprintf(limit_text, sizeof limit_text,
                 "%s: out of address space under the limit %s %llu KiB: a library "
                 "(PoCL, LLVM, OpenBLAS) could not map memory or start a thread and gave up; raise the limit or use "
                 "--backend reference\n",
                 cli_program, which, (unsigned long long)(least / 1024));
    if (getrlimit(RLIMIT_FSIZE, &fs) == 0 && fs.rlim_cur != RLIM_INFINITY)
        snprintf(fsize_text, sizeof fsize_text, "ulimit -f %llu KiB", (unsigned long long)(fs.rlim_cur / 1024));
}

/* ------------------------------------------------------------------ */
/* PoCL's kernel cache                                                  */

/* Where PoCL 3 keeps its cache (pocl_cache.c): POCL_CACHE_DIR, else
 * $XDG_CACHE_HOME/pocl/kcache, else $HOME/.cache/pocl/kcache. */
static int pocl_cache_dir(char *buf, size_t n)
{
    const char *d = getenv("POCL_CACHE_DIR"), *x = getenv("XDG_CACHE_HOME"), *h = getenv("HOME");
    int w;
    if (d && d[0]) w = snprintf(buf, n, "%s", d);
    else if (x && x[0]) w = snprintf(buf, n, "%s/pocl/kcache", x);
    else if (h && h[0]) w = snprintf(buf, n, "%s/.cache/pocl/kcache", h);
    else w = snprintf(buf, n, "/tmp/POCL_CACHE");
    return w > 0 && (size_t)w < n;
}

/* Can PoCL create files there (making the folders it lacks)?  Checked on
 * the nearest folder that exists, without writing anything.  access()
 * reports read-only file systems and non-folders also for root. */
static int cache_writable(const char *dir, char *why, size_t n)
{
    char p[PATH_MAX];
    snprintf(p, sizeof p, "%s", dir);
    for (;;) {
        struct stat st;
        if (stat(p, &st) == 0) {
            if (!S_ISDIR(st.st_mode)) {
                snprintf(why, n, "%s is not a folder", p);
                return 0;
            }
            if (access(p, W_OK | X_OK) != 0) {
                snprintf(why, n, "%s: %s", p, strerror(errno));
                return 0;
            }
            return 1;
        }
        if (errno != ENOENT) {
            snprintf(why, n, "%s: %s", p, strerror(errno));
            return 0;
        }
        char *s = strrchr(p, '/');
        if (!s) return access(".", W_OK | X_OK) == 0;
        if (s == p) {
            p[1] = 0;
            continue;
        }
        *s = 0;
    }
}

/* Returns 1 if the environment was changed (a temporary cache). */
static int check_pocl_cache(void)
{
    char why[PATH_MAX + 128];
    const char *ours = getenv("CAGEDEFORM_TEMP_POCL_CACHE");
    if (ours && ours[0]) { /* made by the first image, removed by this one */
        snprintf(temp_cache, sizeof temp_cache, "%s", ours);
        snprintf(cache_dir, sizeof cache_dir, "%s", ours);
        return 0;
    }
    if (!pocl_cache_dir(cache_dir, sizeof cache_dir) || cache_writable(cache_dir, why, sizeof why)) return 0;
    const char *tmp = getenv("TMPDIR");
    snprintf(temp_cache, sizeof temp_cache, "%s/cagedeform-pocl-XXXXXX", tmp && tmp[0] ? tmp : "/tmp");
    if (!mkdtemp(temp_cache)) {
        fprintf(stderr,
                "%s: warning: PoCL's kernel cache folder cannot be written (%s), nor a temporary one "
                "(%s: %s): the OpenCL backend may fail\n",
                cli_program, why, temp_cache, strerror(errno));
        temp_cache[0] = 0;
        return 0;
    }
    fprintf(stderr,
            "%s: warning: PoCL's kernel cache folder cannot be written (%s): using a temporary one "
            "(kernels are compiled again on every run; set POCL_CACHE_DIR to a writable folder)\n",
            cli_program, why);
    setenv("POCL_CACHE_DIR", temp_cache, 1);
    setenv("CAGEDEFORM_TEMP_POCL_CACHE", temp_cache, 1);
    snprintf(cache_dir, sizeof cache_dir, "%s", temp_cache);
    return 1;
}

/* Returns 1 if the environment was changed (OpenBLAS made single-threaded). */
static int single_blas(void)
{
    const char *mine = getenv("CAGEDEFORM_BLAS_DEFAULT");
    if (getenv("OPENBLAS_NUM_THREADS")) {
        user_blas_threads = !(mine && !strcmp(mine, "1"));
        return 0;
    }
    return setenv("OPENBLAS_NUM_THREADS", "1", 1) == 0 && setenv("CAGEDEFORM_BLAS_DEFAULT", "1", 1) == 0;
}

void cli_process_init(char **argv)
{
    int changed = single_blas();
    changed |= check_pocl_cache();
    const char *preload = getenv("LD_PRELOAD");
    /* under valgrind an exec would leave it: the environment stays changed in place */
    if (changed && !(preload && strstr(preload, "vgpreload"))) execv("/proc/self/exe", argv);
    /* no /proc (or valgrind): OpenBLAS keeps its own thread count */
    signal(SIGXFSZ, SIG_IGN);
    describe_limits();
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_abort;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGABRT, &sa, NULL);
    atexit(at_exit);
}

void cli_process_done(void) { finished = 1; }
