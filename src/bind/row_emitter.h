/* A thread that turns bound tiles into bind-file rows (bindfile_stream.c):
 * while it untiles, hashes and hands over one tile's weights, the caller
 * binds the next tile into a second tile binding, so the file's work runs
 * beside the bind instead of after it. */
#ifndef CD_ROW_EMITTER_H
#define CD_ROW_EMITTER_H
#include "bind/binding.h"
#include "bind/bindfile_io.h"

typedef struct cd_row_emitter cd_row_emitter;

/* A thread writing into sink s rows of m cage vertices (double or float
 * weights); NULL if memory or a thread ran out (then emit on the caller's
 * thread).  Only the emitter touches s until cd_row_emitter_stop. */
cd_row_emitter *cd_row_emitter_start(cd_bind_sink *s, int32_t m, int double_precision);
/* Hands tile over (the caller leaves it alone until the next post or stop
 * returns), after waiting for the tile posted before it to be written.
 * Returns the sink's failed flag as it was then (a write error: stop). */
int cd_row_emitter_post(cd_row_emitter *e, const cd_binding *tile);
/* Waits for the last tile, ends the thread, frees the emitter. */
void cd_row_emitter_stop(cd_row_emitter *e);
#endif
