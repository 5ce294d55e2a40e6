/* Argument checks shared by the API: versioned structs and count limits.
 *
 * Versioned structs: option and report structs start with struct_size, the
 * size the caller was compiled with, so that the structs can grow at the end
 * without breaking programs built against an older header. */
#include "internal.h"
#include <stdio.h>
#include <string.h>

cd_status cd_struct_size_check(cd_context *ctx, char *err, size_t err_size, const char *what, const void *caller_struct,
                               size_t min_size, size_t full_size)
{
    size_t given;
    memcpy(&given, caller_struct, sizeof given);
    char msg[320];
    if (given >= min_size && given <= full_size) return CD_OK;
    if (given < min_size)
        snprintf(msg, sizeof msg,
                 "%s.struct_size is %zu, less than the %zu bytes of the oldest layout this library reads: "
                 "fill the struct with its _init function (options) or set struct_size = sizeof (reports)",
                 what, given, min_size);
    else
        snprintf(msg, sizeof msg,
                 "%s.struct_size is %zu but this library (cagedeform %s) knows only %zu bytes: the program "
                 "was built against a newer cagedeform.h than the library it runs with",
                 what, given, cd_version(), full_size);
    if (err && err_size) snprintf(err, err_size, "%s", msg);
    return cd_fail(ctx, CD_ERR_ARGUMENT, "%s", msg);
}

void cd_struct_read(void *dst, size_t full_size, const void *caller_struct)
{
    size_t given;
    memcpy(&given, caller_struct, sizeof given);
    memcpy(dst, caller_struct, given < full_size ? given : full_size);
    memcpy(dst, &full_size, sizeof full_size);
}

void cd_struct_write(void *caller_struct, const void *full, size_t full_size)
{
    size_t given;
    memcpy(&given, caller_struct, sizeof given);
    memcpy((char *)caller_struct + sizeof given, (const char *)full + sizeof given,
           (given < full_size ? given : full_size) - sizeof given);
}

cd_status cd_check_max_count(cd_context *ctx, const char *fn, const char *what, int64_t count)
{
    if (count <= CD_MAX_COUNT) return CD_OK;
    return cd_fail(ctx, CD_ERR_ARGUMENT, "%s: %s count %lld is above %d (CD_MAX_COUNT: indices are int32)", fn, what,
                   (long long)count, CD_MAX_COUNT);
}
