/* animate's writers: OBJ frames, PC2 samples and cage outputs of a batch,
 * the writer threads, interruption and the progress line. */
#include "anim.h"
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* The double nearest to the shortest decimal that reads back as f (so the
 * OBJ text carries the PC2's float values in few digits). */
static double float_decimal(float f)
{
    static const double p10[19] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8, 1e9,
                                   1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18};
    if (f == 0 || !isfinite(f)) return (double)f;
    double a = fabs((double)f);
    if (a < 1e-9 || a >= 1e15) return (double)f;
    int e10 = 0; /* floor(log10(a)), give or take one: the loop below covers either */
    if (a >= 1)
        while (e10 < 15 && a >= p10[e10 + 1]) e10++;
    else
        while (e10 > -9 && a * p10[-e10] < 1) e10--;
    float fa = fabsf(f);
    for (int digits = 6; digits <= 10; digits++) {
        int k = digits - 1 - e10;
        if (k < 0) continue;
        if (k > 18) break;
        double s = a * p10[k];
        if (s >= 1e15) break;
        double d = (double)(int64_t)(s + 0.5) / p10[k];
        if ((float)d == fa) return f < 0 ? -d : d;
    }
    return (double)f;
}

volatile sig_atomic_t anim_interrupted;
static struct sigaction anim_old_hup; /* one run at a time per process */
static void on_signal(int sig)
{
    (void)sig;
    anim_interrupted = 1;
}

void anim_install_signals(struct sigaction *old_int, struct sigaction *old_term)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sa.sa_flags = SA_RESTART | SA_RESETHAND; /* a second Ctrl-C ends the process at once */
    sigemptyset(&sa.sa_mask);
    anim_interrupted = 0;
    sigaction(SIGINT, &sa, old_int);
    sigaction(SIGTERM, &sa, old_term);
    sigaction(SIGHUP, &sa, &anim_old_hup); /* a closed terminal or session: like SIGTERM */
}

void anim_restore_signals(const struct sigaction *old_int, const struct sigaction *old_term)
{
    sigaction(SIGINT, old_int, NULL);
    sigaction(SIGTERM, old_term, NULL);
    sigaction(SIGHUP, &anim_old_hup, NULL);
}

void pl_fail(pipeline *pl, int frame, cd_status st, const char *msg)
{
    pthread_mutex_lock(&pl->mu);
    if (!pl->stop || frame < pl->err_frame) {
        pl->err_frame = frame;
        pl->err_st = st;
        snprintf(pl->err_msg, sizeof pl->err_msg, "%s", msg);
    }
    pl->stop = 1;
    pthread_cond_broadcast(&pl->cv);
    pthread_mutex_unlock(&pl->mu);
}

/* mkdir -p of the directory part of path */
int make_parent_dirs(const char *path, char *err, size_t n)
{
    char buf[4096];
    snprintf(buf, sizeof buf, "%s", path);
    char *slash = strrchr(buf, '/');
    if (!slash || slash == buf) return 0;
    *slash = 0;
    for (char *p = buf + 1; *p; p++) {
        if (*p != '/') continue;
        *p = 0;
        if (mkdir(buf, 0777) != 0 && errno != EEXIST) {
            snprintf(err, n, "cannot create directory %.3000s: %s", buf, strerror(errno));
            return 1;
        }
        *p = '/';
    }
    if (mkdir(buf, 0777) != 0 && errno != EEXIST) {
        snprintf(err, n, "cannot create directory %.3000s: %s", buf, strerror(errno));
        return 1;
    }
    return 0;
}

int write_frame(writer *w, const batch_buf *b, int f)
{
    pipeline *pl = w->pl;
    anim *a = pl->a;
    const scene *sc = a->sc;
    int frame = b->frame + f, index = b->index + f;
    char path[4096], err[4096];
    const double *cage = b->cage + (size_t)f * 3 * (size_t)a->m;
    for (int mi = 0; mi < a->nm; mi++) {
        const anim_model *am = &a->models[mi];
        const float *pos = b->model[mi] ? b->model[mi] + (size_t)f * 3 * (size_t)am->n : NULL;
        if (pl->have_pc2 && !pl->model_pc2_written && pc2_write_sample(&pl->pc2[mi], index, pos, err, sizeof err)) {
            pl_fail(pl, frame, CD_ERR_IO, err);
            return 1;
        }
        if (sc->out_obj) {
            scene_output_path(sc->out_obj, pl->out_base, am->sm->name, frame, path, sizeof path);
            if (pl->obj_dir_per_frame && make_parent_dirs(path, err, sizeof err)) {
                pl_fail(pl, frame, CD_ERR_IO, err);
                return 1;
            }
            for (size_t i = 0; i < 3 * (size_t)am->n; i++) w->dbuf[i] = float_decimal(pos[i]);
            cd_status st;
            if (w->meshes[mi]) st = cd_mesh_save_obj(w->ctx, w->meshes[mi], w->dbuf, MESH_LEN(w->meshes[mi]), path);
            else {
                int32_t nt = 0;
                const int32_t *t = anim_model_triangles(am, &nt);
                st = cd_write_obj(w->ctx, path, w->dbuf, (int32_t)am->n, t, nt);
            }
            if (st != CD_OK) {
                pl_fail(pl, frame, st, cd_last_error(w->ctx));
                return 1;
            }
        }
    }
    if (sc->out_cage_obj) {
        scene_output_path(sc->out_cage_obj, pl->out_base, NULL, frame, path, sizeof path);
        if (pl->cage_dir_per_frame && make_parent_dirs(path, err, sizeof err)) {
            pl_fail(pl, frame, CD_ERR_IO, err);
            return 1;
        }
        cd_status st = cd_write_obj(w->ctx, path, cage, a->cm.vertex_count, a->cm.triangles, a->cm.triangle_count);
        if (st != CD_OK) {
            pl_fail(pl, frame, st, cd_last_error(w->ctx));
            return 1;
        }
    }
    if (pl->have_cage_pc2) {
        for (int32_t i = 0; i < 3 * a->m; i++) w->cbuf[i] = (float)cage[i];
        if (pc2_write_sample(&pl->cage_pc2, index, w->cbuf, err, sizeof err)) {
            pl_fail(pl, frame, CD_ERR_IO, err);
            return 1;
        }
    }
    pthread_mutex_lock(&pl->mu);
    pl->done[index] = 1;
    pl->done_count++;
    pthread_cond_broadcast(&pl->cv);
    pthread_mutex_unlock(&pl->mu);
    return 0;
}

void *writer_main(void *arg)
{
    writer *w = arg;
    pipeline *pl = w->pl;
    anim *a = pl->a;
    if (w->own_meshes) {
        /* a writer of its own needs meshes of its own (one thread per object) */
        for (int mi = 0; mi < a->nm; mi++) {
            if (!a->models[mi].mesh) continue;
            if (cd_mesh_load_obj(w->ctx, a->models[mi].sm->path, &w->meshes[mi]) != CD_OK) {
                pl_fail(pl, pl->first_index_frame, CD_ERR_IO, cd_last_error(w->ctx));
                break;
            }
        }
    }
    for (;;) {
        pthread_mutex_lock(&pl->mu);
        while (!pl->work_count && !pl->closing && !pl->stop) pthread_cond_wait(&pl->cv, &pl->mu);
        if (pl->stop || !pl->work_count) { /* error, or closed and drained */
            pthread_mutex_unlock(&pl->mu);
            break;
        }
        int bi = pl->work[pl->work_head];
        pl->work_head = (pl->work_head + 1) % pl->nbufs;
        pl->work_count--;
        pthread_mutex_unlock(&pl->mu);
        batch_buf *b = &pl->bufs[bi];
        for (int f = 0; f < b->count; f++) {
            pthread_mutex_lock(&pl->mu);
            int stop = pl->stop;
            pthread_mutex_unlock(&pl->mu);
            if (anim_interrupted || stop) break; /* stop after the current frame */
            if (write_frame(w, b, f)) break;
        }
        pthread_mutex_lock(&pl->mu);
        pl->free_list[pl->free_count++] = bi;
        pthread_cond_broadcast(&pl->cv);
        pthread_mutex_unlock(&pl->mu);
    }
    return NULL;
}

void show_progress_line(progress_line *p, int done, int total, int final)
{
    if (!p->on) return;
    double t = cli_now();
    if (!final && t - p->last < 0.2) return;
    if (!final && t - p->t0 < 0.5) return;
    p->last = t;
    double el = t - p->t0, fps = el > 0 ? done / el : 0;
    double left = fps > 0 ? (total - done) / fps : 0;
    fprintf(stderr, "\ranimate: %d/%d frames  %.1f frames/s  %.1f s left   ", done, total, fps, left);
    p->shown = 1;
    if (final) fprintf(stderr, "\n");
}
