/* The C example on an emulated Cortex-M4F (QEMU mps2-an386): vector table,
 * reset handler (FPU on, .data/.bss, semihosting stdio from newlib's
 * librdimon), the flight, the peak stack, exit with the flight's code. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "flight.h"
#include "glider_policy.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _stack_bottom, _stack_top;
extern void initialise_monitor_handles(void);
int main(void);

#define PAINT 0xc5c5c5c5u

static void paint_stack(void) {
    uint32_t *sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    for (uint32_t *p = &_stack_bottom; p < sp - 16; p++) *p = PAINT;
}

static uint32_t peak_stack(void) {
    uint32_t *p = &_stack_bottom;
    while (p < &_stack_top && *p == PAINT) p++;
    return (uint32_t)((uintptr_t)&_stack_top - (uintptr_t)p);
}

void Reset_Handler(void) {
    /* CP10/CP11 full access (the FPU), before any floating-point code. */
    *(volatile uint32_t *)0xE000ED88 |= 0xFu << 20;
    __asm volatile("dsb\n\tisb");
    uint32_t *src = &_sidata;
    for (uint32_t *d = &_sdata; d < &_edata;) *d++ = *src++;
    for (uint32_t *d = &_sbss; d < &_ebss;) *d++ = 0;
    initialise_monitor_handles();
    exit(main());
}

void Fault_Handler(void) {
    printf("ERROR fault\n");
    exit(102);
}

__attribute__((section(".isr_vector"), used))
static void (*const vectors[16])(void) = {
    (void (*)(void))&_stack_top, Reset_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, 0, 0, 0, 0,
    Fault_Handler, Fault_Handler, 0, Fault_Handler, Fault_Handler,
};

/* Peak stack of one call of `f`: paint below the current stack pointer,
 * call, find the deepest word written. */
static uint32_t stack_of(void (*f)(void)) {
    uint32_t *sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    for (uint32_t *p = &_stack_bottom; p < sp - 16; p++) *p = PAINT;
    f();
    uint32_t *p = &_stack_bottom;
    while (p < sp && *p == PAINT) p++;
    return (uint32_t)((uintptr_t)sp - (uintptr_t)p);
}

static GliderPolicy probe_policy;
static float probe_scratch[520];
static volatile float probe_sink;

static void probe_validate(void) {
    const uint8_t *blob;
    size_t len;
    glider_c_blob(&blob, &len);
    probe_sink = (float)glider_policy_validate(blob, len, &probe_policy);
}

static void probe_torque(void) {
    /* A mid-flight state (as scripts/measure-firmware.sh uses). */
    GliderState s = {31.5f, -18.25f, 2.1f, 1.3f, -0.2f, 0.15f};
    float tau = 0.0f;
    glider_controller_torque(&probe_policy, &s, probe_scratch, 520, &tau);
    probe_sink = tau;
}

static void probe_torque_far(void) {
    /* A large angle: sinf/cosf take their slow argument reduction. */
    GliderState s = {31.5f, -18.25f, 1.0e6f, 1.3f, -0.2f, 0.15f};
    float tau = 0.0f;
    glider_controller_torque(&probe_policy, &s, probe_scratch, 520, &tau);
    probe_sink = tau;
}

int main(void) {
    /* The stack of the C ABI calls themselves (callee frames only). */
    uint32_t sv = stack_of(probe_validate);
    uint32_t st = stack_of(probe_torque);
    uint32_t sf = stack_of(probe_torque_far);
    paint_stack();
    int code = glider_c_flight();
    if (code == 0) {
        printf("STACK %lu\n", (unsigned long)peak_stack());
        printf("STACK_CALLS validate %lu torque %lu torque_large_theta %lu\n", (unsigned long)sv,
               (unsigned long)st, (unsigned long)sf);
        printf("DONE\n");
    }
    return code;
}
