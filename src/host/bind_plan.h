/* The host bind kernel's plan of a cage (bind_plan.c): the triangles in
 * chunks, each chunk with the edge records its first pass computes into
 * slots that its triangles (and later chunks' triangles) read, so that each
 * edge's angle (the costly part of a pair: a reciprocal square root, a
 * reciprocal and an arctangent) is computed once and used by both
 * triangles that share it, instead of once per triangle. */
#ifndef CD_HOST_BIND_PLAN_H
#define CD_HOST_BIND_PLAN_H
#include <stdint.h>

/* Edge slots: a tile's edge results (5 rows of 16 floats each, 320 bytes;
 * 80 KB in all) stay in L2 between the passes. */
#define CD_BIND_SLOTS 256
#define CD_BIND_SLOT_ROWS 5

/* An edge record, as packed for the chunk's first triangle that runs it
 * (floats relative to the cage centre): p_a (3), p_b (3), e = p_b - p_a (3). */
#define CD_EDGE_STRIDE 9

/* A triangle as the weights pass reads it: one 64-byte record. */
typedef struct {
    float p0[3];     /* its first corner */
    float normal[3]; /* N = e_0 x e_1, unnormalised */
    float near2;     /* tau^2 |N|^2 of the elevation test */
    float sign[3];   /* -0.0f where edge k runs against its record's direction */
    int32_t slot[3]; /* edge k's slot, in floats from the first (slot x rows x CD_TILE) */
    int32_t row[3];  /* corner k's weight row in floats from the tile's first (vertex x CD_TILE) */
} cd_host_tri;

struct cd_host_bind_plan {
    int32_t chunk_count;
    int32_t *chunk_tri;   /* chunk c: triangles chunk_tri[c] .. chunk_tri[c + 1] - 1 */
    int32_t *chunk_edge;  /* chunk c: edge records chunk_edge[c] .. chunk_edge[c + 1] - 1 */
    float *edges;         /* CD_EDGE_STRIDE floats per edge record */
    int32_t *record_slot; /* per edge record: the slot its first pass writes */
    cd_host_tri *tris;    /* one per triangle, in the cage's order */
    int64_t edge_records;
};
#endif
