/* Host kernels for CPU devices: where the device is the host's own CPU and
 * the weights already live in host memory, some work runs faster on the
 * calling process's threads than through the OpenCL runtime. */
#ifndef CD_HOST_H
#define CD_HOST_H
#include "bind/binding.h"

/* Threads the host kernels use: POCL_MAX_PTHREAD_COUNT when set (the same
 * count as the OpenCL CPU device), else every online core; 1 .. 64.  The
 * one place a thread count is decided for host work. */
int cd_host_threads(void);

/* Runs fn(arg, index, thread) for index = 0 .. count-1 on up to
 * cd_host_threads() threads (the caller's included; thread = 0 .. threads-1,
 * one index at a time per thread): index i on thread i % threads.  Indices
 * of a thread that could not be started run on the calling thread. */
void cd_host_parallel(int count, void (*fn)(void *arg, int index, int thread), void *arg);

/* Batched interpolation of a single-precision binding, out [frame][point][xyz]
 * = rest + W (P*_f - P), as the OpenCL batch kernel: a register-blocked
 * matrix product over the tiled weights, which are already in the packed
 * layout a GEMM wants (16 points x one cage vertex contiguous).  Returns
 * non-zero if memory ran out. */
int cd_host_batch(const cd_binding *b, int32_t frames, const double *cages, float *out);
/* One frame of a single-precision binding into out_d or out_f (the other
 * NULL): the same results as the OpenCL kernel mvc_interpolate plus the
 * rest points in double.  Returns non-zero if memory ran out. */
int cd_host_interpolate(const cd_binding *b, const double *deformed, double *out_d, float *out_f);
/* Which variant cd_host_batch runs on this CPU, and on how many threads. */
const char *cd_host_batch_path(void);
#endif
