//! Probe variant: validates the embedded policy but never runs it (the
//! decoder's cost).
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
            let _ = addr_of!(STATE).read_volatile();
            addr_of_mut!(TORQUE).write_volatile(p.name().len() as f32);
        }
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
