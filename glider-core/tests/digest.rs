//! Golden digest: the exact bits of a fixed f32 and f64 flight. This must
//! hold on every target; the firmware test (host-tests) checks the same
//! function on an emulated Cortex-M4F and Cortex-M7. If a change to the
//! model or integrator is intended, update the constants and say why in the
//! commit: every trained policy's flights change with them.

use glider_core::digest::reference_flight;

#[test]
fn reference_flight_digest_f32() {
    let (d, n) = reference_flight::<f32>();
    println!("f32 digest {d:#018x} over {n} intervals");
    assert_eq!((d, n), (F32_DIGEST, F32_INTERVALS));
}

#[test]
fn reference_flight_digest_f64() {
    let (d, n) = reference_flight::<f64>();
    println!("f64 digest {d:#018x} over {n} intervals");
    assert_eq!((d, n), (F64_DIGEST, F64_INTERVALS));
}

const F32_DIGEST: u64 = 0x0368_bb9d_8a04_e58f;
const F32_INTERVALS: u32 = 113;
const F64_DIGEST: u64 = 0xb0a9_a5b6_b203_e03a;
const F64_INTERVALS: u32 = 113;
