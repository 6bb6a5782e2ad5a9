/* The C example on an emulated Cortex-M4F (QEMU mps2-an386): vector table,
 * reset handler (FPU on, .data/.bss, semihosting stdio from newlib's
 * librdimon), the flight, the peak stack, exit with the flight's code. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "flight.h"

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

int main(void) {
    paint_stack();
    int code = glider_c_flight();
    if (code == 0) {
        printf("STACK %lu\n", (unsigned long)peak_stack());
        printf("DONE\n");
    }
    return code;
}
