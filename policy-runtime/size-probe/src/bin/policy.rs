//! A minimal Cortex-M4F image that validates an embedded 7→64→64→1 policy
//! and flies it: state in, torque out, through volatile memory.
#![no_std]
#![no_main]

use core::ptr::{addr_of, addr_of_mut};

use glider_core::State;
use policy_runtime::{include_policy, Controller};

static POLICY: &[u8] = include_policy!(concat!(env!("OUT_DIR"), "/policy.glpf"));
static mut STATE: [f32; 6] = [0.0; 6];
static mut TORQUE: f32 = 0.0;

#[no_mangle]
pub extern "C" fn _start() -> ! {
    let Ok(ctl) = Controller::<64, 64, 0, 1>::from_bytes(POLICY) else {
        loop {}
    };
    loop {
        // SAFETY: single-threaded bare-metal image; volatile accesses to
        // statics only keep the computation observable.
        unsafe {
            let s = addr_of!(STATE).read_volatile();
            let state = State {
                x: s[0],
                y: s[1],
                theta: s[2],
                u: s[3],
                v: s[4],
                w: s[5],
            };
            addr_of_mut!(TORQUE).write_volatile(ctl.torque(&state).unwrap_or(0.0));
        }
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
