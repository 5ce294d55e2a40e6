/* Scene files, keyframes, PC2 caches, the preview rasterizer, and the
 * linearity of the Laplacian cage solve that `animate`'s affine shortcut
 * relies on.  The test runner links the CLI's scene, PC2 and render objects (they
 * depend on cJSON, libpng and the public API only). */
#include "test.h"
#include "geometry.h"
#include "cagedeform.h"
#include "cli/common.h"
#include "cli/scene.h"
#include "cli/pc2.h"
#include "cli/render.h"
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* the demo cage: 9 square rings of 4 vertices along x */
static void ring_cage(double *v)
{
    for (int i = 0; i < 9; i++)
        for (int j = 0; j < 4; j++) {
            v[3 * (4 * i + j)] = -2.12 + 4.24 * i / 8;
            v[3 * (4 * i + j) + 1] = (j == 0 || j == 3) ? -0.62 : 0.62;
            v[3 * (4 * i + j) + 2] = (j < 2) ? -0.62 : 0.62;
        }
}

static int parse(const char *text, scene *sc, char *err, size_t n)
{
    return scene_parse("scene.json", "/scenes", text, strlen(text), sc, err, n);
}

#define BASE "\"frames\": 20, \"cage\": \"cage.obj\", \"models\": [{\"path\": \"m.obj\"}]"

static void test_scene_parse_valid(void)
{
    const char *text =
        "{\"fps\": 30, \"start\": 0, \"frames\": 10, \"cage\": \"c/cage.obj\", \"comment\": \"hello\",\n"
        " \"models\": [{\"path\": \"a.obj\", \"name\": \"alpha\"}, {\"path\": \"/abs/b.obj\", \"bind\": \"b.cgb\"}, "
        "\"sub/c.obj\"],\n"
        " \"solver\": {\"method\": \"arap\", \"laplacian\": \"cotan\", \"weight\": 2.5, \"exact\": true, "
        "\"iterations\": 7, \"tolerance\": 1e-4},\n"
        " \"groups\": [{\"name\": \"L\", \"vertices\": [0, 1, 2, 3], \"pivot\": [1, 2, 3], \"interpolation\": "
        "\"smooth\",\n"
        "   \"keys\": [{\"frame\": 0, \"translate\": [0, 0, 0]}, {\"frame\": 5, \"rotate\": [0, 0, 90], \"scale\": "
        "2}]},\n"
        "  {\"vertices\": [8]}],\n"
        " \"outputs\": {\"pc2\": \"out/{model}.pc2\", \"obj\": \"out/{model}_{frame:05}.obj\", \"cage_obj\": null}}";
    scene sc;
    char err[1024];
    int rc = parse(text, &sc, err, sizeof err);
    if (rc) fprintf(stderr, "    %s\n", err);
    CHECK(rc == 0);
    if (rc) return;
    CHECK(sc.fps == 30 && sc.start == 0 && sc.frames == 10);
    CHECK(!strcmp(sc.cage, "/scenes/c/cage.obj"));
    CHECK(sc.model_count == 3);
    CHECK(!strcmp(sc.models[0].name, "alpha") && !strcmp(sc.models[0].path, "/scenes/a.obj") && !sc.models[0].bind);
    CHECK(!strcmp(sc.models[1].name, "b") && !strcmp(sc.models[1].path, "/abs/b.obj"));
    CHECK(sc.models[1].bind && !strcmp(sc.models[1].bind, "/scenes/b.cgb"));
    CHECK(!strcmp(sc.models[2].name, "c") && !strcmp(sc.models[2].path, "/scenes/sub/c.obj"));
    CHECK(sc.solver.method == CD_METHOD_ARAP && sc.solver.laplacian == CD_LAPLACIAN_COTAN);
    CHECK(sc.solver.weight == 2.5 && sc.solver.exact == 1 && sc.solver.arap_iterations == 7 &&
          sc.solver.arap_tolerance == 1e-4);
    CHECK(sc.group_count == 2 && sc.handle_count == 5);
    CHECK(sc.handles[4] == 8 && sc.handle_group[4] == 1);
    CHECK(sc.groups[0].interpolation == SCENE_SMOOTH && sc.groups[0].has_pivot && sc.groups[0].pivot[2] == 3);
    CHECK(sc.groups[0].key_count == 2 && sc.groups[0].translate_count == 1 && sc.groups[0].rotate_count == 1 &&
          sc.groups[0].scale_count == 1);
    CHECK(sc.groups[0].rotate_form == SCENE_ROT_EULER && !strcmp(sc.groups[0].euler_order, "xyz"));
    CHECK(sc.groups[0].keys[1].scale[1] == 2);
    CHECK(!strcmp(sc.groups[1].name, "group 1") && sc.groups[1].key_count == 0);
    CHECK(sc.out_pc2 && sc.out_obj && !sc.out_cage_obj && !sc.out_cage_pc2);
    char path[256];
    scene_output_path(sc.out_obj, "/o", "alpha", 42, path, sizeof path);
    CHECK(!strcmp(path, "/o/out/alpha_00042.obj"));
    scene_free(&sc);

    /* defaults */
    rc = parse("{" BASE ", \"groups\": [{\"vertices\": [0]}]}", &sc, err, sizeof err);
    CHECK(rc == 0);
    if (rc) return;
    cd_solver_options def;
    cd_solver_options_init(&def);
    CHECK(sc.fps == 24 && sc.start == 1 && sc.solver.method == def.method && sc.solver.weight == def.weight);
    CHECK(!strcmp(sc.models[0].name, "m"));
    scene_free(&sc);

    /* keys in seconds: time 0 is the first frame */
    rc = parse(
        "{" BASE
        ", \"fps\": 25, \"start\": 10, \"groups\": [{\"vertices\": [0], \"keys\": [{\"time\": 0.5, \"scale\": 2}]}]}",
        &sc, err, sizeof err);
    CHECK(rc == 0);
    if (rc) return;
    CHECK(sc.groups[0].keys[0].frame == 22.5);
    scene_free(&sc);
}

static void test_scene_output_path(void)
{
    char p[64];
    CHECK(scene_output_path("f_{frame}.obj", "out", NULL, 7, p, sizeof p) == 0 && !strcmp(p, "out/f_0007.obj"));
    CHECK(scene_output_path("f_{frame:2}.obj", ".", NULL, 123, p, sizeof p) == 0 && !strcmp(p, "f_123.obj"));
    CHECK(scene_output_path("{model}/{frame:1}", "/x/", "m", 5, p, sizeof p) == 0 && !strcmp(p, "/x/m/5"));
    CHECK(scene_output_path("/abs/{model}.pc2", "/x", "m", 5, p, sizeof p) == 0 && !strcmp(p, "/abs/m.pc2"));
    CHECK(scene_output_path("a_very_long_name_{frame:9}.obj", "dir", NULL, 1, p, 16) == 1);
}

/* Every malformed scene fails with the JSON path of the problem. */
static void test_scene_errors(void)
{
    static const struct {
        const char *text, *expect;
    } cases[] = {
        {"{" BASE ", \"groups\": [{\"vertices\": [0]}], \"fsp\": 24}",
         "scene.json: unknown key \"fsp\" (did you mean \"fps\"?"},
        {"{" BASE
         ", \"groups\": [{\"vertices\": [0]}, {\"vertices\": [1], \"keys\": [{\"frame\": 1, \"rotate\": [0, 1]}]}]}",
         "scene.json: groups[1].keys[0].rotate: expected an array of 3 numbers"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0], \"keys\": [{\"frame\": 1, \"rotate\": \"x\"}]}]}",
         "groups[0].keys[0].rotate: expected an array of 3 numbers (Euler angles) or an object"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0], \"keys\": [{\"frame\": 1, \"translat\": [0,0,0]}]}]}",
         "groups[0].keys[0]: unknown key \"translat\" (did you mean \"translate\"?"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0], \"keys\": [{\"frame\": \"1\", \"scale\": 1}]}]}",
         "groups[0].keys[0].frame: expected a number, found a string"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0, 1.5]}]}", "groups[0].vertices[1]: expected an integer, found 1.5"},
        /* a model's name is one path component of a file name ({model}) */
        {"{\"frames\": 2, \"cage\": \"c.obj\", \"models\": [{\"path\": \"m.obj\", \"name\": \"..\"}], "
         "\"groups\": [{\"vertices\": [0]}]}",
         "models[0].name: \"..\" cannot be a model's name"},
        {"{\"frames\": 2, \"cage\": \"c.obj\", \"models\": [{\"path\": \"m.obj\", \"name\": \"a/b\"}], "
         "\"groups\": [{\"vertices\": [0]}]}",
         "models[0].name: \"a/b\" cannot be used in file names"},
        {"{\"frames\": 2, \"cage\": \"c.obj\", \"models\": [{\"path\": \"m.obj\", \"name\": \"m\xff\"}], "
         "\"groups\": [{\"vertices\": [0]}]}",
         "models[0].name: the name is not valid UTF-8"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0, -1]}]}", "groups[0].vertices[1]: -1 is out of range"},
        {"{" BASE ", \"groups\": [{\"vertices\": []}]}", "groups[0].vertices: the group has no vertices"},
        {"{" BASE ", \"groups\": []}", "scene.json: groups: at least one group"},
        {"{" BASE "}", "needs \"groups\""},
        {"{\"cage\": \"c.obj\", \"models\": [\"m.obj\"], \"groups\": [{\"vertices\": [0]}]}", "needs \"frames\""},
        {"{" BASE ", \"frames\": 3, \"groups\": [{\"vertices\": [0]}]}", "scene.json: key \"frames\" appears twice"},
        {"{" BASE
         ", \"groups\": [{\"vertices\": [0], \"keys\": [{\"frame\": 5, \"scale\": 1}, {\"frame\": 5, \"scale\": 2}]}]}",
         "groups[0].keys[1].frame: 5 is not after the previous key's frame 5"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0], \"keys\": [{\"frame\": 1}]}]}",
         "groups[0].keys[0]: a key needs at least one of"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0], \"keys\": [{\"frame\": 1, \"time\": 0, \"scale\": 1}]}]}",
         "groups[0].keys[0]: give \"frame\" or \"time\", not both"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0], \"keys\": [{\"scale\": 1}]}]}",
         "groups[0].keys[0]: needs \"frame\" (or \"time\" in seconds)"},
        {"{" BASE
         ", \"groups\": [{\"vertices\": [0], \"keys\": [{\"time\": 1, \"scale\": 1}, {\"frame\": 25, \"scale\": 2}]}]}",
         "groups[0].keys[1].frame: 25 is not after the previous key's frame 25"},
        {"{" BASE
         ", \"groups\": [{\"vertices\": [0], \"keys\": [{\"frame\": 1, \"rotate\": {\"axis\": [0,0,1], \"angle\": 5}}, "
         "{\"frame\": 2, \"rotate\": [1,2,3]}]}]}",
         "groups[0].keys[1].rotate: this group's earlier keys rotate with \"axis\" and \"angle\""},
        {"{" BASE ", \"groups\": [{\"vertices\": [0], \"keys\": [{\"frame\": 1, \"rotate\": {\"axis\": [0,0,0], "
         "\"angle\": 5}}]}]}",
         "groups[0].keys[0].rotate.axis: the axis has no direction"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0], \"keys\": [{\"frame\": 1, \"rotate\": {\"euler\": [0,0,0], "
         "\"order\": \"xxz\"}}]}]}",
         "groups[0].keys[0].rotate.order: \"xxz\" is not an order"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0], \"interpolation\": \"cubic\"}]}",
         "groups[0].interpolation: \"cubic\" is not one of \"linear\" or \"smooth\" or \"step\""},
        {"{" BASE ", \"solver\": {\"method\": \"fem\"}, \"groups\": [{\"vertices\": [0]}]}",
         "solver.method: \"fem\" is not one of"},
        {"{" BASE ", \"solver\": {\"weight\": -1}, \"groups\": [{\"vertices\": [0]}]}",
         "solver.weight: must be positive"},
        {"{" BASE ", \"solver\": {\"exact\": 1}, \"groups\": [{\"vertices\": [0]}]}",
         "solver.exact: expected true or false"},
        {"{" BASE ", \"fps\": 0, \"groups\": [{\"vertices\": [0]}]}", "scene.json: fps: must be positive"},
        {"{\"frames\": 0, \"cage\": \"c.obj\", \"models\": [\"m.obj\"], \"groups\": [{\"vertices\": [0]}]}",
         "scene.json: frames: 0 is out of range"},
        {"{\"frames\": 2, \"cage\": 5, \"models\": [\"m.obj\"], \"groups\": [{\"vertices\": [0]}]}",
         "scene.json: cage: expected a string, found a number"},
        {"{\"frames\": 2, \"cage\": \"c.obj\", \"models\": [{\"name\": \"x\"}], \"groups\": [{\"vertices\": [0]}]}",
         "models[0]: needs \"path\""},
        {"{\"frames\": 2, \"cage\": \"c.obj\", \"models\": [\"a/m.obj\", \"b/m.obj\"], \"groups\": [{\"vertices\": "
         "[0]}]}",
         "models[1]: models[0] already has the name \"m\""},
        {"{" BASE ", \"groups\": [{\"vertices\": [0]}], \"outputs\": {\"obj\": \"out.obj\"}}",
         "outputs.obj: \"out.obj\" needs {frame}"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0]}], \"outputs\": {\"pc2\": \"a_{frame}.pc2\"}}",
         "outputs.pc2: \"a_{frame}.pc2\": a point cache holds every frame"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0]}], \"outputs\": {\"obj\": \"a_{fram}.obj\"}}",
         "outputs.obj: unknown placeholder \"{fram}\""},
        {"{" BASE ", \"groups\": [{\"vertices\": [0]}], \"outputs\": {\"cage_pc2\": \"{model}.pc2\"}}",
         "outputs.cage_pc2: \"{model}.pc2\": the cage is not a model"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0]}], \"outputs\": {\"pc2\": \"x.pc2\", \"cage_pc2\": \"x.pc2\"}}",
         "outputs.cage_pc2: would write x.pc2, which outputs.pc2 writes too"},
        {"{\"frames\": 2, \"cage\": \"c.obj\", \"models\": [\"a.obj\", \"b.obj\"], \"groups\": [{\"vertices\": [0]}], "
         "\"outputs\": {\"pc2\": \"x.pc2\"}}",
         "outputs.pc2: \"x.pc2\" needs {model}: the scene has 2 models"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0]}], \"outputs\": {\"stl\": \"x\"}}",
         "outputs: unknown key \"stl\""},
        {"{" BASE ", \"groups\": [{\"vertices\": [0]}], \"outputs\": {\"obj\": \"f{frame:1}.obj\", \"cage_obj\": "
         "\"f{frame:2}.obj\"}}",
         "outputs.cage_obj: would write f20.obj, which outputs.obj writes too"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0]}], \"outputs\": {\"pc2\": \"\"}}",
         "outputs.pc2: the string is empty"},
        {"{" BASE ",\n \"groups\": [{\"vertices\": [0],}]}", "scene.json:2:"},
        {"{" BASE ", \"groups\": [{\"vertices\": [0]}]} trailing", "unexpected text after the scene object"},
        {"[1, 2]", "scene.json: expected a JSON object, found an array"},
        {"", "JSON syntax error"},
    };
    int n = (int)(sizeof cases / sizeof cases[0]);
    for (int i = 0; i < n; i++) {
        scene sc;
        char err[1024] = "";
        int rc = parse(cases[i].text, &sc, err, sizeof err);
        int ok = rc == 1 && strstr(err, cases[i].expect) != NULL;
        if (!ok) fprintf(stderr, "    case %d: rc %d, message \"%s\", expected \"%s\"\n", i, rc, err, cases[i].expect);
        CHECK(ok);
        if (rc == 0) scene_free(&sc);
    }
}

static void test_scene_check_cage(void)
{
    double cage[36 * 3];
    ring_cage(cage);
    scene sc;
    char err[1024];
    const char *t = "{" BASE ", \"groups\": [{\"vertices\": [0, 1, 2, 3]}, {\"vertices\": [32, 36]}]}";
    CHECK(parse(t, &sc, err, sizeof err) == 0);
    CHECK(scene_check_cage(&sc, cage, 36, err, sizeof err) == 1);
    CHECK(strstr(err,
                 "scene.json: groups[1].vertices[1]: cage vertex 36 is out of range (the cage has vertices 0 to 35)") !=
          NULL);
    scene_free(&sc);
    t = "{" BASE ", \"groups\": [{\"name\": \"left\", \"vertices\": [0, 1, 2, 3]}, {\"vertices\": [32, 2]}]}";
    CHECK(parse(t, &sc, err, sizeof err) == 0);
    CHECK(scene_check_cage(&sc, cage, 36, err, sizeof err) == 1);
    CHECK(strstr(err, "groups[1].vertices[1]: cage vertex 2 is already in groups[0] (\"left\")") != NULL);
    scene_free(&sc);
    t = "{" BASE ", \"groups\": [{\"vertices\": [0, 1, 0]}]}";
    CHECK(parse(t, &sc, err, sizeof err) == 0);
    CHECK(scene_check_cage(&sc, cage, 36, err, sizeof err) == 1 &&
          strstr(err, "groups[0].vertices[2]: cage vertex 0 is listed twice"));
    scene_free(&sc);
    /* default pivot: the rest centroid */
    t = "{" BASE ", \"groups\": [{\"vertices\": [32, 33, 34, 35]}]}";
    CHECK(parse(t, &sc, err, sizeof err) == 0);
    CHECK(scene_check_cage(&sc, cage, 36, err, sizeof err) == 0);
    CHECK_NEAR(sc.groups[0].pivot[0], 2.12, 1e-15);
    CHECK_NEAR(sc.groups[0].pivot[1], 0, 1e-15);
    CHECK_NEAR(sc.groups[0].pivot[2], 0, 1e-15);
    scene_free(&sc);
    /* missing files name the key */
    t = "{\"frames\": 2, \"cage\": \"no-such-cage.obj\", \"models\": [\"m.obj\"], \"groups\": [{\"vertices\": [0]}]}";
    CHECK(scene_parse("s.json", test_tmpdir(), t, strlen(t), &sc, err, sizeof err) == 0);
    CHECK(scene_check_files(&sc, err, sizeof err) == 1 && strstr(err, "s.json: cage: cannot read ") &&
          strstr(err, "no-such-cage.obj: No such file"));
    scene_free(&sc);
}

/* Keyframes are hit exactly, for every interpolation and channel. */
static void test_scene_keys_exact(void)
{
    static const char *interp[] = {"linear", "smooth", "step"};
    for (int m = 0; m < 3; m++) {
        char text[2048];
        snprintf(
            text, sizeof text,
            "{" BASE ", \"groups\": [{\"vertices\": [32, 33, 34, 35], \"interpolation\": \"%s\", \"keys\": ["
            "{\"frame\": 1, \"translate\": [0.1, 0.2, 0.3], \"rotate\": {\"axis\": [0, 0, 1], \"angle\": 10}, "
            "\"scale\": 1},"
            "{\"frame\": 7, \"translate\": [1, -2, 0.5], \"rotate\": {\"axis\": [0, 0, 1], \"angle\": 250}, \"scale\": "
            "[2, 1, 0.5]},"
            "{\"frame\": 12.5, \"translate\": [0.7, 0.3, 0], \"rotate\": {\"axis\": [1, 1, 0], \"angle\": -40}, "
            "\"scale\": 1.5},"
            "{\"frame\": 20, \"translate\": [0, 0, 1e-3], \"rotate\": {\"axis\": [1, 1, 0], \"angle\": 0}, \"scale\": "
            "0.75}]},"
            "{\"vertices\": [0, 1, 2, 3], \"interpolation\": \"%s\", \"keys\": ["
            "{\"frame\": 2, \"rotate\": {\"euler\": [10, 20, 30], \"order\": \"zyx\"}}, {\"frame\": 9, \"translate\": "
            "[1, 1, 1]},"
            "{\"frame\": 15, \"rotate\": {\"euler\": [-90, 0, 45], \"order\": \"zyx\"}, \"translate\": [0, 0, 0]}]}]}",
            interp[m], interp[m]);
        scene sc;
        char err[1024];
        int rc = parse(text, &sc, err, sizeof err);
        if (rc) fprintf(stderr, "    %s\n", err);
        CHECK(rc == 0);
        if (rc) continue;
        double cage[36 * 3];
        ring_cage(cage);
        CHECK(scene_check_cage(&sc, cage, 36, err, sizeof err) == 0);
        for (int g = 0; g < sc.group_count; g++) {
            const scene_group *G = &sc.groups[g];
            for (int k = 0; k < G->key_count; k++) {
                const scene_key *K = &G->keys[k];
                double t[3], R[9], s[3], Rk[9];
                scene_group_transform(G, K->frame, t, R, s);
                if (K->has_translate) CHECK(!memcmp(t, K->translate, sizeof t));
                if (K->has_scale) CHECK(!memcmp(s, K->scale, sizeof s));
                if (K->has_rotate) {
                    if (G->rotate_form == SCENE_ROT_AXIS) scene_axis_angle_matrix(K->axis, K->angle, Rk);
                    else scene_euler_matrix(K->euler, G->euler_order, Rk);
                    CHECK(!memcmp(R, Rk, sizeof R));
                }
                /* the targets are the key's transform of the rest handles, exactly */
                if (K->has_translate && K->has_rotate && K->has_scale) {
                    double *tg = malloc(sizeof(double) * 3 * (size_t)sc.handle_count);
                    scene_targets(&sc, cage, K->frame, tg);
                    for (int i = 0; i < G->vertex_count; i++) {
                        const double *p = cage + 3 * G->vertices[i];
                        double d[3];
                        for (int c = 0; c < 3; c++) d[c] = K->scale[c] * (p[c] - G->pivot[c]);
                        for (int c = 0; c < 3; c++) {
                            double want = G->pivot[c] + K->translate[c] +
                                          (Rk[3 * c] * d[0] + Rk[3 * c + 1] * d[1] + Rk[3 * c + 2] * d[2]);
                            CHECK(tg[3 * i + c] == want);
                        }
                    }
                    free(tg);
                }
            }
            /* before the first and after the last key the curves hold */
            double t0[3], R0[9], s0[3], t1[3], R1[9], s1[3];
            scene_group_transform(G, -100, t0, R0, s0);
            scene_group_transform(G, G->keys[0].frame, t1, R1, s1);
            CHECK(!memcmp(t0, t1, sizeof t0) && !memcmp(R0, R1, sizeof R0) && !memcmp(s0, s1, sizeof s0));
            scene_group_transform(G, 1000, t0, R0, s0);
            scene_group_transform(G, G->keys[G->key_count - 1].frame, t1, R1, s1);
            CHECK(!memcmp(t0, t1, sizeof t0) && !memcmp(s0, s1, sizeof s0));
        }
        scene_free(&sc);
    }
}

static double rotation_angle(const double R[9])
{
    double c = (R[0] + R[4] + R[8] - 1) / 2;
    return acos(fmax(-1, fmin(1, c))) * 180 / CLI_PI;
}

static void test_scene_interpolation(void)
{
    const char *text =
        "{" BASE ", \"groups\": ["
        "{\"vertices\": [0], \"keys\": [{\"frame\": 0, \"translate\": [0, 0, 0], \"rotate\": {\"axis\": [0, 0, 1], "
        "\"angle\": 0}},"
        "  {\"frame\": 10, \"translate\": [10, -4, 2], \"rotate\": {\"axis\": [0, 0, 1], \"angle\": 720}},"
        "  {\"frame\": 20, \"rotate\": {\"axis\": [1, 0, 0], \"angle\": 90}}]},"
        "{\"vertices\": [1], \"interpolation\": \"smooth\", \"keys\": [{\"frame\": 0, \"translate\": [0, 0, 0]},"
        "  {\"frame\": 10, \"translate\": [1, 5, 1]}, {\"frame\": 20, \"translate\": [2, 5, 0]}, {\"frame\": 30, "
        "\"translate\": [3, 0, 0]}]},"
        "{\"vertices\": [2], \"interpolation\": \"step\", \"keys\": [{\"frame\": 0, \"scale\": 1}, {\"frame\": 10, "
        "\"scale\": 3}]}"
        "]}";
    scene sc;
    char err[1024];
    int rc = parse(text, &sc, err, sizeof err);
    if (rc) fprintf(stderr, "    %s\n", err);
    CHECK(rc == 0);
    if (rc) return;
    double t[3], R[9], s[3];
    /* linear: halfway is half; one axis: the angle itself is interpolated (two full turns) */
    scene_group_transform(&sc.groups[0], 5, t, R, s);
    CHECK_NEAR(t[0], 5, 1e-15);
    CHECK_NEAR(t[1], -2, 1e-15);
    CHECK_NEAR(t[2], 1, 1e-15);
    CHECK_NEAR(rotation_angle(R), 0, 1e-6); /* 360 degrees */
    scene_group_transform(&sc.groups[0], 2.5, t, R, s);
    CHECK_NEAR(rotation_angle(R), 180, 1e-6);
    CHECK_NEAR(R[0], -1, 1e-12);
    scene_group_transform(&sc.groups[0], 1.25, t, R, s);
    CHECK_NEAR(R[0], 0, 1e-12); /* 90 degrees about z */
    CHECK_NEAR(R[3], 1, 1e-12);
    /* different axes: the shortest arc, halfway is half the relative angle */
    scene_group_transform(&sc.groups[0], 15, t, R, s);
    CHECK_NEAR(rotation_angle(R), 45, 1e-9);
    CHECK_NEAR(R[4], cos(CLI_PI / 4), 1e-12); /* about x */
    CHECK_NEAR(t[0], 10, 0);                  /* translation holds after its last key */
    /* smooth: monotone, no overshoot past the plateau (y 5 at 10 and 20), eases at the ends */
    double prev = -1;
    int monotone_x = 1, within = 1;
    for (double f = 0; f <= 30; f += 0.25) {
        scene_group_transform(&sc.groups[1], f, t, R, s);
        if (t[0] < prev - 1e-15) monotone_x = 0;
        prev = t[0];
        if (t[1] > 5 + 1e-12 || t[1] < -1e-12 || t[2] > 1 + 1e-12 || t[2] < -1e-12) within = 0;
    }
    CHECK(monotone_x);
    CHECK(within);
    scene_group_transform(&sc.groups[1], 15, t, R, s);
    CHECK_NEAR(t[1], 5, 1e-12); /* flat between two equal keys */
    double a[3], b[3];
    scene_group_transform(&sc.groups[1], 1e-4, a, R, s);
    CHECK(a[0] < 1e-4 * 0.1); /* zero velocity at the first key */
    scene_group_transform(&sc.groups[1], 10 - 1e-6, a, R, s);
    scene_group_transform(&sc.groups[1], 10 + 1e-6, b, R, s);
    CHECK_NEAR(a[0], b[0], 1e-6); /* continuous through a key */
    /* step holds the earlier key */
    scene_group_transform(&sc.groups[2], 9.99, t, R, s);
    CHECK(s[0] == 1 && s[2] == 1);
    scene_group_transform(&sc.groups[2], 10, t, R, s);
    CHECK(s[0] == 3);
    scene_free(&sc);
}

static void test_scene_euler(void)
{
    double R[9];
    double e[3] = {90, 0, 90};
    scene_euler_matrix(e, "xyz", R); /* x first: y -> z, then z: z stays */
    double y[3] = {0, 1, 0}, out[3];
    for (int i = 0; i < 3; i++) out[i] = R[3 * i] * y[0] + R[3 * i + 1] * y[1] + R[3 * i + 2] * y[2];
    CHECK_NEAR(out[0], 0, 1e-15);
    CHECK_NEAR(out[1], 0, 1e-15);
    CHECK_NEAR(out[2], 1, 1e-15);
    scene_euler_matrix(e, "zyx", R); /* z first: y -> -x, then x: -x stays */
    for (int i = 0; i < 3; i++) out[i] = R[3 * i] * y[0] + R[3 * i + 1] * y[1] + R[3 * i + 2] * y[2];
    CHECK_NEAR(out[0], -1, 1e-15);
    CHECK_NEAR(out[1], 0, 1e-15);
}

/* ------------------------------------------------------------------ */

static void test_pc2_write_read(void)
{
    char path[512], err[1024];
    snprintf(path, sizeof path, "%s/a.pc2", test_tmpdir());
    pc2_writer w;
    const int32_t n = 5;
    CHECK(pc2_create(&w, path, n, 11, 1, err, sizeof err) == 0);
    float s[4][15];
    for (int f = 0; f < 4; f++)
        for (int i = 0; i < 15; i++) s[f][i] = (float)(f * 100 + i) + 0.25f;
    int order[4] = {2, 0, 3, 1}; /* samples may arrive in any order */
    for (int k = 0; k < 4; k++) CHECK(pc2_write_sample(&w, order[k], s[order[k]], err, sizeof err) == 0);
    CHECK(pc2_finish(&w, 4, err, sizeof err) == 0);
    FILE *f = fopen(path, "rb");
    CHECK(f != NULL);
    if (!f) return;
    unsigned char buf[512];
    size_t got = fread(buf, 1, sizeof buf, f);
    fclose(f);
    CHECK(got == 32 + 4 * 5 * 12);
    static const unsigned char head[32] = {'P', 'O', 'I', 'N', 'T', 'C', 'A',  'C',  'H', 'E', '2',  0,    1, 0, 0, 0,
                                           5,   0,   0,   0,   0,   0,   0x30, 0x41, 0,   0,   0x80, 0x3f, 4, 0, 0, 0};
    CHECK(!memcmp(buf, head, 32)); /* 11.0f = 0x41300000, 1.0f = 0x3f800000 */
    float v;
    memcpy(&v, buf + 32 + 4 * (2 * 15 + 7), 4);
    CHECK(v == s[2][7]);
    pc2_header h;
    CHECK(pc2_read_header(path, &h, err, sizeof err) == 0);
    CHECK(h.points == 5 && h.samples == 4 && h.start == 11 && h.rate == 1);
    float back[15];
    CHECK(pc2_read_sample(path, &h, 3, back, err, sizeof err) == 0 && !memcmp(back, s[3], sizeof back));
    /* a partial cache: the header says what is there */
    char p2[512];
    snprintf(p2, sizeof p2, "%s/partial.pc2", test_tmpdir());
    CHECK(pc2_create(&w, p2, n, 1, 1, err, sizeof err) == 0);
    for (int k = 0; k < 4; k++) CHECK(pc2_write_sample(&w, k, s[k], err, sizeof err) == 0);
    CHECK(pc2_finish(&w, 2, err, sizeof err) == 0);
    CHECK(pc2_read_header(p2, &h, err, sizeof err) == 0 && h.samples == 2);
    /* nothing finished: no file */
    char p3[512];
    snprintf(p3, sizeof p3, "%s/none.pc2", test_tmpdir());
    CHECK(pc2_create(&w, p3, n, 1, 1, err, sizeof err) == 0);
    CHECK(pc2_finish(&w, 0, err, sizeof err) == 0);
    CHECK(access(p3, F_OK) != 0);
    /* truncated and foreign files */
    FILE *t = fopen(p3, "wb");
    fwrite(buf, 1, 32 + 50, t);
    fclose(t);
    CHECK(pc2_read_header(p3, &h, err, sizeof err) == 1 && strstr(err, "truncated"));
    t = fopen(p3, "wb");
    fwrite("POINTCACHE3", 1, 12, t);
    fwrite(buf + 12, 1, 20, t);
    fclose(t);
    CHECK(pc2_read_header(p3, &h, err, sizeof err) == 1 && strstr(err, "not a PC2"));
    memcpy(buf + 12, "\2\0\0\0", 4);
    t = fopen(p3, "wb");
    fwrite(buf, 1, got, t);
    fclose(t);
    CHECK(pc2_read_header(p3, &h, err, sizeof err) == 1 && strstr(err, "version 2"));
}

static void write_part(const char *path, int32_t points, float start, float rate, int samples, float base)
{
    pc2_writer w;
    char err[512];
    float *s = malloc(sizeof(float) * 3 * (size_t)points);
    CHECK(pc2_create(&w, path, points, start, rate, err, sizeof err) == 0);
    for (int k = 0; k < samples; k++) {
        for (int i = 0; i < 3 * points; i++) s[i] = base + (float)(k * 1000 + i);
        CHECK(pc2_write_sample(&w, k, s, err, sizeof err) == 0);
    }
    CHECK(pc2_finish(&w, samples, err, sizeof err) == 0);
    free(s);
}

static void test_pc2_merge(void)
{
    const char *d = test_tmpdir();
    char a[512], b[512], c[512], all[512], out[512], err[1024];
    snprintf(a, sizeof a, "%s/m_a.pc2", d);
    snprintf(b, sizeof b, "%s/m_b.pc2", d);
    snprintf(c, sizeof c, "%s/m_c.pc2", d);
    snprintf(all, sizeof all, "%s/m_all.pc2", d);
    snprintf(out, sizeof out, "%s/m_out.pc2", d);
    /* one run of 10 samples, and the same frames as 3 + 4 + 3 (values depend only on the frame) */
    pc2_writer w;
    float s[21];
    CHECK(pc2_create(&w, all, 7, 1, 1, err, sizeof err) == 0);
    for (int k = 0; k < 10; k++) {
        for (int i = 0; i < 21; i++) s[i] = (float)(k * 31 + i);
        pc2_write_sample(&w, k, s, err, sizeof err);
    }
    CHECK(pc2_finish(&w, 10, err, sizeof err) == 0);
    const int first[3] = {1, 4, 8}, count[3] = {3, 4, 3};
    const char *parts[3] = {c, a, b}; /* given out of order */
    char *names[3] = {a, b, c};
    for (int p = 0; p < 3; p++) {
        CHECK(pc2_create(&w, names[p], 7, (float)first[p], 1, err, sizeof err) == 0);
        for (int k = 0; k < count[p]; k++) {
            int frame = first[p] + k - 1;
            for (int i = 0; i < 21; i++) s[i] = (float)(frame * 31 + i);
            pc2_write_sample(&w, k, s, err, sizeof err);
        }
        CHECK(pc2_finish(&w, count[p], err, sizeof err) == 0);
    }
    CHECK(pc2_merge(out, parts, 3, err, sizeof err) == 0);
    FILE *f1 = fopen(out, "rb"), *f2 = fopen(all, "rb");
    unsigned char x[2048], y[2048];
    size_t n1 = f1 ? fread(x, 1, sizeof x, f1) : 0, n2 = f2 ? fread(y, 1, sizeof y, f2) : 0;
    if (f1) fclose(f1);
    if (f2) fclose(f2);
    CHECK(n1 == 32 + 10 * 7 * 12 && n1 == n2 && !memcmp(x, y, n1));
    /* a gap, an overlap, other point counts, other rates: refused, nothing written */
    unlink(out);
    const char *gap[2] = {a, c};
    CHECK(pc2_merge(out, gap, 2, err, sizeof err) == 1 && strstr(err, "frames are missing"));
    const char *overlap[3] = {a, b, b};
    CHECK(pc2_merge(out, overlap, 3, err, sizeof err) == 1 && strstr(err, "overlap"));
    write_part(c, 8, 8, 1, 3, 0);
    const char *points[3] = {a, b, c};
    CHECK(pc2_merge(out, points, 3, err, sizeof err) == 1 && strstr(err, "8 points"));
    write_part(c, 7, 8, 0.5f, 3, 0);
    CHECK(pc2_merge(out, points, 3, err, sizeof err) == 1 && strstr(err, "sample rate 0.5"));
    CHECK(access(out, F_OK) != 0);
}

/* ------------------------------------------------------------------ */

static void test_render_cube(void)
{
    test_mesh cube = geom_cube();
    render_options o;
    render_options_init(&o);
    o.width = 64;
    o.height = 48;
    unsigned char *rgb = malloc(3 * 64 * 48);
    char err[512];
    render_mesh m = {cube.v, cube.nv, cube.t, cube.nt, {0.8f, 0.7f, 0.6f}};
    CHECK(render_draw(&o, &m, 1, NULL, rgb, err, sizeof err) == 0);
    /* the centre is the shaded cube, the corner is background */
    const unsigned char *c = rgb + 3 * (24 * 64 + 32), *k = rgb + 0;
    CHECK(c[0] > c[2]);                /* clay colour */
    CHECK(k[2] >= k[0] && k[2] > 200); /* light blue-grey background */
    int covered = 0;
    for (int i = 0; i < 64 * 48; i++)
        if (rgb[3 * i] > rgb[3 * i + 2] + 10) covered++;
    CHECK(covered > 64 * 48 / 5 && covered < 64 * 48 * 9 / 10);
    /* a cage wireframe adds blue lines */
    double big[24];
    for (int i = 0; i < 24; i++) big[i] = cube.v[i] * 1.3;
    render_wire w = {big, 8, cube.t, cube.nt, NULL};
    CHECK(render_draw(&o, &m, 1, &w, rgb, err, sizeof err) == 0);
    int blue = 0;
    for (int i = 0; i < 64 * 48; i++)
        if (rgb[3 * i + 2] > rgb[3 * i] + 60) blue++;
    CHECK(blue > 50);
    char path[512];
    snprintf(path, sizeof path, "%s/cube.png", test_tmpdir());
    CHECK(render_write_png(path, rgb, 64, 48, err, sizeof err) == 0);
    FILE *f = fopen(path, "rb");
    unsigned char head[24] = {0};
    if (f) {
        CHECK(fread(head, 1, 24, f) == 24);
        fclose(f);
    }
    CHECK(!memcmp(head, "\x89PNG\r\n\x1a\n", 8));
    CHECK(head[16] == 0 && head[19] == 64 && head[23] == 48); /* IHDR width, height */
    /* an unwritable place: a message, no file */
    CHECK(render_write_png("/nonexistent-dir/x.png", rgb, 64, 48, err, sizeof err) == 1 && strstr(err, "x.png"));
    o.width = 4;
    CHECK(render_draw(&o, &m, 1, NULL, rgb, err, sizeof err) == 1);
    free(rgb);
    geom_free(&cube);
}

/* The affine shortcut of `animate` rests on the Laplacian solve being
 * affine in the targets: solve(u) = solve(u0) + sum_k R_k (u - u0)_k. */
static void test_scene_solver_affine(void)
{
    cd_context_options co;
    cd_context_options_init(&co);
    co.backend = CD_BACKEND_REFERENCE;
    cd_context *ctx = NULL;
    CHECK(cd_context_create(&co, &ctx, NULL, 0) == CD_OK);
    test_mesh ico = geom_icosphere(1);
    cd_cage *cage = NULL;
    CHECK(cd_cage_create(ctx, ico.v, ico.nv, ico.t, ico.nt, &cage, NULL) == CD_OK);
    int32_t handles[3] = {0, 5, 17};
    for (int variant = 0; variant < 3; variant++) {
        cd_solver_options so;
        cd_solver_options_init(&so);
        if (variant == 1) so.exact = 1;
        if (variant == 2) {
            so.laplacian = CD_LAPLACIAN_COTAN;
            so.weight = 3;
        }
        cd_solver *s = NULL;
        CHECK(cd_solver_create(ctx, cage, handles, 3, &so, &s) == CD_OK);
        if (!s) continue;
        int32_t m = ico.nv;
        double u0[9], u[9], p0[42 * 3], r[9][42 * 3], pu[42 * 3], q[42 * 3];
        for (int h = 0; h < 3; h++) memcpy(u0 + 3 * h, ico.v + 3 * handles[h], sizeof(double) * 3);
        CHECK(cd_solver_solve(ctx, s, u0, TARGETS_LEN(s), p0, 3 * (size_t)m) == CD_OK);
        for (int k = 0; k < 9; k++) {
            memcpy(u, u0, sizeof u);
            u[k] += 1;
            CHECK(cd_solver_solve(ctx, s, u, TARGETS_LEN(s), r[k], 3 * (size_t)m) == CD_OK);
            for (int i = 0; i < 3 * m; i++) r[k][i] -= p0[i];
        }
        unsigned seed = 7;
        for (int k = 0; k < 9; k++) u[k] = u0[k] + geom_random(&seed, -0.5, 0.5);
        CHECK(cd_solver_solve(ctx, s, u, TARGETS_LEN(s), pu, 3 * (size_t)m) == CD_OK);
        double worst = 0;
        for (int i = 0; i < 3 * m; i++) {
            q[i] = p0[i];
            for (int k = 0; k < 9; k++) q[i] += r[k][i] * (u[k] - u0[k]);
            worst = fmax(worst, fabs(q[i] - pu[i]));
        }
        CHECK_NEAR(worst, 0, 1e-10);
        /* and the responses separate per coordinate (one matrix for x, y, z) */
        double sep = 0;
        for (int h = 0; h < 3; h++)
            for (int i = 0; i < m; i++) {
                sep = fmax(sep, fabs(r[3 * h][3 * i + 1]) + fabs(r[3 * h][3 * i + 2]));
                sep = fmax(sep, fabs(r[3 * h + 1][3 * i + 1] - r[3 * h][3 * i]));
            }
        CHECK_NEAR(sep, 0, 1e-10);
        cd_solver_destroy(s);
    }
    cd_cage_destroy(cage);
    geom_free(&ico);
    cd_context_destroy(ctx);
}

void register_scene_tests(void)
{
    test_register("scene_parse_valid", test_scene_parse_valid);
    test_register("scene_output_path", test_scene_output_path);
    test_register("scene_errors_name_json_path", test_scene_errors);
    test_register("scene_check_cage", test_scene_check_cage);
    test_register("scene_keys_hit_exactly", test_scene_keys_exact);
    test_register("scene_interpolation", test_scene_interpolation);
    test_register("scene_euler_order", test_scene_euler);
    test_register("scene_pc2_write_read", test_pc2_write_read);
    test_register("scene_pc2_merge", test_pc2_merge);
    test_register("scene_render_cube", test_render_cube);
    test_register("scene_solver_affine", test_scene_solver_affine);
}
