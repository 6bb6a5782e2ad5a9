//! Peak stack use: the free RAM below the stack is painted with a pattern
//! at boot, and the lowest word that no longer holds it marks the deepest
//! the stack has grown.

use core::ptr::{addr_of, read_volatile, write_volatile};

const PAINT: u32 = 0x5AFE_C0DE;
/// Words just below the stack pointer left unpainted (the painting code's
/// own frame lives there).
const MARGIN: usize = 64;

extern "C" {
    /// End of .bss/.uninit, 4-aligned (cortex-m-rt's link.x); the stack
    /// may grow down to here.
    static _stack_end: u32;
    /// Initial stack pointer, the top of RAM.
    static _stack_start: u32;
}

fn bottom() -> usize {
    addr_of!(_stack_end) as usize
}

fn top() -> usize {
    addr_of!(_stack_start) as usize
}

/// Fills the RAM between the end of the statics and the current stack
/// pointer (less a margin) with the pattern.
pub fn paint() {
    let sp = cortex_m::register::msp::read() as usize;
    let end = sp.saturating_sub(4 * MARGIN);
    let mut a = bottom();
    while a < end {
        // SAFETY: [bottom, sp − margin) is RAM that nothing uses yet: below
        // every live stack frame and above every static.
        unsafe { write_volatile(a as *mut u32, PAINT) };
        a += 4;
    }
}

/// Bytes of stack used at the deepest so far (an upper bound within one
/// word; the margin left unpainted counts as used).
pub fn peak() -> usize {
    let mut a = bottom();
    let top = top();
    // SAFETY: reads of RAM between the statics and the top of the stack.
    while a < top && unsafe { read_volatile(a as *const u32) } == PAINT {
        a += 4;
    }
    top - a
}
