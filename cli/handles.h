/* Handle files: one handle a line, "INDEX X Y Z" (0-based cage vertex). */
#ifndef CD_CLI_HANDLES_H
#define CD_CLI_HANDLES_H
#include <stddef.h>
#include <stdint.h>

typedef struct handle_set {
    int32_t count;
    int32_t *index;
    double *target; /* count x 3 */
} handle_set;

/* Reads and checks a handle file against a cage of vertex_count vertices.
 * On error returns non-zero with "PATH:LINE: what" in err. */
int handles_read(const char *path, int32_t vertex_count, handle_set *out, char *err, size_t err_size);
/* Same from a text buffer (name is used in messages). */
int handles_parse(const char *name, const char *text, size_t len, int32_t vertex_count, handle_set *out, char *err,
                  size_t err_size);
void handles_free(handle_set *h);
#endif
