/* The wall clock, compared with file times (the kernel cache check); cd_now is in context.c. */
#include "internal.h"
#include <time.h>

double cd_wall_clock(void)
{
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}
