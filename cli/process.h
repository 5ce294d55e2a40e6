/* The process around the commands: what the environment (limits, signals,
 * PoCL's kernel cache, OpenBLAS's threads) is made safe for, once, before
 * any library is used.  See README "Robustness". */
#ifndef CD_CLI_PROCESS_H
#define CD_CLI_PROCESS_H

/* Call first in main: ignores SIGXFSZ (a file-size limit becomes EFBIG, a
 * write error with a message), reports an abort or a library's exit() under
 * a resource limit as exit 4 with what happened, and points PoCL at a
 * writable kernel cache.  Where the environment must change for that
 * (OpenBLAS single-threaded, see cli_blas_threads; a temporary PoCL cache)
 * it runs the program again once with it.  Never fails. */
void cli_process_init(char **argv);
/* Call when main returns normally (an exit() before it came from a library). */
void cli_process_done(void);

/* The one place that decides OpenBLAS's thread count.  The command line
 * starts OpenBLAS single-threaded (its idle threads cost address space and
 * have hung at exit under ulimit -v, and CHOLMOD's small cage systems gain
 * nothing from them); work that gains from threads (batched frames by
 * sgemm) asks for `threads` here, 0 meaning every CPU.  A user's
 * OPENBLAS_NUM_THREADS is always obeyed.  Returns the count in effect. */
int cli_blas_threads(int threads);
#endif
