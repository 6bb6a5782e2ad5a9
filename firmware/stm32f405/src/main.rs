//! The glider's flight controller on an STM32F405 (Cortex-M4F): no plant,
//! no semihosting. State frames come in over USART1, torque frames go out
//! (the link protocol of `docs/hil-protocol.md`, codec `glider-link`).
//!
//! The policy embedded at build time (`GLIDER_POLICY`, see build.rs) flies
//! until an upload replaces it: the upload goes into the spare of two
//! policy buffers in RAM and is validated there by `policy-runtime`'s
//! decoder (the same checks as at boot); only then does it become the
//! policy flown, between two control steps. A corrupt or truncated upload
//! is refused and the old policy keeps flying.
//!
//! Refused-state rule (as `firmware/qemu-cortex-m4` and docs/embedded.md):
//! a state the controller refuses is answered with the last torque held;
//! the [`MAX_HELD`]-th refusal in a row latches the fail-safe (torque 0)
//! until a `RESET`.
//!
//! The same image runs on a board and under `qemu-system-arm -M
//! netduinoplus2` (USART1 = QEMU's first `-serial`).
#![no_std]
#![no_main]

mod board;
use glider_firmware_support::stack;

use core::ptr::addr_of_mut;
use cortex_m::peripheral::{DWT, SCB};
use cortex_m_rt::{entry, exception, ExceptionFrame};
use glider_core::State;
use glider_link::policy_crc;
use glider_link::{
    decode, mode, policy_rejection_detail, status_flags, Deframer, ErrorCode, Frame, Message,
    Sequencer, Status, MAX_FRAME, MAX_PAYLOAD,
};

#[allow(dead_code)]
mod policy_arch {
    include!(concat!(env!("OUT_DIR"), "/policy_arch.rs"));
}
use policy_arch::FlightController;

/// The policy embedded at build time, 4-byte aligned in flash.
static POLICY: &[u8] = policy_runtime::include_policy!(concat!(env!("OUT_DIR"), "/policy.bin"));

/// Largest policy file an upload may carry (the committed 7→64→64→64→1
/// policies are about 35.7 KB).
pub const CAPACITY: usize = 40 * 1024;

/// Consecutive refused states (answered with the held torque) before the
/// fail-safe latches.
pub const MAX_HELD: u32 = 4;

/// One policy buffer, aligned as the decoder needs.
#[repr(C, align(4))]
struct Slot([u8; CAPACITY]);

/// The two policy buffers: one holds the uploaded policy flown (once there
/// is one), the other receives the next upload.
static mut SLOT_A: Slot = Slot([0; CAPACITY]);
static mut SLOT_B: Slot = Slot([0; CAPACITY]);

/// The flight's state between control steps.
struct Flight {
    last_tau: f32,
    held: u32,
    fail_safe: bool,
    steps: u32,
    last_cycles: u32,
}

impl Flight {
    const fn new() -> Self {
        Self {
            last_tau: 0.0,
            held: 0,
            fail_safe: false,
            steps: 0,
            last_cycles: 0,
        }
    }

    /// The torque for `s` and how it was obtained.
    fn step(&mut self, ctl: &FlightController<'_>, s: [f32; 6]) -> (f32, u8) {
        self.steps = self.steps.wrapping_add(1);
        if self.fail_safe {
            return (0.0, mode::FAIL_SAFE);
        }
        let [x, y, theta, u, v, w] = s;
        let state = State {
            x,
            y,
            theta,
            u,
            v,
            w,
        };
        marker_start();
        let r = ctl.torque(&state);
        marker_end();
        match r {
            Ok(tau) => {
                self.held = 0;
                self.last_tau = tau;
                (tau, mode::COMPUTED)
            }
            Err(_) => {
                self.held += 1;
                if self.held >= MAX_HELD {
                    self.fail_safe = true;
                    (0.0, mode::FAIL_SAFE)
                } else {
                    (self.last_tau, mode::HELD)
                }
            }
        }
    }
}

/// An upload in progress.
#[derive(Clone, Copy)]
struct Upload {
    len: usize,
    next: usize,
}

/// The policy flown, as the status reports it.
#[derive(Clone, Copy)]
struct Flown {
    crc: u32,
    len: u32,
    uploaded: bool,
}

/// The serial link: the port, the frame assembler and the sequence rule.
struct Link {
    serial: board::Serial,
    deframer: Deframer<MAX_FRAME>,
    seq: Sequencer,
}

impl Link {
    fn send(&mut self, seq: u16, msg: Message<'_>) {
        let mut out = [0u8; MAX_FRAME];
        // Every controller message fits MAX_FRAME.
        if let Ok(n) = (Frame { seq, msg }).encode(&mut out) {
            self.serial.write(&out[..n]);
        }
    }

    fn error(&mut self, seq: u16, code: ErrorCode, detail: u32) {
        self.send(
            seq,
            Message::Error {
                code: code as u8,
                detail,
            },
        );
    }
}

fn status(flight: &Flight, flown: Flown) -> Message<'static> {
    let mut flags = 0;
    if flown.uploaded {
        flags |= status_flags::UPLOADED;
    }
    if flight.fail_safe {
        flags |= status_flags::FAIL_SAFE;
    }
    Message::Status(Status {
        flags,
        policy_crc: flown.crc,
        policy_len: flown.len,
        steps: flight.steps,
        last_cycles: flight.last_cycles,
        peak_stack: stack::peak() as u32,
        capacity: CAPACITY as u32,
    })
}

/// Answers requests with `ctl` (`Err`: the embedded policy was rejected at
/// boot, with the decoder's detail) until an upload into `spare` is
/// validated; returns the commit's sequence number and the file's length.
fn serve(
    link: &mut Link,
    ctl: Result<&FlightController<'_>, u32>,
    flight: &mut Flight,
    spare: &mut [u8; CAPACITY],
    flown: Flown,
) -> (u16, usize) {
    let mut upload: Option<Upload> = None;
    loop {
        let byte = link.serial.read();
        let mut scratch = [0u8; MAX_PAYLOAD];
        let frame = match link.deframer.push(byte) {
            None => continue,
            Some(r) => r.and_then(|cobs| decode(cobs, &mut scratch)),
        };
        let last = link.seq.last().unwrap_or(0);
        let frame = match frame {
            Ok(f) => f,
            Err(e) => {
                link.error(last, e.code(), 0);
                continue;
            }
        };
        if !frame.msg.is_request() {
            link.error(frame.seq, ErrorCode::UnknownType, 0);
            continue;
        }
        if frame.msg == Message::Reset {
            link.seq.reset(frame.seq);
            *flight = Flight::new();
            link.send(frame.seq, status(flight, flown));
            continue;
        }
        if let Err(e) = link.seq.accept(frame.seq) {
            link.error(frame.seq, e.code(), u32::from(e.expected()));
            continue;
        }
        let seq = frame.seq;
        match frame.msg {
            Message::State(s) => match ctl {
                Ok(ctl) => {
                    let t0 = DWT::cycle_count();
                    let (tau, mode) = flight.step(ctl, s);
                    let cycles = DWT::cycle_count().wrapping_sub(t0);
                    flight.last_cycles = cycles;
                    link.send(seq, Message::Torque { tau, mode, cycles });
                }
                Err(detail) => link.error(seq, ErrorCode::PolicyRejected, detail),
            },
            Message::StatusRequest => link.send(seq, status(flight, flown)),
            Message::UploadBegin { len } => {
                let len = len as usize;
                if len == 0 || len > CAPACITY {
                    upload = None;
                    link.error(seq, ErrorCode::UploadTooLarge, CAPACITY as u32);
                } else {
                    upload = Some(Upload { len, next: 0 });
                    link.send(seq, Message::UploadAck { next: 0 });
                }
            }
            Message::UploadChunk { offset, data } => match upload.as_mut() {
                None => link.error(seq, ErrorCode::UploadNotStarted, 0),
                Some(u) => {
                    let end = u.next + data.len();
                    match spare.get_mut(u.next..end) {
                        Some(dst) if offset as usize == u.next && end <= u.len => {
                            dst.copy_from_slice(data);
                            u.next = end;
                            link.send(seq, Message::UploadAck { next: end as u32 });
                        }
                        _ => link.error(seq, ErrorCode::UploadOffset, u.next as u32),
                    }
                }
            },
            Message::UploadCommit { crc } => match upload {
                None => link.error(seq, ErrorCode::UploadNotStarted, 0),
                Some(u) if u.next < u.len => {
                    link.error(seq, ErrorCode::UploadIncomplete, u.next as u32)
                }
                Some(u) => {
                    upload = None;
                    let bytes = &spare[..u.len];
                    let got = policy_crc(bytes);
                    if got != crc {
                        link.error(seq, ErrorCode::UploadCrc, got);
                        continue;
                    }
                    match FlightController::from_bytes(bytes) {
                        Ok(_) => return (seq, u.len),
                        Err(e) => {
                            link.error(seq, ErrorCode::PolicyRejected, policy_rejection_detail(&e))
                        }
                    }
                }
            },
            _ => link.error(seq, ErrorCode::UnknownType, 0),
        }
    }
}

#[entry]
fn main() -> ! {
    stack::paint();
    let (Some(dp), Some(mut cp)) = (
        stm32f4::stm32f405::Peripherals::take(),
        cortex_m::Peripherals::take(),
    ) else {
        // Unreachable: the only call at boot.
        SCB::sys_reset()
    };
    cp.DCB.enable_trace();
    cp.DWT.enable_cycle_counter();
    let clocks = board::init_clocks(&dp.RCC, &dp.FLASH);
    let serial = board::Serial::usart1(dp.USART1, &dp.RCC, &dp.GPIOA, &dp.GPIOB, clocks);
    let mut link = Link {
        serial,
        deframer: Deframer::new(),
        seq: Sequencer::new(),
    };
    // SAFETY: the only references to the two buffers, taken once here;
    // no interrupt handler touches them.
    let (mut active, mut spare): (&'static mut Slot, &'static mut Slot) =
        unsafe { (&mut *addr_of_mut!(SLOT_A), &mut *addr_of_mut!(SLOT_B)) };
    // Bytes of the uploaded policy in `active`; 0: the embedded one flies.
    let mut active_len = 0usize;
    let mut flight = Flight::new();
    let mut accepted: Option<u16> = None;
    loop {
        let bytes: &[u8] = match active.0.get(..active_len) {
            Some(b) if active_len > 0 => b,
            _ => POLICY,
        };
        let ctl = FlightController::from_bytes(bytes);
        let flown = Flown {
            crc: policy_crc(bytes),
            len: bytes.len() as u32,
            uploaded: active_len > 0,
        };
        if let Some(seq) = accepted.take() {
            link.send(
                seq,
                Message::Accepted {
                    crc: flown.crc,
                    len: flown.len,
                },
            );
        }
        let ctl_ref = ctl.as_ref().map_err(policy_rejection_detail);
        let (seq, len) = serve(&mut link, ctl_ref, &mut flight, &mut spare.0, flown);
        // Validated in `spare`: swap between two control steps.
        core::mem::swap(&mut active, &mut spare);
        active_len = len;
        flight = Flight::new();
        accepted = Some(seq);
    }
}

/// Marks the start of a control step for the instruction count under QEMU
/// (scripts/measure-stm32f405.sh): the instructions executed between a call
/// of `marker_start` and the next call of [`marker_end`].
#[no_mangle]
#[inline(never)]
pub extern "C" fn marker_start() {
    // SAFETY: the pointer is the static's own, valid and aligned.
    unsafe { core::ptr::write_volatile(MARK.as_ptr(), 1) };
}

/// Marks the end of a control step (see [`marker_start`]).
#[no_mangle]
#[inline(never)]
pub extern "C" fn marker_end() {
    // SAFETY: as in `marker_start`.
    unsafe { core::ptr::write_volatile(MARK.as_ptr(), 2) };
}

static MARK: core::sync::atomic::AtomicU32 = core::sync::atomic::AtomicU32::new(0);

/// A fault is a firmware bug, never a reaction to data: reset the chip
/// (the host sees a timeout, then a controller that answers again).
#[exception]
unsafe fn HardFault(_ef: &ExceptionFrame) -> ! {
    SCB::sys_reset()
}

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    SCB::sys_reset()
}
