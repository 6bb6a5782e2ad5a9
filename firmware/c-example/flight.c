/* The closed loop of a glider policy through the C ABI of policy-runtime
 * (include/glider_policy.h): validate the embedded blob, then every control
 * interval read the plant's state, ask the controller for the torque, hold
 * it. The plant is glider-core's f32 body behind the same library
 * (glider_sim_*), so the flight equals, bit for bit, the one the Rust
 * firmware and the host fly.
 *
 * Output, one record a line (floats as the 8 hex digits of their bits):
 *   BOOT glider-c-example
 *   POLICY <inputs>-<h1>-...-<outputs> <n> bytes <macs> macs <scratch> scratch <name>
 *   TAU <k> <tau>
 *   LAND <outcome> <steps> <x> <y> <theta> <u> <v> <w> <T> <E>
 *   DONE
 * or `ERROR <status> <message>` and exit code 2 (policy rejected) or 3
 * (plant or controller refused).
 *
 * The blob is GLIDER_BLOB, a C array from `glider export --format c`
 * included as GLIDER_BLOB_HEADER. With -DGLIDER_CORRUPT_AT=k the blob is
 * copied to RAM and byte k flipped first (the refusal test). */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "glider_policy.h"
#include "flight.h"

#include GLIDER_BLOB_HEADER

/* Enough for a 7→256→…→1 policy: 7 + 2·256 + 1 floats. */
#define SCRATCH_LEN 520

static GliderPolicy policy;
static GliderSim sim;
static float scratch[SCRATCH_LEN];

#ifdef GLIDER_CORRUPT_AT
static uint8_t corrupt[sizeof GLIDER_BLOB] __attribute__((aligned(4)));
#endif

static const char *outcome_name(uint32_t o) {
    switch (o) {
    case GLIDER_OUTCOME_LANDED: return "landed";
    case GLIDER_OUTCOME_OUT_OF_BOUNDS: return "out_of_bounds";
    case GLIDER_OUTCOME_TIME_LIMIT: return "time_limit";
    case GLIDER_OUTCOME_NON_FINITE: return "non_finite";
    default: return "flying";
    }
}

static uint32_t bits(float f) {
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

static int fail(int code, GliderStatus st) {
    printf("ERROR %u %s\n", (unsigned)st, glider_status_message((uint32_t)st));
    return code;
}

void glider_c_blob(const uint8_t **blob, size_t *len) {
    *blob = GLIDER_BLOB;
    *len = sizeof GLIDER_BLOB;
}

int glider_c_flight(void) {
    const uint8_t *blob = GLIDER_BLOB;
    size_t len = sizeof GLIDER_BLOB;
    printf("BOOT glider-c-example\n");
#ifdef GLIDER_CORRUPT_AT
    memcpy(corrupt, GLIDER_BLOB, sizeof corrupt);
    corrupt[(GLIDER_CORRUPT_AT) % sizeof corrupt] ^= 0x20;
    blob = corrupt;
#endif
    GliderStatus st = glider_policy_validate(blob, len, &policy);
    if (st != GLIDER_STATUS_OK) return fail(2, st);

    GliderArch arch;
    GliderMetadata meta;
    if ((st = glider_policy_arch(&policy, &arch)) != GLIDER_STATUS_OK) return fail(2, st);
    if ((st = glider_policy_metadata(&policy, &meta)) != GLIDER_STATUS_OK) return fail(2, st);
    printf("POLICY %u", (unsigned)arch.inputs);
    for (uint32_t i = 0; i < arch.n_hidden; i++) printf("-%u", (unsigned)arch.hidden[i]);
    printf("-%u %u bytes %u macs %u scratch %s\n", (unsigned)arch.outputs, (unsigned)len,
           (unsigned)arch.macs, (unsigned)arch.scratch_len, meta.name);

    if ((st = glider_sim_init(&sim, &policy)) != GLIDER_STATUS_OK) return fail(3, st);
    GliderSimStatus s;
    for (uint32_t k = 0;; k++) {
        if ((st = glider_sim_status(&sim, &s)) != GLIDER_STATUS_OK) return fail(3, st);
        if (s.outcome != GLIDER_OUTCOME_FLYING) break;
        /* The control step a flight stack makes every Δt. */
        float tau;
        st = glider_controller_torque(&policy, &s.state, scratch, SCRATCH_LEN, &tau);
        if (st != GLIDER_STATUS_OK) return fail(3, st);
        printf("TAU %u %08lx\n", (unsigned)k, (unsigned long)bits(tau));
        if ((st = glider_sim_step(&sim, tau)) != GLIDER_STATUS_OK) return fail(3, st);
    }
    printf("LAND %s %u %08lx %08lx %08lx %08lx %08lx %08lx %08lx %08lx\n",
           outcome_name(s.outcome), (unsigned)s.steps, (unsigned long)bits(s.state.x),
           (unsigned long)bits(s.state.y), (unsigned long)bits(s.state.theta),
           (unsigned long)bits(s.state.u), (unsigned long)bits(s.state.v),
           (unsigned long)bits(s.state.w), (unsigned long)bits(s.time),
           (unsigned long)bits(s.energy));
    return 0;
}
