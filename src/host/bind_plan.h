/* The host bind kernel's plan of a cage (bind_plan.c): the triangles in
 * chunks, each chunk with the vertex and edge records its first passes
 * compute into slots that its triangles and later chunks' read, so that a vertex's a = p - x
 * and |a|^2 are computed once for all its edges and triangles, and each
 * edge's angle (the costly part of a pair: a reciprocal square root and an
 * arctangent polynomial) once for both triangles that share it. */
#ifndef CD_HOST_BIND_PLAN_H
#define CD_HOST_BIND_PLAN_H
#include <stdint.h>

/* Slots: a tile's results, CD_TILE floats a row.  A vertex's slot holds a
 * = p - x (3 rows) and |a|^2, an edge's c = a x e (3 rows) and theta /
 * |c|; one pool of at most CD_BIND_SLOTS (96 KB for a tile).
 *
 * A plan uses CD_BIND_PLAN_SLOTS (26 KB): within any L1 data cache of 32
 * KB or more beside the triangles' records, the weight row's lines and the
 * edge pass's rows.  A constant, not the CPU's cache size: the plan decides
 * which triangle computes an edge's record, so the weights' last bits
 * depend on it, and they are the same on every machine of an instruction
 * set.  Single-thread kernel, ticks a pair (one process, alternating
 * plans): 104, 128 and 160 slots within 3% of each other on dragon-11264,
 * animal-808, smpl-woman-704, smpl-248, horse-98 and cactus-68;
 * dragon-11264 5.2-5.3 against 5.7-5.8 with the previous plan (separate
 * vertex and edge slots, 96 KB, every record freed at the end of its
 * chunk) and 5.47 with 384 slots. */
#define CD_BIND_SLOTS 384
#define CD_BIND_PLAN_SLOTS 104
#define CD_BIND_SLOT_ROWS 4

/* A vertex record: its position (relative to the cage centre) and slot,
 * as offsets in floats from the first slot's first row. */
typedef struct {
    float p[3];
    int32_t slot;
} cd_host_vertex;

/* An edge record, from vertex a to vertex b as the triangle that needed it
 * runs the edge: e = p_b - p_a and the slots of a, b and of the edge. */
typedef struct {
    float e[3];
    int32_t a, b, slot;
} cd_host_edge;

/* A triangle as the weights pass reads it: one 64-byte record. */
typedef struct {
    float normal[3];  /* N = e_0 x e_1, unnormalised */
    float near2;      /* tau^2 |N|^2 of the elevation test */
    float sign[3];    /* -0.0f where edge k runs against its record's direction */
    int32_t slot[3];  /* edge k's slot */
    int32_t vslot[3]; /* corner k's vertex slot */
    int32_t row[3];   /* corner k's weight row in floats from the tile's first (vertex x CD_TILE) */
} cd_host_tri;

struct cd_host_bind_plan {
    int32_t chunk_count;
    int32_t *chunk_tri;    /* chunk c: triangles chunk_tri[c] .. chunk_tri[c + 1] - 1 */
    int32_t *chunk_vertex; /* chunk c: vertex records chunk_vertex[c] .. chunk_vertex[c + 1] - 1 */
    int32_t *chunk_edge;   /* chunk c: edge records chunk_edge[c] .. chunk_edge[c + 1] - 1 */
    cd_host_vertex *vertices;
    cd_host_edge *edges;
    cd_host_tri *tris; /* one per triangle, in the cage's order */
    int64_t vertex_records, edge_records;
    int32_t slots; /* the slots its records use: 0 .. slots - 1 */
};

/* Slot s's first row, in floats from the first slot's. */
#define CD_BIND_SLOT_OFFSET(s) ((s)*CD_BIND_SLOT_ROWS * CD_TILE)
#endif
