//! The dense kernel's inner loop for hard-float ARM (`thumbv7em-none-eabihf`
//! and other `eabihf` targets): four output rows at a time, four inputs per
//! iteration, each row's four weights fetched with one `vldmia` and
//! accumulated with four chained `vmla.f32` — about 1.4 executed
//! instructions per multiply-accumulate in the loop, against 2.4 for the
//! compiler's `vldr` per weight.
//!
//! Bits: `vmla.f32 Sd, Sn, Sm` is the *chained* multiply-accumulate (the
//! product is rounded to f32, then the sum; ARMv7-M ARM, A7.7.236), the
//! same two roundings as `acc + w * x`; each row's accumulator takes its
//! inputs in ascending order, exactly as [`super::dot`] does. The QEMU tests
//! (`host-tests/tests/qemu.rs`, `c_example.rs`) check every torque of whole
//! flights against the host's bits.

use core::arch::asm;

/// Rows per block of the ARM kernel.
pub(crate) const ROWS: usize = 4;

/// `acc[r]` plus the dot product of row `r` of `w` (rows back to back, `n =
/// x.len()` each) and `x`, for `r = 0..4`, each summed left to right.
#[inline(always)]
pub(crate) fn dot_rows(acc: [f32; ROWS], w: &[f32], x: &[f32]) -> [f32; ROWS] {
    let n = x.len();
    if w.len() != ROWS * n {
        return acc;
    }
    let mut a = acc;
    let chunks = n / 4;
    if chunks > 0 {
        let xp = x.as_ptr();
        let p0 = w.as_ptr();
        // SAFETY: row r starts at r·n < w.len(); the loop reads 4·chunks ≤ n
        // floats from each row and from x, all in bounds; the pointers are
        // f32-aligned (slices of f32); `a` is 4 writable f32. The asm writes
        // only `a`, the clobbered registers and its pointer/counter
        // operands.
        unsafe {
            let p1 = p0.add(n);
            let p2 = p0.add(2 * n);
            let p3 = p0.add(3 * n);
            // The accumulators go through memory (`a`): rustc does not let
            // f32 values be bound to `s` registers on this target (it does
            // not derive `vfp2` from the target's `+vfp4d16sp`), but it
            // accepts them as clobbers.
            asm!(
                "vldmia {acc}, {{s0-s3}}",
                "2:",
                "vldmia {x}!, {{s4-s7}}",
                "vldmia {p0}!, {{s8-s11}}",
                "vmla.f32 s0, s8, s4",
                "vmla.f32 s0, s9, s5",
                "vmla.f32 s0, s10, s6",
                "vmla.f32 s0, s11, s7",
                "vldmia {p1}!, {{s8-s11}}",
                "vmla.f32 s1, s8, s4",
                "vmla.f32 s1, s9, s5",
                "vmla.f32 s1, s10, s6",
                "vmla.f32 s1, s11, s7",
                "vldmia {p2}!, {{s8-s11}}",
                "vmla.f32 s2, s8, s4",
                "vmla.f32 s2, s9, s5",
                "vmla.f32 s2, s10, s6",
                "vmla.f32 s2, s11, s7",
                "vldmia {p3}!, {{s8-s11}}",
                "vmla.f32 s3, s8, s4",
                "vmla.f32 s3, s9, s5",
                "vmla.f32 s3, s10, s6",
                "vmla.f32 s3, s11, s7",
                "subs {k}, {k}, #1",
                "bne 2b",
                "vstmia {acc}, {{s0-s3}}",
                acc = in(reg) a.as_mut_ptr(),
                x = inout(reg) xp => _,
                p0 = inout(reg) p0 => _,
                p1 = inout(reg) p1 => _,
                p2 = inout(reg) p2 => _,
                p3 = inout(reg) p3 => _,
                k = inout(reg) chunks => _,
                out("s0") _,
                out("s1") _,
                out("s2") _,
                out("s3") _,
                out("s4") _,
                out("s5") _,
                out("s6") _,
                out("s7") _,
                out("s8") _,
                out("s9") _,
                out("s10") _,
                out("s11") _,
                options(nostack),
            );
        }
    }
    // The inputs after the last whole chunk, in order.
    for (i, &xi) in x.iter().enumerate().skip(4 * chunks) {
        for (r, ar) in a.iter_mut().enumerate() {
            *ar += w[r * n + i] * xi;
        }
    }
    a
}
