//! The same image as `policy.rs` without the policy: reads the state and
//! writes a torque through volatile memory. The difference of the two sizes
//! is what the policy costs.
#![no_std]
#![no_main]

use core::ptr::{addr_of, addr_of_mut};

static mut STATE: [f32; 6] = [0.0; 6];
static mut TORQUE: f32 = 0.0;

#[no_mangle]
pub extern "C" fn _start() -> ! {
    loop {
        // SAFETY: single-threaded bare-metal image; volatile accesses to
        // statics only keep the computation observable.
        unsafe {
            let s = addr_of!(STATE).read_volatile();
            addr_of_mut!(TORQUE).write_volatile(s[0] + s[5]);
        }
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
