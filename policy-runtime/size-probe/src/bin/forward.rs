//! Probe variant: validates the embedded policy and runs `Policy::forward`
//! on raw inputs (no features, so no sinf/cosf).
#![no_std]
#![no_main]

use core::ptr::{addr_of, addr_of_mut};

use policy_runtime::{include_policy, Policy2};

static POLICY: &[u8] = include_policy!(concat!(env!("OUT_DIR"), "/policy.glpf"));
static mut STATE: [f32; 6] = [0.0; 6];
static mut TORQUE: f32 = 0.0;

#[no_mangle]
pub extern "C" fn _start() -> ! {
    let Ok(p) = Policy2::<7, 64, 64, 1>::from_bytes(POLICY) else {
        loop {}
    };
    loop {
        // SAFETY: single-threaded bare-metal image; volatile accesses to
        // statics only keep the computation observable.
        unsafe {
            let s = addr_of!(STATE).read_volatile();
            let x = [s[0], s[1], s[2], s[3], s[4], s[5], s[0]];
            addr_of_mut!(TORQUE).write_volatile(p.forward(&x)[0]);
        }
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
