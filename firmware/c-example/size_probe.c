/* Flash and RAM of the controller path alone (scripts/measure-c-example.sh):
 * built once without and once with -DPROBE_CONTROLLER, which validates the
 * embedded blob and runs one controller step; the difference of the two
 * images is what the C ABI costs a flight stack. No stdio: a minimal vector
 * table and a semihosting exit. */
#include <stdint.h>

#include "glider_policy.h"

#ifdef PROBE_CONTROLLER
#include GLIDER_BLOB_HEADER
static GliderPolicy policy;
static float scratch[136];
volatile GliderState probe_state;
volatile float probe_sink;
#endif

extern uint32_t _stack_top;

static void semihosting_exit(uint32_t code) {
    uint32_t block[2] = {0x20026, code}; /* ADP_Stopped_ApplicationExit */
    register uint32_t r0 __asm("r0") = 0x20; /* SYS_EXIT_EXTENDED */
    register uint32_t *r1 __asm("r1") = block;
    __asm volatile("bkpt 0xab" : : "r"(r0), "r"(r1) : "memory");
    for (;;) {}
}

void Reset_Handler(void) {
    *(volatile uint32_t *)0xE000ED88 |= 0xFu << 20;
    __asm volatile("dsb\n\tisb");
    uint32_t code = 0;
#ifdef PROBE_CONTROLLER
    GliderState s = probe_state;
    float tau = 0.0f;
    code = glider_policy_validate(GLIDER_BLOB, sizeof GLIDER_BLOB, &policy);
    if (code == 0) code = glider_controller_torque(&policy, &s, scratch, 136, &tau);
    probe_sink = tau;
#endif
    semihosting_exit(code);
}

__attribute__((section(".isr_vector"), used))
static void (*const vectors[2])(void) = {(void (*)(void))&_stack_top, Reset_Handler};
