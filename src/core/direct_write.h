/* Large sequential writes to a file descriptor that bypass the page cache
 * (O_DIRECT) where the file system allows it, through two aligned buffers:
 * one is filled by the caller while a second thread writes the other.  A
 * multi-gigabyte bind file written through the page cache ran at 0.3-0.4
 * GB/s on a virtual machine whose disk takes 2.6 GB/s directly (the
 * kernel copying into fresh page-cache pages and then throttling the
 * writer); where O_DIRECT is refused the same buffers go through plain
 * write() calls.  The file offset must be 0 when the writer starts. */
#ifndef CD_DIRECT_WRITE_H
#define CD_DIRECT_WRITE_H
#include <stddef.h>

typedef struct cd_direct_writer cd_direct_writer;

/* NULL if memory or a thread ran out (then write the file another way). */
cd_direct_writer *cd_direct_open(int fd);
/* Appends len bytes (copied; the caller's buffer may be reused at once). */
void cd_direct_put(cd_direct_writer *w, const void *data, size_t len);
/* Room for len more bytes in the buffer being filled, to be written there
 * and then appended by cd_direct_commit (no copy); NULL where less room is
 * left (use cd_direct_put). */
void *cd_direct_reserve(cd_direct_writer *w, size_t len);
void cd_direct_commit(cd_direct_writer *w, size_t len);
/* Writes what is left, ends the thread, restores the descriptor's flags and
 * frees the writer.  Returns 0, or the errno of the first failed write
 * (a write error also makes later puts no-ops).  *bypassed (may be NULL):
 * 1 if some bytes went around the page cache. */
int cd_direct_close(cd_direct_writer *w, int *bypassed);
#endif
