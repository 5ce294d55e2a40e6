/* Hashing a bind file's blocks on a thread of its own while the caller reads
 * the next (hash_behind.c).  The checksum is one serial FNV-1a chain, about
 * 0.5 core-seconds per 3 GB: as much as the reading and tiling of the
 * weights together, so a loader that does both on one thread takes twice
 * as long as it need.  Blocks are hashed in the order submitted, each after
 * the caller is done with it. */
#ifndef CD_HASH_BEHIND_H
#define CD_HASH_BEHIND_H
#include "bind/bindfile_io.h"
#include <stddef.h>

typedef struct cd_hash_behind cd_hash_behind;

/* Starts the thread with buffers of block_bytes each; sink's hash goes on
 * from its state.  NULL when the process is to use one thread
 * (cd_host_threads) or a buffer or the thread cannot be had: then the caller
 * hashes as it reads. */
cd_hash_behind *cd_hash_behind_start(cd_bind_sink *sink, size_t block_bytes);
/* A buffer to fill (waits while all are queued for hashing). */
unsigned char *cd_hash_behind_buffer(cd_hash_behind *h);
/* Queues the first len bytes of the buffer last given for hashing; the caller
 * must not touch it after this. */
void cd_hash_behind_submit(cd_hash_behind *h, size_t len);
/* Hashes what is queued, stops the thread and frees h (NULL is accepted);
 * the sink then holds the hash of everything submitted. */
void cd_hash_behind_finish(cd_hash_behind *h);
#endif
