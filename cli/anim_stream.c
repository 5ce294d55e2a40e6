/* The streamed run of animate (direct evaluation without the weight
 * matrix): the cages of a chunk of frames first (all frames when they fit),
 * then each streamed model tile by tile over the whole chunk
 * (cd_evaluate_streamed: one bind of each tile per chunk), its positions
 * written straight into the PC2 at their offsets.  OBJ sequences need whole
 * frames: then the chunk is as many frames as the memory limit holds, the
 * positions are kept for the chunk and written frame by frame (each chunk
 * binds the model again, so a long OBJ sequence of a huge model costs a bind
 * per chunk). */
#include "anim.h"
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef struct stream_chunk {
    int first; /* its first frame number */
    int index; /* run index of that frame */
    int count;
    int capacity;    /* frames the buffers hold */
    double *cages;   /* capacity x m x 3 */
    double *targets; /* handles x 3 */
    float **model;   /* per model capacity x n x 3 when whole frames are kept, else NULL */
} stream_chunk;

typedef struct chunk_sink {
    pipeline *pl;
    const stream_chunk *c;
    int mi;
    char err[4096];
    int failed; /* 1: a write failed (err), 2: interrupted */
} chunk_sink;

/* Points of frames of the chunk: kept for the OBJ writer, or written to the PC2 now. */
static int put_positions(chunk_sink *s, int32_t frame, int64_t first_point, int64_t count, const float *xyz)
{
    const stream_chunk *c = s->c;
    const anim_model *am = &s->pl->a->models[s->mi];
    if (anim_interrupted) {
        s->failed = 2;
        return 1;
    }
    if (c->model) {
        memcpy(c->model[s->mi] + ((size_t)frame * (size_t)am->n + (size_t)first_point) * 3, xyz,
               sizeof(float) * 3 * (size_t)count);
        return 0;
    }
    if (s->pl->have_pc2 &&
        pc2_write_points(&s->pl->pc2[s->mi], c->index + frame, first_point, count, xyz, s->err, sizeof s->err)) {
        s->failed = 1;
        return 1;
    }
    return 0;
}

static int stream_block(void *user, const cd_stream_block *b)
{
    chunk_sink *s = user;
    for (int32_t f = 0; f < b->frame_count; f++)
        if (put_positions(s, b->first_frame + f, b->first_point, b->point_count,
                          b->positions + (size_t)f * 3 * (size_t)b->point_count))
            return 1;
    return 0;
}

/* A model with a binding (from a bind file): batches of frames through the weights. */
static cd_status dense_chunk(anim *a, chunk_sink *s, float *tmp)
{
    const anim_model *am = &a->models[s->mi];
    const stream_chunk *c = s->c;
    size_t per_cage = 3 * (size_t)a->m, per_frame = 3 * (size_t)am->n;
    for (int f0 = 0; f0 < c->count; f0 += BATCH) {
        int count = c->count - f0 < BATCH ? c->count - f0 : BATCH;
        cd_status st = cd_evaluate_batch(a->ctx, am->binding, count, c->cages + (size_t)f0 * per_cage,
                                         (size_t)count * per_cage, tmp, (size_t)count * per_frame);
        if (st != CD_OK) return st;
        for (int f = 0; f < count; f++)
            if (put_positions(s, f0 + f, 0, am->n, tmp + (size_t)f * per_frame)) return CD_ERR_IO;
    }
    return CD_OK;
}

/* The chunk's cages, then every model's positions.  Returns 0, or 1 after pl_fail. */
static int compute_chunk(pipeline *pl, stream_chunk *c, float *tmp)
{
    anim *a = pl->a;
    for (int f = 0; f < c->count; f++) {
        cd_status st = anim_cage(a, c->first + f, c->targets, c->cages + (size_t)f * 3 * (size_t)a->m);
        if (st != CD_OK) {
            pl_fail(pl, c->first + f, st, cd_last_error(a->ctx));
            return 1;
        }
    }
    for (int mi = 0; mi < a->nm; mi++) {
        const anim_model *am = &a->models[mi];
        chunk_sink s;
        memset(&s, 0, sizeof s);
        s.pl = pl;
        s.c = c;
        s.mi = mi;
        size_t cages_len = 3 * (size_t)a->m * (size_t)c->count;
        cd_status st = am->streamed ? cd_evaluate_streamed(a->ctx, a->cage, cd_mesh_vertices(am->mesh), am->n, c->count,
                                                           c->cages, cages_len, 0, stream_block, &s)
                                    : dense_chunk(a, &s, tmp);
        if (s.failed == 2) return 1; /* interrupted: the finished chunks stand */
        if (s.failed == 1) {
            pl_fail(pl, c->first, CD_ERR_IO, s.err);
            return 1;
        }
        if (st != CD_OK) {
            pl_fail(pl, c->first, st, cd_last_error(a->ctx));
            return 1;
        }
    }
    return 0;
}

/* Frames per chunk: the cages (and the kept positions, for OBJ outputs) of
 * a chunk take at most a quarter of the memory limit. */
static int chunk_frames(const anim *a, int keep_positions, int total)
{
    uint64_t per_frame = (uint64_t)a->m * 3 * sizeof(double);
    for (int mi = 0; keep_positions && mi < a->nm; mi++) per_frame += (uint64_t)a->models[mi].n * 3 * sizeof(float);
    uint64_t frames = cd_memory_limit(a->ctx) / 4 / per_frame;
    if (frames < 1) frames = 1;
    return frames < (uint64_t)total ? (int)frames : total;
}

static int alloc_chunk(anim *a, stream_chunk *c, int keep_positions, int capacity)
{
    memset(c, 0, sizeof *c);
    c->capacity = capacity;
    c->cages = malloc(sizeof(double) * 3 * (size_t)a->m * (size_t)capacity);
    c->targets = malloc(sizeof(double) * 3 * (size_t)a->sc->handle_count);
    int ok = c->cages && c->targets;
    if (ok && keep_positions) {
        c->model = calloc((size_t)a->nm, sizeof(float *));
        ok = c->model != NULL;
        for (int mi = 0; ok && mi < a->nm; mi++) {
            c->model[mi] = malloc(sizeof(float) * 3 * (size_t)(a->models[mi].n ? a->models[mi].n : 1) *
                                  (size_t)capacity);
            ok = c->model[mi] != NULL;
        }
    }
    if (!ok) fprintf(stderr, "%s: out of memory for a chunk of %d frames\n", cli_program, capacity);
    return ok ? EXIT_OK : EXIT_RESOURCE;
}

static void free_chunk(const anim *a, stream_chunk *c)
{
    for (int mi = 0; c->model && mi < a->nm; mi++) free(c->model[mi]);
    free(c->model);
    free(c->cages);
    free(c->targets);
}

/* Chunk after chunk; each frame's outputs written once its chunk is done. */
static void stream_frames(pipeline *pl, stream_chunk *c, int first, int last, progress_line *prog)
{
    anim *a = pl->a;
    size_t maxn = 1;
    for (int mi = 0; mi < a->nm; mi++)
        if (!a->models[mi].streamed && (size_t)a->models[mi].n > maxn) maxn = (size_t)a->models[mi].n;
    float *tmp = malloc(sizeof(float) * 3 * maxn * BATCH);
    if (!tmp) {
        pl_fail(pl, first, CD_ERR_MEMORY, "out of memory for a batch of frames");
        return;
    }
    for (int start = first; start <= last && !pl->stop && !anim_interrupted; start += c->capacity) {
        c->first = start;
        c->index = start - first;
        c->count = last - start + 1 < c->capacity ? last - start + 1 : c->capacity;
        if (compute_chunk(pl, c, tmp)) break;
        batch_buf b = {c->index, c->first, c->count, c->model, c->cages};
        float *none[1] = {NULL};
        if (!c->model) b.model = a->nm <= 1 ? none : calloc((size_t)a->nm, sizeof(float *));
        for (int f = 0; f < c->count && b.model; f++)
            if (anim_interrupted || write_frame(&pl->writers[0], &b, f)) break;
        if (!c->model && a->nm > 1) free(b.model);
        show_progress_line(prog, pl->done_count, pl->total, 0);
    }
    free(tmp);
}

int run_streamed(anim *a, cli_options *o, const char *out_base, int first, int last)
{
    pipeline pl;
    stream_chunk c;
    memset(&c, 0, sizeof c);
    const int keep = a->sc->out_obj != NULL;
    int code = pl_init(&pl, a, out_base, first, last, 1);
    if (code == EXIT_OK) code = alloc_chunk(a, &c, keep, chunk_frames(a, keep, last - first + 1));
    if (code == EXIT_OK) code = pl_open_outputs(&pl, first);
    if (code == EXIT_OK) code = pl_start_writer(&pl, 0, o, 0);
    if (code == EXIT_OK) {
        pl.model_pc2_written = !keep;
        cli_note(o, "animate: streamed run, %d frame%s per chunk%s\n", c.capacity, c.capacity == 1 ? "" : "s",
                 keep ? " (OBJ outputs keep whole frames)" : "");
        struct sigaction old_int, old_term;
        anim_install_signals(&old_int, &old_term);
        progress_line prog = {!o->quiet && isatty(2), cli_now(), 0, 0};
        pl.t0 = cli_now();
        stream_frames(&pl, &c, first, last, &prog);
        pl.t1 = cli_now();
        anim_restore_signals(&old_int, &old_term);
        if (prog.shown) show_progress_line(&prog, pl.done_count, pl.total, 1);
        code = pl_finish(&pl, o, code, first, last);
    }
    free_chunk(a, &c);
    pl_free(&pl);
    return code;
}
