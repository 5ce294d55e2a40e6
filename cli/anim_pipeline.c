/* animate's pipeline: frames computed in batches aligned to the scene's
 * frame numbers and handed to writer threads through a bounded queue of
 * batch buffers, so writing overlaps computing.  The steps (set-up, outputs,
 * writers, finishing the point caches) are shared with the streamed run. */
#include "anim.h"
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

int pl_init(pipeline *pl, anim *a, const char *out_base, int first, int last, int nwriters)
{
    memset(pl, 0, sizeof *pl);
    pl->a = a;
    pl->out_base = out_base;
    pl->first_index_frame = first;
    pl->total = last - first + 1;
    pl->err_frame = -1;
    pl->nwriters = nwriters;
    pthread_mutex_init(&pl->mu, NULL);
    pthread_cond_init(&pl->cv, NULL);
    pl->done = calloc((size_t)pl->total, 1);
    pl->pc2 = calloc((size_t)a->nm, sizeof *pl->pc2);
    pl->writers = calloc((size_t)nwriters, sizeof *pl->writers);
    if (!pl->done || !pl->pc2 || !pl->writers) {
        fprintf(stderr, "%s: out of memory for the frame buffers\n", cli_program);
        return EXIT_RESOURCE;
    }
    return EXIT_OK;
}

/* The bounded queue of batch buffers (BATCH frames each). */
static int pl_alloc_batches(pipeline *pl)
{
    anim *a = pl->a;
    pl->nbufs = pl->nwriters + 3;
    pl->bufs = calloc((size_t)pl->nbufs, sizeof *pl->bufs);
    pl->work = calloc((size_t)pl->nbufs, sizeof(int));
    pl->free_list = calloc((size_t)pl->nbufs, sizeof(int));
    int ok = pl->bufs && pl->work && pl->free_list;
    for (int i = 0; i < pl->nbufs && ok; i++) {
        batch_buf *b = &pl->bufs[i];
        b->model = calloc((size_t)a->nm, sizeof(float *));
        b->cage = malloc(sizeof(double) * BATCH * 3 * (size_t)a->m);
        ok = b->model && b->cage;
        for (int mi = 0; mi < a->nm && ok; mi++) {
            b->model[mi] = malloc(sizeof(float) * BATCH * 3 * (size_t)(a->models[mi].n ? a->models[mi].n : 1));
            ok = b->model[mi] != NULL;
        }
        pl->free_list[pl->free_count++] = i;
    }
    if (!ok) {
        fprintf(stderr, "%s: out of memory for the frame buffers\n", cli_program);
        return EXIT_RESOURCE;
    }
    return EXIT_OK;
}

static int dir_per_frame(const char *pattern)
{
    const char *s = pattern ? strrchr(pattern, '/') : NULL;
    return s && memchr(pattern, '{', (size_t)(s - pattern)) != NULL;
}

/* Output directories and point caches: from here on files appear. */
int pl_open_outputs(pipeline *pl, int first)
{
    anim *a = pl->a;
    const scene *sc = a->sc;
    char err[4096], path[4096];
    const char *patterns[4] = {sc->out_pc2, sc->out_obj, sc->out_cage_obj, sc->out_cage_pc2};
    for (int k = 0; k < 4; k++) {
        if (!patterns[k]) continue;
        for (int mi = 0; mi < (k <= 1 ? a->nm : 1); mi++) {
            scene_output_path(patterns[k], pl->out_base, a->models[mi].sm->name, first, path, sizeof path);
            if (make_parent_dirs(path, err, sizeof err)) {
                fprintf(stderr, "%s: %s\n", cli_program, err);
                return EXIT_RESOURCE;
            }
        }
    }
    pl->obj_dir_per_frame = dir_per_frame(sc->out_obj);
    pl->cage_dir_per_frame = dir_per_frame(sc->out_cage_obj);
    if (sc->out_pc2) {
        for (int mi = 0; mi < a->nm; mi++) {
            scene_output_path(sc->out_pc2, pl->out_base, a->models[mi].sm->name, first, path, sizeof path);
            if (pc2_create(&pl->pc2[mi], path, (int32_t)a->models[mi].n, (float)first, 1.0f, err, sizeof err)) {
                fprintf(stderr, "%s: %s\n", cli_program, err);
                for (int k = 0; k < mi; k++) pc2_abort(&pl->pc2[k]);
                return EXIT_RESOURCE;
            }
        }
        pl->have_pc2 = 1;
    }
    if (sc->out_cage_pc2) {
        scene_output_path(sc->out_cage_pc2, pl->out_base, NULL, first, path, sizeof path);
        if (pc2_create(&pl->cage_pc2, path, a->m, (float)first, 1.0f, err, sizeof err)) {
            fprintf(stderr, "%s: %s\n", cli_program, err);
            if (pl->have_pc2)
                for (int k = 0; k < a->nm; k++) pc2_abort(&pl->pc2[k]);
            pl->have_pc2 = 0;
            return EXIT_RESOURCE;
        }
        pl->have_cage_pc2 = 1;
    }
    return EXIT_OK;
}

/* Writer i: its context, buffers and meshes; a thread of its own if threaded. */
int pl_start_writer(pipeline *pl, int i, const cli_options *o, int threaded)
{
    anim *a = pl->a;
    const scene *sc = a->sc;
    writer *w = &pl->writers[i];
    w->pl = pl;
    w->id = i;
    cd_context_options co = o->ctx;
    co.progress = NULL;
    co.log = NULL;
    char cerr[512];
    size_t maxn = 1;
    for (int mi = 0; mi < a->nm; mi++)
        if ((size_t)a->models[mi].n > maxn) maxn = (size_t)a->models[mi].n;
    w->meshes = calloc((size_t)a->nm, sizeof(cd_mesh *));
    w->dbuf = sc->out_obj ? malloc(sizeof(double) * 3 * maxn) : NULL;
    w->cbuf = malloc(sizeof(float) * 3 * (size_t)a->m);
    if (!w->meshes || !w->cbuf || (sc->out_obj && !w->dbuf) ||
        cd_context_create(&co, &w->ctx, cerr, sizeof cerr) != CD_OK) {
        fprintf(stderr, "%s: cannot start writer %d\n", cli_program, i);
        return EXIT_RESOURCE;
    }
    w->own_meshes = i > 0 && sc->out_obj != NULL;
    if (!w->own_meshes)
        for (int mi = 0; mi < a->nm; mi++) w->meshes[mi] = a->models[mi].mesh;
    if (!threaded) return EXIT_OK;
    if (pthread_create(&w->thread, NULL, writer_main, w) != 0) {
        fprintf(stderr, "%s: cannot start writer thread %d\n", cli_program, i);
        return EXIT_RESOURCE;
    }
    w->started = 1;
    return EXIT_OK;
}

/* Waits up to 0.2 s for a change (pl->mu held), updating the progress line. */
static void pl_wait(pipeline *pl, progress_line *prog)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    ts.tv_nsec += 200000000L;
    if (ts.tv_nsec >= 1000000000L) {
        ts.tv_sec++;
        ts.tv_nsec -= 1000000000L;
    }
    pthread_cond_timedwait(&pl->cv, &pl->mu, &ts);
    int dc = pl->done_count;
    pthread_mutex_unlock(&pl->mu);
    show_progress_line(prog, dc, pl->total, 0);
    pthread_mutex_lock(&pl->mu);
}

/* A batch whose positions overflow float (a PC2 would hold inf): bad
 * input, with the frame in *frame and the vertex in msg. */
static int overflowed(const anim *a, const batch_buf *b, int *frame, char *msg, size_t n)
{
    for (int mi = 0; mi < a->nm; mi++) {
        size_t per = 3 * (size_t)a->models[mi].n;
        int64_t i = cli_first_nonfinite_float(b->model[mi], per * (size_t)b->count);
        if (i < 0) continue;
        *frame = b->frame + (int)(i / (int64_t)per);
        int64_t v = i % (int64_t)per;
        snprintf(msg, n,
                 "vertex %lld of model %s is not finite (coordinate %c overflows float): the deformed cage "
                 "is too large",
                 (long long)(v / 3), a->models[mi].sm->name, "xyz"[v % 3]);
        return 1;
    }
    return 0;
}

/* Computes batch after batch into free buffers and queues them for the writers. */
static void pl_compute(pipeline *pl, int first, int last, progress_line *prog)
{
    anim *a = pl->a;
    const scene *sc = a->sc;
    double *targets = malloc(sizeof(double) * BATCH * 3 * (size_t)sc->handle_count);
    float *d = malloc(sizeof(float) * BATCH * 3 * (size_t)sc->handle_count);
    if (!targets || !d) {
        free(targets);
        free(d);
        pl_fail(pl, first, CD_ERR_MEMORY, "out of memory for the handle targets");
        return;
    }
    for (int next = first; next <= last;) {
        /* batches aligned to the scene's frame numbers */
        int off = (next - sc->start) % BATCH;
        int count = BATCH - off;
        if (next + count - 1 > last) count = last - next + 1;
        pthread_mutex_lock(&pl->mu);
        while (!pl->free_count && !pl->stop && !anim_interrupted) pl_wait(pl, prog);
        if (pl->stop || anim_interrupted) {
            pthread_mutex_unlock(&pl->mu);
            break;
        }
        int bi = pl->free_list[--pl->free_count];
        int dc = pl->done_count;
        pthread_mutex_unlock(&pl->mu);
        show_progress_line(prog, dc, pl->total, 0);
        batch_buf *b = &pl->bufs[bi];
        b->index = next - first;
        b->frame = next;
        b->count = count;
        int failed = next;
        cd_status st = anim_frames(a, next, count, b->cage, b->model, targets, d, &failed);
        char omsg[512];
        int over = st == CD_OK && overflowed(a, b, &failed, omsg, sizeof omsg);
        if (over) st = CD_ERR_INPUT;
        pthread_mutex_lock(&pl->mu);
        if (st != CD_OK) {
            pl->free_list[pl->free_count++] = bi;
            pthread_mutex_unlock(&pl->mu);
            pl_fail(pl, failed, st, over ? omsg : cd_last_error(a->ctx));
            break;
        }
        pl->work[(pl->work_head + pl->work_count) % pl->nbufs] = bi;
        pl->work_count++;
        pthread_cond_broadcast(&pl->cv);
        pthread_mutex_unlock(&pl->mu);
        next += count;
    }
    free(targets);
    free(d);
}

/* Lets the writers drain the queue, then joins them. */
static void pl_drain(pipeline *pl, progress_line *prog)
{
    pthread_mutex_lock(&pl->mu);
    pl->closing = 1;
    pthread_cond_broadcast(&pl->cv);
    while ((pl->work_count || pl->free_count < pl->nbufs) && !pl->stop) pl_wait(pl, prog);
    pthread_mutex_unlock(&pl->mu);
    for (int i = 0; i < pl->nwriters; i++)
        if (pl->writers[i].started) pthread_join(pl->writers[i].thread, NULL);
}

static int pl_finish_caches(pipeline *pl, int prefix, int *code, int *complete, int *failed)
{
    char err[4096];
    int wrote = 0;
    for (int mi = 0; pl->have_pc2 && mi < pl->a->nm; mi++) {
        if (pc2_finish(&pl->pc2[mi], prefix, err, sizeof err)) {
            fprintf(stderr, "%s: %s\n", cli_program, err);
            if (*code == EXIT_OK) *code = EXIT_RESOURCE;
            *complete = 0;
            *failed = 1;
        } else if (prefix > 0) wrote = 1;
    }
    if (pl->have_cage_pc2) {
        if (pc2_finish(&pl->cage_pc2, prefix, err, sizeof err)) {
            fprintf(stderr, "%s: %s\n", cli_program, err);
            if (*code == EXIT_OK) *code = EXIT_RESOURCE;
            *complete = 0;
            *failed = 1;
        } else if (prefix > 0) wrote = 1;
    }
    pl->have_pc2 = pl->have_cage_pc2 = 0;
    return wrote;
}

int pl_finish(pipeline *pl, const cli_options *o, int code, int first, int last)
{
    const scene *sc = pl->a->sc;
    int prefix = 0;
    while (prefix < pl->total && pl->done[prefix]) prefix++;
    int complete = prefix == pl->total && code == EXIT_OK && !pl->stop;
    /* point caches: whole, or (after an error or a signal) the finished frames from the first on */
    int pc2_failed = 0;
    int wrote_pc2 = pl_finish_caches(pl, prefix, &code, &complete, &pc2_failed);
    if (pl->stop && pl->err_frame >= 0) {
        fprintf(stderr, "%s: animate: frame %d failed: %s\n", cli_program, pl->err_frame, pl->err_msg);
        if (code == EXIT_OK) code = cli_exit_code(pl->err_st);
    }
    if (code == EXIT_OK && anim_interrupted && !complete) {
        fprintf(stderr, "%s: animate: interrupted after %d of %d frames\n", cli_program, pl->done_count, pl->total);
        code = EXIT_CANCELLED;
    }
    if (!complete && pc2_failed) {
        /* a point cache that could not be finished holds nothing: the
         * whole range must run again (OBJ frames written so far are whole) */
        fprintf(stderr, "%s: animate: %s; rerun with --frames %d:%d\n", cli_program,
                prefix > 0 ? "the point caches could not be written (the OBJ frames written are whole)"
                           : "no frame was completed; no point cache was written",
                first, last);
    } else if (!complete) {
        if (prefix > 0)
            fprintf(stderr, "%s: animate: frames %d to %d are complete%s; continue with --frames %d:%d%s\n",
                    cli_program, first, first + prefix - 1, wrote_pc2 ? " (the point caches hold exactly these)" : "",
                    first + prefix, last, wrote_pc2 ? " and join the caches with pc2-merge" : "");
        else
            fprintf(stderr, "%s: animate: no frame was completed%s\n", cli_program,
                    sc->out_pc2 || sc->out_cage_pc2 ? "; no point cache was written" : "");
    } else {
        double el = pl->t1 - pl->t0;
        cli_note(o, "animate: %d frames in %.3f s (%.1f frames/s), %d writer thread%s, evaluation %s\n", pl->total, el,
                 el > 0 ? pl->total / el : 0, pl->nwriters, pl->nwriters == 1 ? "" : "s", anim_mode_name(pl->a));
    }
    return code;
}

void pl_free(pipeline *pl)
{
    anim *a = pl->a;
    if (pl->have_pc2)
        for (int k = 0; k < a->nm; k++) pc2_abort(&pl->pc2[k]);
    if (pl->have_cage_pc2) pc2_abort(&pl->cage_pc2);
    for (int i = 0; pl->writers && i < pl->nwriters; i++) {
        writer *w = &pl->writers[i];
        if (w->own_meshes && w->meshes)
            for (int mi = 0; mi < a->nm; mi++) cd_mesh_destroy(w->meshes[mi]);
        free(w->meshes);
        free(w->dbuf);
        free(w->cbuf);
        cd_context_destroy(w->ctx);
    }
    for (int i = 0; pl->bufs && i < pl->nbufs; i++) {
        if (pl->bufs[i].model)
            for (int mi = 0; mi < a->nm; mi++) free(pl->bufs[i].model[mi]);
        free(pl->bufs[i].model);
        free(pl->bufs[i].cage);
    }
    free(pl->bufs);
    free(pl->work);
    free(pl->free_list);
    free(pl->done);
    free(pl->pc2);
    free(pl->writers);
    pthread_mutex_destroy(&pl->mu);
    pthread_cond_destroy(&pl->cv);
}

int run_pipeline(anim *a, cli_options *o, const char *out_base, int first, int last, int nwriters)
{
    pipeline pl;
    int code = pl_init(&pl, a, out_base, first, last, nwriters);
    if (code == EXIT_OK) code = pl_alloc_batches(&pl);
    if (code == EXIT_OK) code = pl_open_outputs(&pl, first);
    for (int i = 0; i < nwriters && code == EXIT_OK; i++) code = pl_start_writer(&pl, i, o, 1);
    if (code == EXIT_OK) {
        struct sigaction old_int, old_term;
        anim_install_signals(&old_int, &old_term);
        progress_line prog = {!o->quiet && isatty(2), cli_now(), 0, 0};
        pl.t0 = cli_now();
        pl_compute(&pl, first, last, &prog);
        pl_drain(&pl, &prog);
        pl.t1 = cli_now();
        anim_restore_signals(&old_int, &old_term);
        if (prog.shown) show_progress_line(&prog, pl.done_count, pl.total, 1);
        code = pl_finish(&pl, o, code, first, last);
    } else {
        /* writers already started stop at once; nothing was computed */
        pl_fail(&pl, first, CD_ERR_INTERNAL, "set-up failed");
        for (int i = 0; i < nwriters; i++)
            if (pl.writers && pl.writers[i].started) pthread_join(pl.writers[i].thread, NULL);
    }
    pl_free(&pl);
    return code;
}
