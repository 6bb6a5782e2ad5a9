//! Semihosting output (one syscall a line) and exit with a status code.

use core::fmt::{self, Write};
use core::sync::atomic::{AtomicUsize, Ordering};

/// Exit code of the panic handler.
pub const EXIT_PANIC: u32 = 101;
/// Exit code of the HardFault handler.
pub const EXIT_HARDFAULT: u32 = 102;

/// `SYS_EXIT_EXTENDED`: an A32/T32 exit that carries a status code.
const SYS_EXIT_EXTENDED: usize = 0x20;
/// `ADP_Stopped_ApplicationExit`.
const ADP_STOPPED_APPLICATION_EXIT: usize = 0x20026;

/// `SYS_OPEN`, `SYS_WRITE` and the mode `"w"`.
const SYS_OPEN: usize = 0x01;
const SYS_WRITE: usize = 0x05;
const MODE_W: usize = 4;
/// No handle opened yet.
const NO_FD: usize = usize::MAX;

/// The host's stdout (`":tt"` opened for writing), opened on first use.
static STDOUT: AtomicUsize = AtomicUsize::new(NO_FD);

fn stdout() -> Option<usize> {
    let fd = STDOUT.load(Ordering::Relaxed);
    if fd != NO_FD {
        return Some(fd);
    }
    let name = b":tt\0";
    let block = [name.as_ptr() as usize, MODE_W, name.len() - 1];
    // SAFETY: SYS_OPEN reads the three-word block and the NUL-terminated name.
    let fd = unsafe { cortex_m_semihosting::syscall(SYS_OPEN, &block) };
    if fd as isize == -1 {
        return None;
    }
    STDOUT.store(fd, Ordering::Relaxed);
    Some(fd)
}

/// A line, formatted on the stack and written to the host's stdout with one
/// semihosting `SYS_WRITE` (QEMU sends `SYS_WRITE0` to stderr instead).
struct Line {
    buf: [u8; 256],
    len: usize,
}

impl Write for Line {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        // Leave room for the newline; cut an over-long line instead of failing.
        let room = self.buf.len() - 1 - self.len;
        let n = s.len().min(room);
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}

/// Prints one line to the host's console.
pub fn line(args: fmt::Arguments) {
    let mut l = Line {
        buf: [0; 256],
        len: 0,
    };
    // `Line::write_str` never fails.
    let _ = l.write_fmt(args);
    l.buf[l.len] = b'\n';
    l.len += 1;
    // Without a host console there is nowhere to report a failure.
    let Some(fd) = stdout() else { return };
    let mut rest = &l.buf[..l.len];
    while !rest.is_empty() {
        let block = [fd, rest.as_ptr() as usize, rest.len()];
        // SAFETY: SYS_WRITE reads the three-word block and `rest`; it returns
        // the number of bytes NOT written.
        let left = unsafe { cortex_m_semihosting::syscall(SYS_WRITE, &block) };
        if left >= rest.len() {
            return;
        }
        rest = &rest[rest.len() - left..];
    }
}

/// Ends the emulation with `code` as QEMU's exit status.
pub fn exit(code: u32) -> ! {
    let block = [ADP_STOPPED_APPLICATION_EXIT, code as usize];
    // SAFETY: SYS_EXIT_EXTENDED reads the two-word parameter block.
    unsafe {
        cortex_m_semihosting::syscall(SYS_EXIT_EXTENDED, &block);
    }
    // Only reached without a semihosting host.
    loop {
        cortex_m::asm::bkpt();
    }
}

/// Prints `args` and exits with `code`.
pub fn fail(code: u32, args: fmt::Arguments) -> ! {
    line(args);
    exit(code)
}
