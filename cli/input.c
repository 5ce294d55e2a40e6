/* Input files of the command line's own readers (input.h). */
#include "input.h"
#include "core/input_file.h"

FILE *cli_open_input(const char *path, int *code, char *err, size_t err_size)
{
    int why = 0;
    FILE *f = cd_input_fopen(path, &why, err, err_size);
    *code = why == CD_INPUT_NOT_REGULAR ? 1 : 2;
    return f;
}
