//! Clocks and USART1 of the STM32F405, through the `stm32f4` PAC.
//!
//! Clock: the 16 MHz HSI through the PLL to SYSCLK 168 MHz (APB2 84 MHz),
//! which needs no crystal, so that the same image runs on any F405 board.
//! If the PLL does not lock within a bounded wait (QEMU does not model
//! the RCC: its registers read 0) the chip stays on the HSI at 16 MHz.
//!
//! USART1: PA9 TX, PA10 RX (alternate function 7), or with the feature
//! `pyboard` PB6 TX, PB7 RX (AF7; the pyboard's X9/X10); 115200 baud, 8N1,
//! polled (no interrupts, no DMA). QEMU's netduinoplus2 connects its first
//! `-serial` to USART1.

use stm32f4::stm32f405::{FLASH, GPIOA, GPIOB, RCC, USART1};

/// Baud rate of the link.
pub const BAUD: u32 = 115_200;
/// HSI frequency.
const HSI_HZ: u32 = 16_000_000;
/// Polls of a ready bit before giving up.
const WAIT: u32 = 100_000;

/// The clock the chip runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Clocks {
    /// SYSCLK, Hz.
    pub sysclk: u32,
    /// APB2 (USART1's bus), Hz.
    pub pclk2: u32,
}

fn wait(mut ready: impl FnMut() -> bool) -> bool {
    for _ in 0..WAIT {
        if ready() {
            return true;
        }
    }
    false
}

/// Switches SYSCLK to the PLL at 168 MHz from the HSI, or stays on the
/// HSI if the PLL does not lock.
pub fn init_clocks(rcc: &RCC, flash: &FLASH) -> Clocks {
    let hsi = Clocks {
        sysclk: HSI_HZ,
        pclk2: HSI_HZ,
    };
    // VCO in = 16 MHz / 16 = 1 MHz; VCO = 336 MHz; SYSCLK = VCO / 2 =
    // 168 MHz; USB/SDIO = VCO / 7 = 48 MHz.
    // SAFETY: values in the ranges of RM0090 §7.3.2.
    rcc.pllcfgr.write(|w| unsafe {
        w.pllsrc()
            .hsi()
            .pllm()
            .bits(16)
            .plln()
            .bits(336)
            .pllp()
            .div2()
            .pllq()
            .bits(7)
    });
    rcc.cr.modify(|_, w| w.pllon().on());
    if !wait(|| rcc.cr.read().pllrdy().is_ready()) {
        rcc.cr.modify(|_, w| w.pllon().off());
        return hsi;
    }
    // 5 wait states at 168 MHz and 2.7–3.6 V (RM0090 Table 10).
    flash.acr.modify(|_, w| {
        w.latency()
            .ws5()
            .prften()
            .enabled()
            .icen()
            .enabled()
            .dcen()
            .enabled()
    });
    // AHB 168 MHz, APB1 42 MHz (max 42), APB2 84 MHz (max 84).
    rcc.cfgr
        .modify(|_, w| w.hpre().div1().ppre1().div4().ppre2().div2());
    rcc.cfgr.modify(|_, w| w.sw().pll());
    if !wait(|| rcc.cfgr.read().sws().is_pll()) {
        rcc.cfgr
            .modify(|_, w| w.sw().hsi().ppre1().div1().ppre2().div1());
        return hsi;
    }
    Clocks {
        sysclk: 168_000_000,
        pclk2: 84_000_000,
    }
}

/// USART1 on PA9/PA10, polled.
pub struct Serial {
    usart: USART1,
}

impl Serial {
    /// Enables the clocks of the GPIO port and USART1, routes PA9/PA10
    /// (feature `pyboard`: PB6/PB7) to the USART and sets 115200 8N1.
    pub fn usart1(usart: USART1, rcc: &RCC, gpioa: &GPIOA, gpiob: &GPIOB, clocks: Clocks) -> Self {
        rcc.apb2enr.modify(|_, w| w.usart1en().enabled());
        if cfg!(feature = "pyboard") {
            rcc.ahb1enr.modify(|_, w| w.gpioben().enabled());
            gpiob.afrl.modify(|_, w| w.afrl6().af7().afrl7().af7());
            gpiob.pupdr.modify(|_, w| w.pupdr7().pull_up());
            gpiob
                .moder
                .modify(|_, w| w.moder6().alternate().moder7().alternate());
        } else {
            rcc.ahb1enr.modify(|_, w| w.gpioaen().enabled());
            gpioa.afrh.modify(|_, w| w.afrh9().af7().afrh10().af7());
            gpioa.pupdr.modify(|_, w| w.pupdr10().pull_up());
            gpioa
                .moder
                .modify(|_, w| w.moder9().alternate().moder10().alternate());
        }
        // Oversampling by 16: BRR = f_pclk / baud (mantissa · 16 + fraction).
        let brr = (clocks.pclk2 + BAUD / 2) / BAUD;
        // SAFETY: any 16-bit value is a valid BRR.
        usart.brr.write(|w| unsafe { w.bits(brr & 0xFFFF) });
        usart
            .cr1
            .write(|w| w.ue().enabled().te().enabled().re().enabled());
        Self { usart }
    }

    /// Waits for and returns the next received byte (an overrun loses the
    /// bytes in between; the frame's CRC then catches it).
    pub fn read(&mut self) -> u8 {
        loop {
            let sr = self.usart.sr.read();
            if sr.rxne().bit_is_set() || sr.ore().bit_is_set() {
                // Reading DR after SR clears RXNE and ORE.
                return self.usart.dr.read().dr().bits() as u8;
            }
        }
    }

    /// Sends `bytes`, waiting for the transmit register each time.
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            while self.usart.sr.read().txe().bit_is_clear() {}
            self.usart.dr.write(|w| w.dr().bits(u16::from(b)));
        }
    }
}
