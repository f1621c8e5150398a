/* Drives a character for 60 s through the C ABI, as an engine would, and checks every error
 * path a caller can hit, then steers a character of a steerable model through a left turn.
 * Usage: drive MODEL_DIR SEED.bvh STEER_MODEL_DIR STEER_SEED.bvh. Exits 0 when all is well. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "daelstm.h"

#define CHECK(call, want)                                                             \
    do {                                                                              \
        DaelstmStatus got = (call);                                                   \
        if (got != (want)) {                                                          \
            fprintf(stderr, "%s:%d: %s gave %d, not %d: %s\n", __FILE__, __LINE__,    \
                    #call, (int)got, (int)(want), daelstm_last_error());              \
            return 1;                                                                 \
        }                                                                             \
    } while (0)

int main(int argc, char **argv) {
    if (argc != 6) {
        fprintf(stderr,
                "usage: drive MODEL_DIR SEED.bvh STEER_MODEL_DIR STEER_SEED.bvh PLAIN_MODEL_DIR\n");
        return 2;
    }
    DaelstmModel model = 0;
    CHECK(daelstm_model_load(argv[1], &model), DAELSTM_STATUS_OK);
    DaelstmModelInfo info;
    CHECK(daelstm_model_info(model, &info), DAELSTM_STATUS_OK);
    const char *name = NULL;
    CHECK(daelstm_model_joint_name(model, 0, &name), DAELSTM_STATUS_OK);
    printf("model: %zu joints, %zu channels, %.0f fps, root %s\n", info.joints, info.channels,
           info.fps, name);

    DaelstmPredictor walker = 0;
    CHECK(daelstm_predictor_from_bvh(model, argv[2], 50, &walker), DAELSTM_STATUS_OK);
    size_t steps = (size_t)(60.0 * info.fps);
    float *rotations = malloc(4 * info.joints * sizeof(float));
    double *frame = malloc(info.channels * sizeof(double));
    /* The walk's last 30 frames, to seed a crowd from. */
    enum { KEPT = 30 };
    double *kept = malloc(KEPT * info.channels * sizeof(double));
    float root[3], start[3];
    double travelled = 0.0;
    for (size_t t = 0; t < steps; t++) {
        CHECK(daelstm_predictor_step(walker, rotations, 4 * info.joints, root, 3),
              DAELSTM_STATUS_OK);
        if (t == 0) memcpy(start, root, sizeof root);
        if (t + KEPT >= steps) {
            double *at = kept + (t + KEPT - steps) * info.channels;
            CHECK(daelstm_predictor_frame(walker, 0, at, info.channels), DAELSTM_STATUS_OK);
        }
        for (size_t j = 0; j < info.joints; j++) {
            float *q = rotations + 4 * j;
            float norm = sqrtf(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
            if (!(fabsf(norm - 1.0f) < 1e-3f)) {
                fprintf(stderr, "step %zu, joint %zu: |q| = %f\n", t, j, norm);
                return 1;
            }
        }
    }
    travelled = hypot(root[0] - start[0], root[2] - start[2]);
    CHECK(daelstm_predictor_frame(walker, 0, frame, info.channels), DAELSTM_STATUS_OK);
    /* Each joint's translation: the root's is the root position the step wrote. */
    float *translations = malloc(3 * info.joints * sizeof(float));
    CHECK(daelstm_predictor_translations(walker, 0, translations, 3 * info.joints),
          DAELSTM_STATUS_OK);
    if (memcmp(translations, root, sizeof root) != 0) {
        fprintf(stderr, "the root's translation is not the root\n");
        return 1;
    }
    CHECK(daelstm_predictor_translations(walker, 0, translations, 3),
          DAELSTM_STATUS_INVALID_ARGUMENT);
    free(translations);
    printf("walked %zu steps, %.1f units from the start on the floor\n", steps, travelled);

    /* A crowd: three characters seeded with 10 frames each, 10 frames apart in the walk. */
    enum { CROWD = 3, SEED = 10 };
    double *seeds = malloc(CROWD * SEED * info.channels * sizeof(double));
    for (size_t c = 0; c < CROWD; c++)
        memcpy(seeds + c * SEED * info.channels, kept + c * SEED * info.channels,
               SEED * info.channels * sizeof(double));
    DaelstmPredictor crowd = 0, second = 0;
    CHECK(daelstm_predictor_new(model, seeds, CROWD * SEED * info.channels, CROWD, SEED, &crowd),
          DAELSTM_STATUS_OK);
    size_t characters = 0;
    CHECK(daelstm_predictor_characters(crowd, &characters), DAELSTM_STATUS_OK);
    float *poses = malloc(CROWD * 4 * info.joints * sizeof(float));
    float roots[CROWD * 3];
    for (size_t t = 0; t < steps; t++)
        CHECK(daelstm_predictor_step(crowd, poses, CROWD * 4 * info.joints, roots, CROWD * 3),
              DAELSTM_STATUS_OK);
    int apart = memcmp(poses, poses + 4 * info.joints, 4 * info.joints * sizeof(float)) != 0;
    for (size_t i = 0; i < CROWD * 4 * info.joints; i++)
        if (!isfinite(poses[i])) apart = 0;
    printf("crowd of %zu walked %zu steps, poses apart: %s\n", characters, steps,
           apart ? "yes" : "no");
    if (characters != CROWD || !apart) return 1;

    /* What a caller can get wrong: each is an error with a message, never a crash. */
    CHECK(daelstm_model_load(NULL, &model), DAELSTM_STATUS_NULL_POINTER);
    DaelstmModel none = 0;
    CHECK(daelstm_model_load("no/such/run", &none), DAELSTM_STATUS_LOAD_FAILED);
    if (strstr(daelstm_last_error(), "no/such/run") == NULL) {
        fprintf(stderr, "the message names the folder: %s\n", daelstm_last_error());
        return 1;
    }
    CHECK(daelstm_predictor_step(walker, rotations, 3, root, 3), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_step(crowd, poses, CROWD * 4 * info.joints, roots, 3),
          DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_new(model, frame, info.channels - 1, 1, 1, &second),
          DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_new(model, NULL, 0, 1, 1, &second), DAELSTM_STATUS_NULL_POINTER);
    CHECK(daelstm_predictor_frame(crowd, CROWD, frame, info.channels),
          DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_model_joint_name(model, info.joints, &name), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_from_bvh(model, argv[2], 100000, &second),
          DAELSTM_STATUS_INVALID_ARGUMENT);

    /* A model trained without controls refuses them. */
    DaelstmModel plain = 0;
    DaelstmPredictor unsteered = 0;
    CHECK(daelstm_model_load(argv[5], &plain), DAELSTM_STATUS_OK);
    CHECK(daelstm_predictor_from_bvh(plain, argv[2], 50, &unsteered), DAELSTM_STATUS_OK);
    CHECK(daelstm_predictor_steer(unsteered, 0, 1.0, 1.2), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_follow(unsteered, 0, 1.0, 1.2), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_turn(unsteered, 0, 1.0), DAELSTM_STATUS_INVALID_ARGUMENT);
    double facing, xz[2];
    CHECK(daelstm_predictor_facing(unsteered, 0, &facing, xz), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_free(unsteered), DAELSTM_STATUS_OK);
    CHECK(daelstm_model_free(plain), DAELSTM_STATUS_OK);

    /* Freed handles stay dead; a predictor outlives its model's handle. */
    CHECK(daelstm_model_free(model), DAELSTM_STATUS_OK);
    CHECK(daelstm_model_free(model), DAELSTM_STATUS_UNKNOWN_HANDLE);
    CHECK(daelstm_model_info(model, &info), DAELSTM_STATUS_UNKNOWN_HANDLE);
    CHECK(daelstm_predictor_step(walker, rotations, 4 * info.joints, root, 3), DAELSTM_STATUS_OK);
    CHECK(daelstm_predictor_free(walker), DAELSTM_STATUS_OK);
    CHECK(daelstm_predictor_step(walker, rotations, 4 * info.joints, root, 3),
          DAELSTM_STATUS_UNKNOWN_HANDLE);
    CHECK(daelstm_predictor_free(crowd), DAELSTM_STATUS_OK);
    CHECK(daelstm_predictor_free(12345), DAELSTM_STATUS_UNKNOWN_HANDLE);
    free(rotations);
    free(frame);
    free(kept);
    free(seeds);
    free(poses);

    /* A steerable model: asked to face 90 degrees left of where it starts, it turns there
     * within two seconds, walking on. */
    DaelstmModel steer = 0;
    DaelstmPredictor steered = 0;
    CHECK(daelstm_model_load(argv[3], &steer), DAELSTM_STATUS_OK);
    CHECK(daelstm_model_info(steer, &info), DAELSTM_STATUS_OK);
    CHECK(daelstm_predictor_from_bvh(steer, argv[4], 50, &steered), DAELSTM_STATUS_OK);
    rotations = malloc(4 * info.joints * sizeof(float));
    CHECK(daelstm_predictor_step(steered, rotations, 4 * info.joints, root, 3), DAELSTM_STATUS_OK);
    double facing0, from[2];
    CHECK(daelstm_predictor_facing(steered, 0, &facing0, from), DAELSTM_STATUS_OK);
    const double pi = 3.14159265358979323846, left = facing0 + 0.5 * pi;
    for (size_t t = 0; t < (size_t)(2.0 * info.fps); t++) {
        CHECK(daelstm_predictor_facing(steered, 0, &facing, xz), DAELSTM_STATUS_OK);
        CHECK(daelstm_predictor_steer(steered, 0, left - facing, 1.2), DAELSTM_STATUS_OK);
        CHECK(daelstm_predictor_step(steered, rotations, 4 * info.joints, root, 3),
              DAELSTM_STATUS_OK);
    }
    CHECK(daelstm_predictor_facing(steered, 0, &facing, xz), DAELSTM_STATUS_OK);
    double turned = (facing - facing0) * 180.0 / pi;
    double moved = hypot(xz[0] - from[0], xz[1] - from[1]);
    printf("steered: turned %.0f degrees, moved %.0f units\n", turned, moved);
    if (fabs(turned - 90.0) > 25.0 || !(moved > 0.0)) return 1;
    /* Played at 1.4 model frames a step it covers about twice the ground it covers at 0.7. */
    double covered[2];
    const double rates[2] = {1.4, 0.7};
    for (int k = 0; k < 2; k++) {
        CHECK(daelstm_predictor_pace(steered, 0, rates[k]), DAELSTM_STATUS_OK);
        CHECK(daelstm_predictor_facing(steered, 0, &facing, from), DAELSTM_STATUS_OK);
        for (size_t t = 0; t < (size_t)(2.0 * info.fps); t++) {
            CHECK(daelstm_predictor_steer(steered, 0, 0.0, 1.2), DAELSTM_STATUS_OK);
            CHECK(daelstm_predictor_step(steered, rotations, 4 * info.joints, root, 3),
                  DAELSTM_STATUS_OK);
        }
        CHECK(daelstm_predictor_facing(steered, 0, &facing, xz), DAELSTM_STATUS_OK);
        covered[k] = hypot(xz[0] - from[0], xz[1] - from[1]);
    }
    printf("paced: %.0f units in 2 s at 1.4, %.0f at 0.7\n", covered[0], covered[1]);
    if (!(covered[0] > 1.5 * covered[1])) return 1;
    /* Turned a quarter turn, it faces a quarter turn further at once. */
    double before;
    CHECK(daelstm_predictor_facing(steered, 0, &before, xz), DAELSTM_STATUS_OK);
    CHECK(daelstm_predictor_turn(steered, 0, 0.5 * pi), DAELSTM_STATUS_OK);
    CHECK(daelstm_predictor_facing(steered, 0, &facing, xz), DAELSTM_STATUS_OK);
    if (fabs(facing - before - 0.5 * pi) > 1e-9) return 1;
    CHECK(daelstm_predictor_turn(steered, 0, INFINITY), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_turn(steered, 1, 0.1), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_pace(steered, 0, 3.0), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_pace(steered, 1, 1.0), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_steer(steered, 1, 0.0, 1.2), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_steer(steered, 0, NAN, 1.2), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_steer(steered, 0, 0.0, -1.0), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_facing(steered, 0, NULL, xz), DAELSTM_STATUS_NULL_POINTER);
    CHECK(daelstm_predictor_free(steered), DAELSTM_STATUS_OK);

    /* Asked to follow a heading, the library steers itself: a zigzag of 90 degree corners
     * every 4 s, each met within 25 degrees a second after it, for 60 s, at about the speed. */
    DaelstmPredictor follower = 0;
    CHECK(daelstm_predictor_from_bvh(steer, argv[4], 50, &follower), DAELSTM_STATUS_OK);
    CHECK(daelstm_predictor_facing(follower, 0, &facing0, from), DAELSTM_STATUS_OK);
    double worst = 0.0;
    const size_t corner = (size_t)(4.0 * info.fps), minute = (size_t)(60.0 * info.fps);
    for (size_t t = 0; t < minute; t++) {
        double heading = facing0 + ((t / corner) % 2 == 0 ? 0.25 : -0.25) * pi;
        CHECK(daelstm_predictor_follow(follower, 0, heading, 1.4), DAELSTM_STATUS_OK);
        CHECK(daelstm_predictor_step(follower, rotations, 4 * info.joints, root, 3),
              DAELSTM_STATUS_OK);
        if (t % corner == (size_t)info.fps && t > corner) {
            CHECK(daelstm_predictor_facing(follower, 0, &facing, xz), DAELSTM_STATUS_OK);
            double off = fabs(remainder(facing - heading, 2.0 * pi)) * 180.0 / pi;
            if (off > worst) worst = off;
        }
    }
    CHECK(daelstm_predictor_facing(follower, 0, &facing, xz), DAELSTM_STATUS_OK);
    /* The Bandai-Namco skeleton's units are centimetres. */
    double along = hypot(xz[0] - from[0], xz[1] - from[1]) / 100.0;
    printf("followed: worst corner %.0f degrees off a second after it, %.0f m from the start\n",
           worst, along);
    if (!(worst < 25.0) || !(along > 0.5 * 1.4 * 60.0 * 0.7071)) return 1;
    /* A raw control lets it go; other models, bad numbers and characters are refused. */
    CHECK(daelstm_predictor_steer(follower, 0, 0.0, 1.4), DAELSTM_STATUS_OK);
    CHECK(daelstm_predictor_step(follower, rotations, 4 * info.joints, root, 3), DAELSTM_STATUS_OK);
    CHECK(daelstm_predictor_follow(follower, 0, NAN, 1.4), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_follow(follower, 0, 0.0, -1.0), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_follow(follower, 1, 0.0, 1.4), DAELSTM_STATUS_INVALID_ARGUMENT);
    CHECK(daelstm_predictor_free(follower), DAELSTM_STATUS_OK);
    CHECK(daelstm_model_free(steer), DAELSTM_STATUS_OK);
    free(rotations);
    printf("ok\n");
    return 0;
}
