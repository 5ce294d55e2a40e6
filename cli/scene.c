/* Scene files: parsing and validation (cJSON), keyframe evaluation.
 * Every message names the file and the JSON path of the problem, e.g.
 * "scene.json: groups[1].keys[0].rotate: expected an array of 3 numbers". */
#include "scene.h"
#include "common.h"
#include "input.h"
#include <cjson/cJSON.h>
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define MAX_FRAME 999999999

typedef struct parser {
    const char *file;
    const char *dir;
    char *err;
    size_t err_size;
} parser;

static int failf(parser *p, const char *path, const char *fmt, ...)
{
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (path && path[0]) snprintf(p->err, p->err_size, "%s: %s: %s", p->file, path, msg);
    else snprintf(p->err, p->err_size, "%s: %s", p->file, msg);
    return 1;
}

static char *dupstr(const char *s)
{
    if (!s) return NULL;
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d) memcpy(d, s, n);
    return d;
}

/* dir + "/" + path unless path is absolute or dir is "." */
static char *resolve(const char *dir, const char *path)
{
    if (path[0] == '/' || !dir || !strcmp(dir, ".") || !dir[0]) return dupstr(path);
    size_t n = strlen(dir) + strlen(path) + 2;
    char *r = malloc(n);
    if (r) snprintf(r, n, "%s/%s", dir, path);
    return r;
}

static const char *type_name(const cJSON *v)
{
    if (cJSON_IsNull(v)) return "null";
    if (cJSON_IsBool(v)) return "a boolean";
    if (cJSON_IsNumber(v)) return "a number";
    if (cJSON_IsString(v)) return "a string";
    if (cJSON_IsArray(v)) return "an array";
    if (cJSON_IsObject(v)) return "an object";
    return "an invalid value";
}

/* Levenshtein distance, small strings only (suggestions for typos). */
static int edit_distance(const char *a, const char *b)
{
    size_t la = strlen(a), lb = strlen(b);
    if (la > 30 || lb > 30) return 99;
    int d[32][32];
    for (size_t i = 0; i <= la; i++) d[i][0] = (int)i;
    for (size_t j = 0; j <= lb; j++) d[0][j] = (int)j;
    for (size_t i = 1; i <= la; i++)
        for (size_t j = 1; j <= lb; j++) {
            int c = d[i - 1][j - 1] + (tolower((unsigned char)a[i - 1]) != tolower((unsigned char)b[j - 1]));
            if (d[i - 1][j] + 1 < c) c = d[i - 1][j] + 1;
            if (d[i][j - 1] + 1 < c) c = d[i][j - 1] + 1;
            d[i][j] = c;
        }
    return d[la][lb];
}

/* Refuses unknown and repeated keys.  known is NULL-terminated; "comment"
 * is accepted everywhere. */
static int check_keys(parser *p, const char *path, const cJSON *obj, const char *const *known)
{
    for (const cJSON *c = obj->child; c; c = c->next) {
        const char *k = c->string ? c->string : "";
        for (const cJSON *d = obj->child; d != c; d = d->next)
            if (d->string && !strcmp(d->string, k)) return failf(p, path, "key \"%s\" appears twice", k);
        if (!strcmp(k, "comment")) continue;
        int found = 0;
        for (int i = 0; known[i]; i++)
            if (!strcmp(known[i], k)) found = 1;
        if (found) continue;
        char list[512] = "";
        const char *best = NULL;
        int best_d = 3;
        for (int i = 0; known[i]; i++) {
            size_t l = strlen(list);
            snprintf(list + l, sizeof list - l, "%s%s", i ? ", " : "", known[i]);
            int e = edit_distance(k, known[i]);
            if (e < best_d) {
                best_d = e;
                best = known[i];
            }
        }
        if (best) return failf(p, path, "unknown key \"%s\" (did you mean \"%s\"? known keys: %s)", k, best, list);
        return failf(p, path, "unknown key \"%s\" (known keys: %s)", k, list);
    }
    return 0;
}

static void join_path(char *out, size_t n, const char *path, const char *key)
{
    size_t o = 0, lp = path ? strlen(path) : 0, lk = strlen(key);
    if (lp && lp + 1 < n) {
        memcpy(out, path, lp);
        out[lp] = '.';
        o = lp + 1;
    }
    if (o + lk >= n) lk = n - o - 1;
    memcpy(out + o, key, lk);
    out[o + lk] = 0;
}

static int get_number(parser *p, const char *path, const cJSON *v, double *out)
{
    if (!cJSON_IsNumber(v)) return failf(p, path, "expected a number, found %s", type_name(v));
    if (!isfinite(v->valuedouble)) return failf(p, path, "the number is not finite");
    *out = v->valuedouble;
    return 0;
}

static int get_int(parser *p, const char *path, const cJSON *v, int lo, int hi, int *out)
{
    if (!cJSON_IsNumber(v)) return failf(p, path, "expected an integer, found %s", type_name(v));
    double d = v->valuedouble;
    if (!isfinite(d) || d != floor(d)) return failf(p, path, "expected an integer, found %.17g", d);
    if (d < lo || d > hi) return failf(p, path, "%.17g is out of range (%d to %d)", d, lo, hi);
    *out = (int)d;
    return 0;
}

static int get_vec3(parser *p, const char *path, const cJSON *v, double out[3])
{
    if (!cJSON_IsArray(v) || cJSON_GetArraySize(v) != 3) return failf(p, path, "expected an array of 3 numbers");
    int i = 0;
    for (const cJSON *c = v->child; c; c = c->next, i++) {
        if (!cJSON_IsNumber(c) || !isfinite(c->valuedouble))
            return failf(p, path, "expected an array of 3 numbers (element %d is %s)", i,
                         cJSON_IsNumber(c) ? "not finite" : type_name(c));
        out[i] = c->valuedouble;
    }
    return 0;
}

static int get_string(parser *p, const char *path, const cJSON *v, const char **out)
{
    if (!cJSON_IsString(v) || !v->valuestring) return failf(p, path, "expected a string, found %s", type_name(v));
    if (!v->valuestring[0]) return failf(p, path, "the string is empty");
    *out = v->valuestring;
    return 0;
}

static int get_choice(parser *p, const char *path, const cJSON *v, const char *const *choices, int *out)
{
    const char *s;
    if (get_string(p, path, v, &s)) return 1;
    char list[256] = "";
    for (int i = 0; choices[i]; i++) {
        if (!strcmp(s, choices[i])) {
            *out = i;
            return 0;
        }
        size_t l = strlen(list);
        snprintf(list + l, sizeof list - l, "%s\"%s\"", i ? " or " : "", choices[i]);
    }
    return failf(p, path, "\"%s\" is not one of %s", s, list);
}

/* ------------------------------------------------------------------ */

static int parse_solver(parser *p, const cJSON *v, cd_solver_options *o)
{
    static const char *const known[] = {"method", "laplacian", "weight", "exact", "iterations", "tolerance", NULL};
    static const char *const methods[] = {"laplacian", "arap", NULL};
    static const char *const laplacians[] = {"uniform", "cotan", NULL};
    if (!cJSON_IsObject(v)) return failf(p, "solver", "expected an object, found %s", type_name(v));
    if (check_keys(p, "solver", v, known)) return 1;
    const cJSON *c;
    int k;
    if ((c = cJSON_GetObjectItemCaseSensitive(v, "method"))) {
        if (get_choice(p, "solver.method", c, methods, &k)) return 1;
        o->method = k ? CD_METHOD_ARAP : CD_METHOD_LAPLACIAN;
    }
    if ((c = cJSON_GetObjectItemCaseSensitive(v, "laplacian"))) {
        if (get_choice(p, "solver.laplacian", c, laplacians, &k)) return 1;
        o->laplacian = k ? CD_LAPLACIAN_COTAN : CD_LAPLACIAN_UNIFORM;
    }
    if ((c = cJSON_GetObjectItemCaseSensitive(v, "weight"))) {
        if (get_number(p, "solver.weight", c, &o->weight)) return 1;
        if (!(o->weight > 0) || !(o->weight * o->weight > 0) || !isfinite(o->weight * o->weight))
            return failf(p, "solver.weight", "must be positive, with a finite square (%g)", o->weight);
    }
    if ((c = cJSON_GetObjectItemCaseSensitive(v, "exact"))) {
        if (!cJSON_IsBool(c)) return failf(p, "solver.exact", "expected true or false, found %s", type_name(c));
        o->exact = cJSON_IsTrue(c);
    }
    if ((c = cJSON_GetObjectItemCaseSensitive(v, "iterations")))
        if (get_int(p, "solver.iterations", c, 1, 1000000, &o->arap_iterations)) return 1;
    if ((c = cJSON_GetObjectItemCaseSensitive(v, "tolerance"))) {
        if (get_number(p, "solver.tolerance", c, &o->arap_tolerance)) return 1;
        if (o->arap_tolerance < 0) return failf(p, "solver.tolerance", "must not be negative");
    }
    return 0;
}

static char *default_name(const char *path)
{
    const char *b = strrchr(path, '/');
    b = b ? b + 1 : path;
    const char *dot = strrchr(b, '.');
    size_t n = dot && dot != b ? (size_t)(dot - b) : strlen(b);
    char *r = malloc(n + 1);
    if (r) {
        memcpy(r, b, n);
        r[n] = 0;
    }
    return r;
}

/* 1 if s is valid UTF-8 (no overlong forms, surrogates or code points past U+10FFFF). */
static int valid_utf8(const unsigned char *s)
{
    while (*s) {
        const unsigned c = *s++;
        const int more = c < 0x80 ? 0 : (c & 0xE0) == 0xC0 ? 1 : (c & 0xF0) == 0xE0 ? 2 : (c & 0xF8) == 0xF0 ? 3 : -1;
        if (more < 0 || (more == 1 && c < 0xC2)) return 0;
        unsigned cp = more == 1 ? c & 0x1F : more == 2 ? c & 0x0F : c & 0x07;
        for (int k = 0; k < more; k++, s++) {
            if ((*s & 0xC0) != 0x80) return 0;
            cp = (cp << 6) | (*s & 0x3F);
        }
        if ((more == 2 && (cp < 0x800 || (cp >= 0xD800 && cp <= 0xDFFF))) ||
            (more == 3 && (cp < 0x10000 || cp > 0x10FFFF)))
            return 0;
    }
    return 1;
}

/* A model's name goes into file names ({model}): one path component of
 * printable UTF-8, not "." or "..", no '/' or braces. */
static int check_model_name(parser *p, const char *path, const char *s)
{
    if (!strcmp(s, ".") || !strcmp(s, ".."))
        return failf(p, path, "\"%s\" cannot be a model's name: it would name a folder in file names", s);
    for (const char *q = s; *q; q++)
        if (*q == '/' || *q == '{' || *q == '}' || (unsigned char)*q < 32 || *q == 127)
            return failf(p, path, "\"%s\" cannot be used in file names (no '/', '{', '}' or control characters)", s);
    if (!valid_utf8((const unsigned char *)s)) return failf(p, path, "the name is not valid UTF-8");
    return 0;
}

static int parse_models(parser *p, const cJSON *v, scene *sc)
{
    static const char *const known[] = {"path", "bind", "name", NULL};
    if (!cJSON_IsArray(v)) return failf(p, "models", "expected an array of objects, found %s", type_name(v));
    int n = cJSON_GetArraySize(v);
    if (n == 0) return failf(p, "models", "at least one model is needed");
    sc->models = calloc((size_t)n, sizeof *sc->models);
    if (!sc->models) return failf(p, "models", "out of memory");
    sc->model_count = n;
    int i = 0;
    for (const cJSON *m = v->child; m; m = m->next, i++) {
        char path[64], sub[96];
        snprintf(path, sizeof path, "models[%d]", i);
        scene_model *md = &sc->models[i];
        if (cJSON_IsString(m)) { /* shorthand: "model.obj" */
            const char *s;
            if (get_string(p, path, m, &s)) return 1;
            md->path = resolve(p->dir, s);
            md->name = default_name(s);
        } else {
            if (!cJSON_IsObject(m)) return failf(p, path, "expected an object or a path, found %s", type_name(m));
            if (check_keys(p, path, m, known)) return 1;
            const cJSON *c;
            const char *s;
            if ((c = cJSON_GetObjectItemCaseSensitive(m, "path"))) {
                join_path(sub, sizeof sub, path, "path");
                if (get_string(p, sub, c, &s)) return 1;
                md->path = resolve(p->dir, s);
            }
            if ((c = cJSON_GetObjectItemCaseSensitive(m, "bind")) && !cJSON_IsNull(c)) {
                join_path(sub, sizeof sub, path, "bind");
                if (get_string(p, sub, c, &s)) return 1;
                md->bind = resolve(p->dir, s);
            }
            if (!md->path && !md->bind) return failf(p, path, "needs \"path\" (an OBJ file) or \"bind\" (a .cgb file)");
            if ((c = cJSON_GetObjectItemCaseSensitive(m, "name"))) {
                join_path(sub, sizeof sub, path, "name");
                if (get_string(p, sub, c, &s) || check_model_name(p, sub, s)) return 1;
                md->name = dupstr(s);
            } else {
                c = cJSON_GetObjectItemCaseSensitive(m, md->path ? "path" : "bind");
                md->name = default_name(c->valuestring);
            }
        }
        if ((md->path == NULL && md->bind == NULL) || !md->name) return failf(p, path, "out of memory");
        if (check_model_name(p, path, md->name)) return 1; /* a name taken from the file's (an explicit one: above) */
        for (int j = 0; j < i; j++)
            if (!strcmp(sc->models[j].name, md->name))
                return failf(p, path, "models[%d] already has the name \"%s\": give each model a different \"name\"", j,
                             md->name);
    }
    return 0;
}

static int parse_rotate(parser *p, const char *path, const cJSON *v, scene_group *g, scene_key *k)
{
    static const char *const known[] = {"axis", "angle", "euler", "order", NULL};
    int form;
    char order[4] = "xyz";
    if (cJSON_IsArray(v)) { /* shorthand: Euler angles, order xyz */
        if (get_vec3(p, path, v, k->euler)) return 1;
        form = SCENE_ROT_EULER;
    } else if (cJSON_IsObject(v)) {
        if (check_keys(p, path, v, known)) return 1;
        const cJSON *axis = cJSON_GetObjectItemCaseSensitive(v, "axis");
        const cJSON *angle = cJSON_GetObjectItemCaseSensitive(v, "angle");
        const cJSON *euler = cJSON_GetObjectItemCaseSensitive(v, "euler");
        const cJSON *ord = cJSON_GetObjectItemCaseSensitive(v, "order");
        char sub[160];
        if (euler && (axis || angle))
            return failf(p, path, "give either \"axis\" and \"angle\" or \"euler\", not both");
        if (euler) {
            join_path(sub, sizeof sub, path, "euler");
            if (get_vec3(p, sub, euler, k->euler)) return 1;
            if (ord) {
                const char *s;
                join_path(sub, sizeof sub, path, "order");
                if (get_string(p, sub, ord, &s)) return 1;
                int ok = strlen(s) == 3;
                for (int i = 0; ok && i < 3; i++) {
                    order[i] = (char)tolower((unsigned char)s[i]);
                    if (order[i] < 'x' || order[i] > 'z') ok = 0;
                }
                if (ok && (order[0] == order[1] || order[1] == order[2] || order[0] == order[2])) ok = 0;
                if (!ok)
                    return failf(p, sub, "\"%s\" is not an order of the axes x, y, z (such as \"xyz\" or \"zyx\")", s);
            }
            form = SCENE_ROT_EULER;
        } else {
            if (ord) {
                join_path(sub, sizeof sub, path, "order");
                return failf(p, sub, "\"order\" belongs to \"euler\" angles");
            }
            if (!axis || !angle) return failf(p, path, "needs \"axis\" and \"angle\" (degrees), or \"euler\"");
            join_path(sub, sizeof sub, path, "axis");
            if (get_vec3(p, sub, axis, k->axis)) return 1;
            double l = sqrt(k->axis[0] * k->axis[0] + k->axis[1] * k->axis[1] + k->axis[2] * k->axis[2]);
            if (!(l > 1e-300) || !isfinite(l)) return failf(p, sub, "the axis has no direction");
            for (int i = 0; i < 3; i++) k->axis[i] /= l;
            join_path(sub, sizeof sub, path, "angle");
            if (get_number(p, sub, angle, &k->angle)) return 1;
            form = SCENE_ROT_AXIS;
        }
    } else {
        return failf(p, path,
                     "expected an array of 3 numbers (Euler angles) or an object {\"axis\", \"angle\"} or "
                     "{\"euler\", \"order\"}, found %s",
                     type_name(v));
    }
    if (g->rotate_form == SCENE_ROT_NONE) {
        g->rotate_form = form;
        memcpy(g->euler_order, order, 4);
    } else if (g->rotate_form != form) {
        return failf(p, path, "this group's earlier keys rotate with %s: use the same form in every key of a group",
                     g->rotate_form == SCENE_ROT_AXIS ? "\"axis\" and \"angle\"" : "Euler angles");
    } else if (form == SCENE_ROT_EULER && strcmp(order, g->euler_order)) {
        return failf(p, path, "this group's earlier keys use Euler order \"%s\": use the same order in every key",
                     g->euler_order);
    }
    k->has_rotate = 1;
    return 0;
}

static int parse_key(parser *p, const char *path, const cJSON *v, const scene *sc, scene_group *g, scene_key *k)
{
    static const char *const known[] = {"frame", "time", "translate", "rotate", "scale", NULL};
    if (!cJSON_IsObject(v)) return failf(p, path, "expected an object, found %s", type_name(v));
    if (check_keys(p, path, v, known)) return 1;
    char sub[160];
    const cJSON *c = cJSON_GetObjectItemCaseSensitive(v, "frame");
    const cJSON *tm = cJSON_GetObjectItemCaseSensitive(v, "time");
    if (c && tm) return failf(p, path, "give \"frame\" or \"time\", not both");
    if (!c && !tm) return failf(p, path, "needs \"frame\" (or \"time\" in seconds)");
    if (c) {
        join_path(sub, sizeof sub, path, "frame");
        if (get_number(p, sub, c, &k->frame)) return 1;
    } else {
        double t;
        join_path(sub, sizeof sub, path, "time");
        if (get_number(p, sub, tm, &t)) return 1;
        k->frame = sc->start + t * sc->fps; /* time 0 is the first frame */
    }
    if ((c = cJSON_GetObjectItemCaseSensitive(v, "translate"))) {
        join_path(sub, sizeof sub, path, "translate");
        if (get_vec3(p, sub, c, k->translate)) return 1;
        k->has_translate = 1;
    }
    if ((c = cJSON_GetObjectItemCaseSensitive(v, "rotate"))) {
        join_path(sub, sizeof sub, path, "rotate");
        if (parse_rotate(p, sub, c, g, k)) return 1;
    }
    if ((c = cJSON_GetObjectItemCaseSensitive(v, "scale"))) {
        join_path(sub, sizeof sub, path, "scale");
        if (cJSON_IsNumber(c)) {
            if (get_number(p, sub, c, &k->scale[0])) return 1;
            k->scale[1] = k->scale[2] = k->scale[0];
        } else if (cJSON_IsArray(c)) {
            if (get_vec3(p, sub, c, k->scale)) return 1;
        } else {
            return failf(p, sub, "expected a number or an array of 3 numbers, found %s", type_name(c));
        }
        k->has_scale = 1;
    }
    if (!k->has_translate && !k->has_rotate && !k->has_scale)
        return failf(p, path, "a key needs at least one of \"translate\", \"rotate\", \"scale\"");
    return 0;
}

static int parse_groups(parser *p, const cJSON *v, scene *sc)
{
    static const char *const known[] = {"name", "vertices", "pivot", "interpolation", "keys", NULL};
    static const char *const interps[] = {"linear", "smooth", "step", NULL};
    if (!cJSON_IsArray(v)) return failf(p, "groups", "expected an array of objects, found %s", type_name(v));
    int n = cJSON_GetArraySize(v);
    if (n == 0) return failf(p, "groups", "at least one group of handle vertices is needed");
    sc->groups = calloc((size_t)n, sizeof *sc->groups);
    if (!sc->groups) return failf(p, "groups", "out of memory");
    sc->group_count = n;
    int gi = 0;
    for (const cJSON *gv = v->child; gv; gv = gv->next, gi++) {
        char path[64], sub[160];
        snprintf(path, sizeof path, "groups[%d]", gi);
        scene_group *g = &sc->groups[gi];
        if (!cJSON_IsObject(gv)) return failf(p, path, "expected an object, found %s", type_name(gv));
        if (check_keys(p, path, gv, known)) return 1;
        const cJSON *c;
        const char *s;
        if ((c = cJSON_GetObjectItemCaseSensitive(gv, "name"))) {
            join_path(sub, sizeof sub, path, "name");
            if (get_string(p, sub, c, &s)) return 1;
            g->name = dupstr(s);
        } else {
            char def[32];
            snprintf(def, sizeof def, "group %d", gi);
            g->name = dupstr(def);
        }
        c = cJSON_GetObjectItemCaseSensitive(gv, "vertices");
        join_path(sub, sizeof sub, path, "vertices");
        if (!c) return failf(p, path, "needs \"vertices\" (cage vertex indices, 0-based)");
        if (!cJSON_IsArray(c)) return failf(p, sub, "expected an array of cage vertex indices, found %s", type_name(c));
        int nv = cJSON_GetArraySize(c);
        if (nv == 0) return failf(p, sub, "the group has no vertices");
        g->vertices = malloc(sizeof(int32_t) * (size_t)nv);
        if (!g->vertices || !g->name) return failf(p, path, "out of memory");
        g->vertex_count = nv;
        int vi = 0;
        for (const cJSON *e = c->child; e; e = e->next, vi++) {
            char el[192];
            snprintf(el, sizeof el, "%s[%d]", sub, vi);
            int idx;
            if (get_int(p, el, e, 0, 2147483647, &idx)) return 1;
            g->vertices[vi] = idx;
        }
        if ((c = cJSON_GetObjectItemCaseSensitive(gv, "pivot"))) {
            join_path(sub, sizeof sub, path, "pivot");
            if (get_vec3(p, sub, c, g->pivot)) return 1;
            g->has_pivot = 1;
        }
        g->interpolation = SCENE_LINEAR;
        if ((c = cJSON_GetObjectItemCaseSensitive(gv, "interpolation"))) {
            join_path(sub, sizeof sub, path, "interpolation");
            if (get_choice(p, sub, c, interps, &g->interpolation)) return 1;
        }
        memcpy(g->euler_order, "xyz", 4);
        if ((c = cJSON_GetObjectItemCaseSensitive(gv, "keys"))) {
            join_path(sub, sizeof sub, path, "keys");
            if (!cJSON_IsArray(c)) return failf(p, sub, "expected an array of keys, found %s", type_name(c));
            int nk = cJSON_GetArraySize(c);
            g->keys = calloc((size_t)(nk ? nk : 1), sizeof *g->keys);
            g->translate_keys = malloc(sizeof(int) * (size_t)(nk ? nk : 1));
            g->rotate_keys = malloc(sizeof(int) * (size_t)(nk ? nk : 1));
            g->scale_keys = malloc(sizeof(int) * (size_t)(nk ? nk : 1));
            if (!g->keys || !g->translate_keys || !g->rotate_keys || !g->scale_keys)
                return failf(p, sub, "out of memory");
            int ki = 0;
            for (const cJSON *kv = c->child; kv; kv = kv->next, ki++) {
                char kp[192];
                snprintf(kp, sizeof kp, "%s[%d]", sub, ki);
                scene_key *k = &g->keys[ki];
                if (parse_key(p, kp, kv, sc, g, k)) return 1;
                if (ki > 0 && !(k->frame > g->keys[ki - 1].frame)) {
                    char fp[224];
                    join_path(fp, sizeof fp, kp, cJSON_GetObjectItemCaseSensitive(kv, "time") ? "time" : "frame");
                    return failf(
                        p, fp, "%.17g is not after the previous key's frame %.17g (keys go in increasing frame order)",
                        k->frame, g->keys[ki - 1].frame);
                }
                if (k->has_translate) g->translate_keys[g->translate_count++] = ki;
                if (k->has_rotate) g->rotate_keys[g->rotate_count++] = ki;
                if (k->has_scale) g->scale_keys[g->scale_count++] = ki;
                g->key_count = ki + 1;
            }
        }
    }
    return 0;
}

/* Placeholders: {model}, {frame}, {frame:N}.  Sets *has_model / *has_frame. */
static int check_pattern(parser *p, const char *path, const char *pat, int *has_model, int *has_frame)
{
    *has_model = *has_frame = 0;
    for (const char *q = pat; *q; q++) {
        if (*q == '}') return failf(p, path, "unmatched '}' in \"%s\"", pat);
        if (*q != '{') continue;
        const char *e = strchr(q, '}');
        if (!e) return failf(p, path, "unmatched '{' in \"%s\"", pat);
        size_t n = (size_t)(e - q - 1);
        if (n == 5 && !strncmp(q + 1, "model", 5)) *has_model = 1;
        else if (n == 5 && !strncmp(q + 1, "frame", 5)) *has_frame = 1;
        else if (n == 7 && !strncmp(q + 1, "frame:", 6) && q[7] >= '1' && q[7] <= '9') *has_frame = 1;
        else if (n == 8 && !strncmp(q + 1, "frame:0", 7) && q[8] >= '1' && q[8] <= '9') *has_frame = 1;
        else
            return failf(
                p, path,
                "unknown placeholder \"%.*s\" in \"%s\" (known: {model}, {frame}, {frame:N} or {frame:0N}, N 1 to 9)",
                (int)(n + 2), q, pat);
        q = e;
    }
    size_t l = strlen(pat);
    if (pat[l - 1] == '/') return failf(p, path, "\"%s\" names a directory, not a file", pat);
    return 0;
}

static int parse_outputs(parser *p, const cJSON *v, scene *sc)
{
    static const char *const known[] = {"pc2", "obj", "cage_obj", "cage_pc2", NULL};
    if (!cJSON_IsObject(v)) return failf(p, "outputs", "expected an object, found %s", type_name(v));
    if (check_keys(p, "outputs", v, known)) return 1;
    char **slots[4] = {&sc->out_pc2, &sc->out_obj, &sc->out_cage_obj, &sc->out_cage_pc2};
    for (int i = 0; i < 4; i++) {
        const cJSON *c = cJSON_GetObjectItemCaseSensitive(v, known[i]);
        if (!c || cJSON_IsNull(c)) continue;
        char path[64];
        snprintf(path, sizeof path, "outputs.%s", known[i]);
        const char *s;
        if (get_string(p, path, c, &s)) return 1;
        int hm, hf;
        if (check_pattern(p, path, s, &hm, &hf)) return 1;
        int per_frame = i == 1 || i == 2, per_model = i <= 1;
        if (per_frame && !hf) return failf(p, path, "\"%s\" needs {frame} (one file per frame)", s);
        if (!per_frame && hf)
            return failf(p, path, "\"%s\": a point cache holds every frame, {frame} does not belong here", s);
        if (!per_model && hm) return failf(p, path, "\"%s\": the cage is not a model, {model} does not belong here", s);
        if (per_model && !hm && sc->model_count > 1)
            return failf(p, path, "\"%s\" needs {model}: the scene has %d models", s, sc->model_count);
        *slots[i] = dupstr(s);
        if (!*slots[i]) return failf(p, path, "out of memory");
    }
    /* no two outputs may be the same file */
    const char *names[4] = {"outputs.pc2", "outputs.obj", "outputs.cage_obj", "outputs.cage_pc2"};
    char a[4096], b[4096];
    int nm = sc->model_count;
    /* at the first and the last frame (frame patterns of different widths meet at long numbers) */
    for (int fi = 0; fi < 2; fi++)
        for (int i = 0; i < 4; i++)
            for (int mi = 0; mi < (i <= 1 ? nm : 1); mi++) {
                if (!*slots[i]) continue;
                int frame = fi ? sc->start + sc->frames - 1 : sc->start;
                scene_output_path(*slots[i], "", sc->models[mi].name, frame, a, sizeof a);
                for (int j = i; j < 4; j++)
                    for (int mj = 0; mj < (j <= 1 ? nm : 1); mj++) {
                        if (!*slots[j] || (j == i && mj <= mi)) continue;
                        scene_output_path(*slots[j], "", sc->models[mj].name, frame, b, sizeof b);
                        if (!strcmp(a, b)) {
                            if (i == j)
                                return failf(p, names[i], "models \"%s\" and \"%s\" would both write %s",
                                             sc->models[mi].name, sc->models[mj].name, a);
                            return failf(p, names[j], "would write %s, which %s writes too", b, names[i]);
                        }
                    }
            }
    return 0;
}

int scene_parse(const char *name, const char *dir, const char *text, size_t len, scene *sc, char *err, size_t err_size)
{
    static const char *const known[] = {"fps",    "start",  "frames",  "cage", "models",
                                        "solver", "groups", "outputs", NULL};
    memset(sc, 0, sizeof *sc);
    parser p = {name, dir, err, err_size};
    err[0] = 0;
    sc->file = dupstr(name);
    sc->dir = dupstr(dir && dir[0] ? dir : ".");
    sc->fps = 24;
    sc->start = 1;
    cd_solver_options_init(&sc->solver);
    if (!sc->file || !sc->dir) {
        failf(&p, NULL, "out of memory");
        scene_free(sc);
        return 1;
    }
    if (memchr(text, 0, len)) {
        failf(&p, NULL, "binary data (NUL byte): not a JSON scene file");
        scene_free(sc);
        return 1;
    }
    const char *end = NULL;
    cJSON *root = cJSON_ParseWithLengthOpts(text, len, &end, 0);
    if (!root) {
        size_t pos = end && end >= text ? (size_t)(end - text) : 0;
        if (pos > len) pos = len;
        int line = 1, col = 1;
        for (size_t i = 0; i < pos; i++) {
            if (text[i] == '\n') {
                line++;
                col = 1;
            } else col++;
        }
        snprintf(err, err_size, "%s:%d:%d: JSON syntax error%s", name, line, col,
                 pos >= len ? " (unexpected end)" : "");
        scene_free(sc);
        return 1;
    }
    int rc = 0;
    size_t pos = (size_t)(end - text);
    while (pos < len && isspace((unsigned char)text[pos])) pos++;
    if (pos < len) {
        int line = 1, col = 1;
        for (size_t i = 0; i < pos; i++) {
            if (text[i] == '\n') {
                line++;
                col = 1;
            } else col++;
        }
        snprintf(err, err_size, "%s:%d:%d: unexpected text after the scene object", name, line, col);
        rc = 1;
        goto done;
    }
    if (!cJSON_IsObject(root)) {
        rc = failf(&p, NULL, "expected a JSON object, found %s", type_name(root));
        goto done;
    }
    if ((rc = check_keys(&p, "", root, known))) goto done;
    const cJSON *c;
    if ((c = cJSON_GetObjectItemCaseSensitive(root, "fps"))) {
        if ((rc = get_number(&p, "fps", c, &sc->fps))) goto done;
        if (sc->fps <= 0) {
            rc = failf(&p, "fps", "must be positive");
            goto done;
        }
    }
    if ((c = cJSON_GetObjectItemCaseSensitive(root, "start")))
        if ((rc = get_int(&p, "start", c, 0, MAX_FRAME, &sc->start))) goto done;
    if (!(c = cJSON_GetObjectItemCaseSensitive(root, "frames"))) {
        rc = failf(&p, NULL, "needs \"frames\" (the frame count)");
        goto done;
    }
    if ((rc = get_int(&p, "frames", c, 1, MAX_FRAME, &sc->frames))) goto done;
    if ((double)sc->start + sc->frames - 1 > MAX_FRAME) {
        rc = failf(&p, "frames", "the last frame is after %d", MAX_FRAME);
        goto done;
    }
    const char *s;
    /* no "cage": animate --autocage N makes one from the first model */
    if ((c = cJSON_GetObjectItemCaseSensitive(root, "cage"))) {
        if ((rc = get_string(&p, "cage", c, &s))) goto done;
        sc->cage = resolve(dir, s);
        if (!sc->cage) {
            rc = failf(&p, NULL, "out of memory");
            goto done;
        }
    }
    if (!(c = cJSON_GetObjectItemCaseSensitive(root, "models"))) {
        rc = failf(&p, NULL, "needs \"models\"");
        goto done;
    }
    if ((rc = parse_models(&p, c, sc))) goto done;
    if ((c = cJSON_GetObjectItemCaseSensitive(root, "solver")))
        if ((rc = parse_solver(&p, c, &sc->solver))) goto done;
    if (!(c = cJSON_GetObjectItemCaseSensitive(root, "groups"))) {
        rc = failf(&p, NULL, "needs \"groups\" (handle vertex groups)");
        goto done;
    }
    if ((rc = parse_groups(&p, c, sc))) goto done;
    if ((c = cJSON_GetObjectItemCaseSensitive(root, "outputs")))
        if ((rc = parse_outputs(&p, c, sc))) goto done;
    int32_t total = 0;
    for (int g = 0; g < sc->group_count; g++) total += sc->groups[g].vertex_count;
    sc->handles = malloc(sizeof(int32_t) * (size_t)total);
    sc->handle_group = malloc(sizeof(int32_t) * (size_t)total);
    if (!sc->handles || !sc->handle_group) {
        rc = failf(&p, NULL, "out of memory");
        goto done;
    }
    for (int g = 0; g < sc->group_count; g++)
        for (int32_t i = 0; i < sc->groups[g].vertex_count; i++) {
            sc->handle_group[sc->handle_count] = g;
            sc->handles[sc->handle_count++] = sc->groups[g].vertices[i];
        }
done:
    cJSON_Delete(root);
    if (rc) scene_free(sc);
    return rc;
}

int scene_load(const char *path, scene *sc, char *err, size_t err_size)
{
    memset(sc, 0, sizeof *sc);
    int code = 0;
    FILE *f = cli_open_input(path, &code, err, err_size);
    if (!f) return code;
    size_t cap = 1 << 16, len = 0, got;
    char *text = malloc(cap);
    while (text && (got = fread(text + len, 1, cap - len, f)) > 0) {
        len += got;
        if (len == cap) {
            if (cap >= ((size_t)64 << 20)) {
                free(text);
                text = NULL;
                errno = EFBIG;
                break;
            }
            char *g = realloc(text, cap * 2);
            if (!g) {
                free(text);
                text = NULL;
                break;
            }
            text = g;
            cap *= 2;
        }
    }
    int e = errno, bad = ferror(f);
    fclose(f);
    if (!text || bad) {
        free(text);
        snprintf(err, err_size, "cannot read %s: %s", path, text ? strerror(e) : "too large or out of memory");
        return 2;
    }
    char *dir = dupstr(path);
    char *slash = dir ? strrchr(dir, '/') : NULL;
    if (slash == dir && dir) dir[1] = 0;
    else if (slash) *slash = 0;
    int rc = scene_parse(path, dir && slash ? dir : ".", text, len, sc, err, err_size);
    free(dir);
    free(text);
    return rc;
}

int scene_check_cage(scene *sc, const double *rest, int32_t nv, char *err, size_t err_size)
{
    parser p = {sc->file, sc->dir, err, err_size};
    int32_t *owner = malloc(sizeof(int32_t) * 2 * (size_t)(nv > 0 ? nv : 1));
    if (!owner) return failf(&p, NULL, "out of memory");
    for (int32_t i = 0; i < 2 * nv; i++) owner[i] = -1;
    for (int g = 0; g < sc->group_count; g++) {
        scene_group *G = &sc->groups[g];
        double c[3] = {0, 0, 0};
        for (int32_t i = 0; i < G->vertex_count; i++) {
            char path[96];
            snprintf(path, sizeof path, "groups[%d].vertices[%d]", g, i);
            int32_t v = G->vertices[i];
            if (v < 0 || v >= nv) {
                free(owner);
                return failf(&p, path, "cage vertex %d is out of range (the cage has vertices 0 to %d)", v, nv - 1);
            }
            if (owner[2 * v] >= 0) {
                int og = owner[2 * v], oi = owner[2 * v + 1];
                free(owner);
                if (og == g) return failf(&p, path, "cage vertex %d is listed twice (also at vertices[%d])", v, oi);
                return failf(&p, path,
                             "cage vertex %d is already in groups[%d] (\"%s\"): a vertex belongs to one group", v, og,
                             sc->groups[og].name);
            }
            owner[2 * v] = g;
            owner[2 * v + 1] = i;
            for (int k = 0; k < 3; k++) c[k] += rest[3 * (size_t)v + k];
        }
        if (!G->has_pivot)
            for (int k = 0; k < 3; k++) G->pivot[k] = c[k] / G->vertex_count;
    }
    free(owner);
    if (sc->handle_count >= nv)
        return failf(&p, "groups", "every cage vertex is a handle: nothing is left for the solver");
    return 0;
}

static int check_readable(parser *p, const char *path, const char *file)
{
    struct stat st;
    if (stat(file, &st) != 0) return failf(p, path, "cannot read %s: %s", file, strerror(errno));
    char why[2048];
    int code = 0;
    FILE *f = cli_open_input(file, &code, why, sizeof why);
    if (!f) return failf(p, path, "%s", why);
    fclose(f);
    return 0;
}

int scene_check_files(const scene *sc, char *err, size_t err_size)
{
    parser p = {sc->file, sc->dir, err, err_size};
    if (sc->cage && check_readable(&p, "cage", sc->cage)) return 1;
    for (int i = 0; i < sc->model_count; i++) {
        char path[64];
        if (sc->models[i].path) {
            snprintf(path, sizeof path, "models[%d].path", i);
            if (check_readable(&p, path, sc->models[i].path)) return 1;
        }
        if (sc->models[i].bind) {
            snprintf(path, sizeof path, "models[%d].bind", i);
            if (check_readable(&p, path, sc->models[i].bind)) return 1;
        }
    }
    return 0;
}

void scene_free(scene *sc)
{
    if (!sc) return;
    free(sc->file);
    free(sc->dir);
    free(sc->cage);
    for (int i = 0; i < sc->model_count; i++) {
        free(sc->models[i].name);
        free(sc->models[i].path);
        free(sc->models[i].bind);
    }
    free(sc->models);
    for (int g = 0; g < sc->group_count; g++) {
        free(sc->groups[g].name);
        free(sc->groups[g].vertices);
        free(sc->groups[g].keys);
        free(sc->groups[g].translate_keys);
        free(sc->groups[g].rotate_keys);
        free(sc->groups[g].scale_keys);
    }
    free(sc->groups);
    free(sc->out_pc2);
    free(sc->out_obj);
    free(sc->out_cage_obj);
    free(sc->out_cage_pc2);
    free(sc->handles);
    free(sc->handle_group);
    memset(sc, 0, sizeof *sc);
}

/* ------------------------------------------------------------------ */
/* Keyframe evaluation                                                  */

enum { CH_TRANSLATE, CH_SCALE, CH_EULER };

static const double *channel(const scene_key *k, int ch)
{
    return ch == CH_TRANSLATE ? k->translate : ch == CH_SCALE ? k->scale : k->euler;
}

/* Segment of frame among the channel's keys: returns -1 before/at the first
 * key handled by the caller.  *at is set when frame is exactly a key. */
static int locate(const scene_group *g, const int *idx, int n, double frame, int *at)
{
    *at = -1;
    if (frame <= g->keys[idx[0]].frame) {
        *at = 0;
        return 0;
    }
    if (frame >= g->keys[idx[n - 1]].frame) {
        *at = n - 1;
        return n - 1;
    }
    int lo = 0, hi = n - 1; /* keys[idx[lo]].frame < frame < keys[idx[hi]].frame */
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        double f = g->keys[idx[mid]].frame;
        if (f == frame) {
            *at = mid;
            return mid;
        }
        if (f < frame) lo = mid;
        else hi = mid;
    }
    return lo;
}

/* Monotone cubic (Fritsch-Carlson) tangent of one component at key i. */
static double tangent(const scene_group *g, const int *idx, int n, int i, int ch, int c)
{
    if (i == 0 || i == n - 1) return 0; /* ease in at the first key, out at the last */
    const scene_key *a = &g->keys[idx[i - 1]], *b = &g->keys[idx[i]], *d = &g->keys[idx[i + 1]];
    double s0 = (channel(b, ch)[c] - channel(a, ch)[c]) / (b->frame - a->frame);
    double s1 = (channel(d, ch)[c] - channel(b, ch)[c]) / (d->frame - b->frame);
    if (s0 * s1 <= 0) return 0; /* an extreme or a flat: no overshoot */
    double m = (channel(d, ch)[c] - channel(a, ch)[c]) / (d->frame - a->frame);
    double lim = 3 * fmin(fabs(s0), fabs(s1));
    if (fabs(m) > lim) m = copysign(lim, m);
    return m;
}

static void eval_numeric(const scene_group *g, const int *idx, int n, double frame, int ch, double out[3])
{
    int at;
    int i = locate(g, idx, n, frame, &at);
    if (at >= 0) {
        memcpy(out, channel(&g->keys[idx[at]], ch), 3 * sizeof(double));
        return;
    }
    const scene_key *a = &g->keys[idx[i]], *b = &g->keys[idx[i + 1]];
    const double *va = channel(a, ch), *vb = channel(b, ch);
    double h = b->frame - a->frame, u = (frame - a->frame) / h;
    for (int c = 0; c < 3; c++) {
        if (g->interpolation == SCENE_STEP) out[c] = va[c];
        else if (g->interpolation == SCENE_LINEAR) out[c] = va[c] + u * (vb[c] - va[c]);
        else {
            double ma = tangent(g, idx, n, i, ch, c), mb = tangent(g, idx, n, i + 1, ch, c);
            double u2 = u * u, u3 = u2 * u;
            out[c] = (2 * u3 - 3 * u2 + 1) * va[c] + (u3 - 2 * u2 + u) * h * ma + (-2 * u3 + 3 * u2) * vb[c] +
                     (u3 - u2) * h * mb;
        }
    }
}

void scene_axis_angle_matrix(const double axis[3], double degrees, double R[9])
{
    double a = degrees * (CLI_PI / 180), c = cos(a), s = sin(a), t = 1 - c;
    double x = axis[0], y = axis[1], z = axis[2];
    R[0] = t * x * x + c;
    R[1] = t * x * y - s * z;
    R[2] = t * x * z + s * y;
    R[3] = t * x * y + s * z;
    R[4] = t * y * y + c;
    R[5] = t * y * z - s * x;
    R[6] = t * x * z - s * y;
    R[7] = t * y * z + s * x;
    R[8] = t * z * z + c;
}

static void matmul3(const double A[9], const double B[9], double C[9])
{
    double T[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) T[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
    memcpy(C, T, sizeof T);
}

void scene_euler_matrix(const double e[3], const char *order, double R[9])
{
    static const double I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    memcpy(R, I, sizeof I);
    for (int i = 0; i < 3; i++) {
        int ax = order[i] - 'x';
        double a[3] = {0, 0, 0}, M[9];
        a[ax] = 1;
        scene_axis_angle_matrix(a, e[ax], M);
        matmul3(M, R, R); /* later rotations apply after earlier ones */
    }
}

static void quat_from_axis(const double axis[3], double degrees, double q[4])
{
    double h = degrees * (CLI_PI / 360), s = sin(h);
    q[0] = cos(h);
    q[1] = axis[0] * s;
    q[2] = axis[1] * s;
    q[3] = axis[2] * s;
}

static void quat_matrix(const double q[4], double R[9])
{
    double w = q[0], x = q[1], y = q[2], z = q[3];
    R[0] = 1 - 2 * (y * y + z * z);
    R[1] = 2 * (x * y - w * z);
    R[2] = 2 * (x * z + w * y);
    R[3] = 2 * (x * y + w * z);
    R[4] = 1 - 2 * (x * x + z * z);
    R[5] = 2 * (y * z - w * x);
    R[6] = 2 * (x * z - w * y);
    R[7] = 2 * (y * z + w * x);
    R[8] = 1 - 2 * (x * x + y * y);
}

static void eval_axis_rotation(const scene_group *g, double frame, double R[9])
{
    const int *idx = g->rotate_keys;
    int n = g->rotate_count, at;
    int i = locate(g, idx, n, frame, &at);
    if (at >= 0) {
        scene_axis_angle_matrix(g->keys[idx[at]].axis, g->keys[idx[at]].angle, R);
        return;
    }
    const scene_key *a = &g->keys[idx[i]], *b = &g->keys[idx[i + 1]];
    if (g->interpolation == SCENE_STEP) {
        scene_axis_angle_matrix(a->axis, a->angle, R);
        return;
    }
    double u = (frame - a->frame) / (b->frame - a->frame);
    if (g->interpolation == SCENE_SMOOTH) u = u * u * (3 - 2 * u);
    double d = a->axis[0] * b->axis[0] + a->axis[1] * b->axis[1] + a->axis[2] * b->axis[2];
    if (a->angle == 0 || b->angle == 0 || fabs(d) > 1 - 1e-12) {
        /* one axis: the angle itself is interpolated (turns of 180 degrees and more work) */
        const double *axis = a->angle != 0 ? a->axis : b->axis;
        double aa = a->angle, ab = b->angle;
        if (a->angle != 0 && b->angle != 0 && d < 0) ab = -ab;
        scene_axis_angle_matrix(axis, aa + u * (ab - aa), R);
        return;
    }
    /* different axes: shortest arc between the two orientations */
    double qa[4], qb[4], q[4];
    quat_from_axis(a->axis, a->angle, qa);
    quat_from_axis(b->axis, b->angle, qb);
    double dot = qa[0] * qb[0] + qa[1] * qb[1] + qa[2] * qb[2] + qa[3] * qb[3];
    if (dot < 0) {
        for (int k = 0; k < 4; k++) qb[k] = -qb[k];
        dot = -dot;
    }
    double wa, wb;
    if (dot > 1 - 1e-12) {
        wa = 1 - u;
        wb = u;
    } else {
        double th = acos(dot), s = sin(th);
        wa = sin((1 - u) * th) / s;
        wb = sin(u * th) / s;
    }
    double l = 0;
    for (int k = 0; k < 4; k++) {
        q[k] = wa * qa[k] + wb * qb[k];
        l += q[k] * q[k];
    }
    l = sqrt(l);
    for (int k = 0; k < 4; k++) q[k] /= l;
    quat_matrix(q, R);
}

void scene_group_transform(const scene_group *g, double frame, double t[3], double R[9], double s[3])
{
    static const double I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    t[0] = t[1] = t[2] = 0;
    s[0] = s[1] = s[2] = 1;
    memcpy(R, I, sizeof I);
    if (g->translate_count) eval_numeric(g, g->translate_keys, g->translate_count, frame, CH_TRANSLATE, t);
    if (g->scale_count) eval_numeric(g, g->scale_keys, g->scale_count, frame, CH_SCALE, s);
    if (g->rotate_count) {
        if (g->rotate_form == SCENE_ROT_EULER) {
            double e[3];
            eval_numeric(g, g->rotate_keys, g->rotate_count, frame, CH_EULER, e);
            scene_euler_matrix(e, g->euler_order, R);
        } else {
            eval_axis_rotation(g, frame, R);
        }
    }
}

void scene_targets(const scene *sc, const double *rest, double frame, double *targets)
{
    int32_t h = 0;
    for (int gi = 0; gi < sc->group_count; gi++) {
        const scene_group *g = &sc->groups[gi];
        double t[3], R[9], s[3];
        scene_group_transform(g, frame, t, R, s);
        for (int32_t i = 0; i < g->vertex_count; i++, h++) {
            const double *p = rest + 3 * (size_t)g->vertices[i];
            double d[3];
            for (int k = 0; k < 3; k++) d[k] = s[k] * (p[k] - g->pivot[k]);
            for (int k = 0; k < 3; k++)
                targets[3 * h + k] = g->pivot[k] + t[k] + (R[3 * k] * d[0] + R[3 * k + 1] * d[1] + R[3 * k + 2] * d[2]);
        }
    }
}

int scene_output_path(const char *pat, const char *base, const char *model, int frame, char *buf, size_t n)
{
    size_t o = 0;
    int ok = 1;
#define PUT(str, len)               \
    do {                            \
        size_t l_ = (len);          \
        if (o + l_ >= n) {          \
            ok = 0;                 \
            break;                  \
        }                           \
        memcpy(buf + o, (str), l_); \
        o += l_;                    \
    } while (0)
    if (pat[0] != '/' && base && base[0] && strcmp(base, ".")) {
        PUT(base, strlen(base));
        if (ok && base[strlen(base) - 1] != '/') PUT("/", 1);
    }
    for (const char *q = pat; *q && ok; q++) {
        if (*q == '{') {
            const char *e = strchr(q, '}');
            if (!e) {
                PUT(q, 1);
                continue;
            }
            if (!strncmp(q, "{model}", 7)) PUT(model ? model : "", model ? strlen(model) : 0);
            else if (!strncmp(q, "{frame", 6)) {
                int width = 4;
                if (q[6] == ':') width = q[7] == '0' ? q[8] - '0' : q[7] - '0';
                char num[32];
                int l = snprintf(num, sizeof num, "%0*d", width, frame);
                PUT(num, (size_t)l);
            } else PUT(q, (size_t)(e - q + 1));
            q = e;
        } else PUT(q, 1);
    }
#undef PUT
    if (o < n) buf[o] = 0;
    else if (n) buf[n - 1] = 0;
    return ok ? 0 : 1;
}
