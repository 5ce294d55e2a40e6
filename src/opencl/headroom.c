/* Address space for the OpenCL runtime (see runtime.h).  Under an
 * address-space limit PoCL and LLVM do not fail cleanly: a thread that
 * cannot get its stack ends the process with "PTHREAD ERROR" (abort), a
 * library that cannot be mapped makes the platform vanish ("no device").
 * So the room is measured before the runtime is loaded, and too little of it
 * is reported as what it is. */
#define _DEFAULT_SOURCE /* MAP_ANONYMOUS, MAP_NORESERVE */
#include "opencl/runtime.h"
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

/* What PoCL 3.1 with LLVM 15 maps to start (measured on two CPUs: it fails below
 * about 320 MiB of room), with room for a thread stack per CPU. */
static uint64_t runtime_bytes(void)
{
    long cpus = sysconf(_SC_NPROCESSORS_ONLN);
    return (320ull + 16ull * (uint64_t)(cpus > 0 ? cpus : 1)) << 20;
}

/* The smaller of the address-space and data limits, 0 if neither is set. */
uint64_t cd_cl_address_limit(void)
{
    struct rlimit as, data;
    uint64_t least = 0;
    if (getrlimit(RLIMIT_AS, &as) == 0 && as.rlim_cur != RLIM_INFINITY) least = (uint64_t)as.rlim_cur;
    if (getrlimit(RLIMIT_DATA, &data) == 0 && data.rlim_cur != RLIM_INFINITY && (!least || data.rlim_cur < least))
        least = (uint64_t)data.rlim_cur;
    return least;
}

cd_status cd_cl_check_headroom(cd_context *ctx)
{
    uint64_t limit = cd_cl_address_limit();
    if (!limit) return CD_OK;
    uint64_t need = runtime_bytes();
    /* a reservation without memory behind it: counts against the limit only */
    void *p = mmap(NULL, (size_t)need, PROT_NONE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
    if (p != MAP_FAILED) {
        munmap(p, (size_t)need);
        return CD_OK;
    }
    return cd_fail(ctx, CD_ERR_MEMORY,
                   "not enough address space for the OpenCL runtime: the limit of %llu KiB (ulimit -v or -d) leaves "
                   "less than the %llu MiB that PoCL and LLVM need to start; raise the limit or use the reference "
                   "backend (--backend reference)",
                   (unsigned long long)(limit >> 10), (unsigned long long)(need >> 20));
}
