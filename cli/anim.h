/* `cagedeform animate`: the engine (cage, models, solver, evaluation), the
 * output pipeline (writer threads) and the streamed run, shared by
 * anim_engine.c, anim_writer.c, anim_pipeline.c, anim_stream.c and
 * animate.c (the commands). */
#ifndef CD_CLI_ANIM_H
#define CD_CLI_ANIM_H
#include "autocage_cmd.h"
#include "common.h"
#include "pc2.h"
#include "scene.h"
#include <pthread.h>
#include <signal.h>

#define BATCH 8 /* frames per batch (aligned to scene frame numbers) */
#define BLK 256 /* points per block of the affine kernel */

enum { EVAL_AUTO, EVAL_DIRECT, EVAL_AFFINE, EVAL_NONE /* positions by anim_model_positions only */ };
enum { MODE_DIRECT, MODE_AFFINE_SEPARABLE, MODE_AFFINE_GENERAL };

typedef struct anim_model {
    const scene_model *sm;
    cd_mesh *mesh;         /* NULL for a bind-file-only model */
    cd_binding *binding;   /* NULL for a streamed model */
    int streamed;          /* evaluated without the weight matrix (cd_evaluate_streamed) */
    cd_handle_binding *hb; /* a handle-space bind file: posed through the affine fields only */
    int64_t n;
    size_t npad; /* n rounded up to BLK */
    float *base; /* affine: 3 planar arrays of npad (x, y, z) */
    float *resp; /* separable: handles x npad; general: 3 handles x 3 x npad */
} anim_model;

typedef struct anim {
    const char *command; /* "animate" or "render", for messages */
    scene *sc;
    cd_context *ctx;
    cli_options *o;
    cli_mesh cm; /* the cage file (topology as in the file) */
    cd_cage *cage;
    int32_t m;          /* cage vertices */
    const double *rest; /* rest cage */
    cd_solver *solver;
    double *rest_targets; /* handles x 3 */
    anim_model *models;
    int nm;
    int mode;
    int streamed; /* some model is streamed */
} anim;

/* Engine (anim_engine.c).  anim_open loads the cage and the models, binds
 * (or decides to stream), builds the solver; nothing is written.  Returns
 * an exit code (message printed). */
int anim_open(anim *a, scene *sc, cd_context *ctx, cli_options *o, int eval, const cli_autocage_args *ac);
void anim_close(anim *a);
/* The deformed cage of a frame into cage (m x 3); targets (handles x 3). */
cd_status anim_cage(anim *a, int frame, double *targets, double *cage);
/* count frames from `frame` on (dense or affine models only): cages
 * (count x m x 3) and model positions (per model count x n x 3 floats). */
cd_status anim_frames(anim *a, int frame, int count, double *cages, float **model_out, double *targets, float *d,
                      int *failed_frame);
/* One model's positions (double) for one frame's cage and handle targets: dense, streamed or posed. */
cd_status anim_model_positions(anim *a, const anim_model *am, const double *cage, const double *targets, double *pos);
const char *anim_mode_name(const anim *a);
/* Model triangles: the mesh's, else the bind file's. */
const int32_t *anim_model_triangles(const anim_model *am, int32_t *count);

/* Handle-space bind files in scenes (anim_handles.c): load and check
 * against the scene; the binding's responses as the model's affine fields. */
int anim_load_handle_binding(anim *a, int i);
int anim_handle_fields(anim *a, anim_model *am, int separable);

/* Output pipeline (anim_writer.c, anim_pipeline.c). */
typedef struct batch_buf {
    int index; /* run index of the first frame */
    int frame; /* its frame number */
    int count;
    float **model; /* per model count x n x 3 */
    double *cage;  /* count x m x 3 */
} batch_buf;

typedef struct pipeline pipeline;

typedef struct writer {
    pipeline *pl;
    int id;
    pthread_t thread;
    int started;
    cd_context *ctx;
    cd_mesh **meshes; /* per model: the mesh this writer saves through */
    int own_meshes;
    double *dbuf; /* largest model x 3 */
    float *cbuf;  /* cage x 3 floats */
} writer;

struct pipeline {
    anim *a;
    const char *out_base;
    int first_index_frame; /* frame number of run index 0 */
    int total;             /* frames in the run */
    pthread_mutex_t mu;
    pthread_cond_t cv; /* any change */
    batch_buf *bufs;
    int nbufs;
    int *work, work_head, work_count;
    int *free_list, free_count;
    int closing;
    int stop;            /* an error: stop everything */
    unsigned char *done; /* per run index */
    int done_count;
    int err_frame;
    char err_msg[4096];
    cd_status err_st;
    pc2_writer *pc2; /* per model (if outputs.pc2) */
    pc2_writer cage_pc2;
    int have_pc2, have_cage_pc2;
    int model_pc2_written; /* the streamed run wrote the models' samples already */
    int obj_dir_per_frame, cage_dir_per_frame;
    writer *writers;
    int nwriters;
    double t0, t1; /* computing started, writers joined */
};

extern volatile sig_atomic_t anim_interrupted;
void anim_install_signals(struct sigaction *old_int, struct sigaction *old_term);
void anim_restore_signals(const struct sigaction *old_int, const struct sigaction *old_term);
void pl_fail(pipeline *pl, int frame, cd_status st, const char *msg);
int make_parent_dirs(const char *path, char *err, size_t n);
/* Writes frame f of batch b (OBJ files, PC2 samples, cage outputs) and marks it done. */
int write_frame(writer *w, const batch_buf *b, int f);
void *writer_main(void *arg);

typedef struct progress_line {
    int on;
    double t0, last;
    int shown;
} progress_line;
void show_progress_line(progress_line *p, int done, int total, int final);

/* Pipeline steps (anim_pipeline.c), shared with the streamed run. */
int pl_init(pipeline *pl, anim *a, const char *out_base, int first, int last, int nwriters);
int pl_open_outputs(pipeline *pl, int first);
int pl_start_writer(pipeline *pl, int i, const cli_options *o, int threaded);
/* Finishes the point caches with the completed prefix of frames and says
 * what was done; returns the exit code. */
int pl_finish(pipeline *pl, const cli_options *o, int code, int first, int last);
void pl_free(pipeline *pl);
/* The run with writer threads (dense and affine models). */
int run_pipeline(anim *a, cli_options *o, const char *out_base, int first, int last, int nwriters);
/* The streamed run: all frames' cages first (in chunks), then each
 * streamed model tile by tile over a chunk of frames (anim_stream.c). */
int run_streamed(anim *a, cli_options *o, const char *out_base, int first, int last);
#endif
