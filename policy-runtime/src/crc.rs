//! CRC-32/ISO-HDLC — the zlib / PNG / Ethernet CRC-32: reflected polynomial
//! `0xEDB88320` (normal form `0x04C11DB7`), initial value `0xFFFFFFFF`, final
//! XOR `0xFFFFFFFF`; `crc32(b"123456789") == 0xCBF43926`.
//!
//! Computed four bits at a time with a 16-entry (64-byte) table: small in
//! flash, and fast enough to check a 19 KB policy once at boot.

/// CRC of each 4-bit value, reflected.
const TABLE: [u32; 16] = {
    let mut t = [0u32; 16];
    let mut i = 0;
    while i < 16 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 4 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// CRC-32 (IEEE, as zlib's `crc32`) of `data`.
pub fn crc32(data: &[u8]) -> u32 {
    let mut c = !0u32;
    for &byte in data {
        let b = u32::from(byte);
        c = TABLE[((c ^ b) & 0xF) as usize] ^ (c >> 4);
        c = TABLE[((c ^ (b >> 4)) & 0xF) as usize] ^ (c >> 4);
    }
    !c
}

#[cfg(test)]
mod tests {
    use super::crc32;

    #[test]
    fn check_values() {
        // The standard check value of CRC-32/ISO-HDLC, and two zlib values.
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32(b"a"), 0xE8B7_BE43);
    }
}
