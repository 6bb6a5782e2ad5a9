//! Consistent Overhead Byte Stuffing (Cheshire & Baker, 1999): the frame's
//! bytes rewritten without any 0x00, so that a single 0x00 ends a frame.

/// Largest COBS encoding of `n` bytes: one code byte per 254 data bytes,
/// plus one.
pub const fn max_encoded_len(n: usize) -> usize {
    n + n / 254 + 1
}

/// Encodes `data` into `out` (no delimiter); returns the bytes written, or
/// `None` if `out` is too short.
pub fn encode(data: &[u8], out: &mut [u8]) -> Option<usize> {
    let mut code_at = 0usize;
    let mut w = 1usize;
    let mut code = 1u8;
    *out.get_mut(code_at)? = 0;
    for &b in data {
        if b == 0 {
            *out.get_mut(code_at)? = code;
            code_at = w;
            *out.get_mut(code_at)? = 0;
            w += 1;
            code = 1;
        } else {
            *out.get_mut(w)? = b;
            w += 1;
            code += 1;
            if code == 0xFF {
                *out.get_mut(code_at)? = code;
                code_at = w;
                *out.get_mut(code_at)? = 0;
                w += 1;
                code = 1;
            }
        }
    }
    *out.get_mut(code_at)? = code;
    Some(w)
}

/// Decodes the COBS bytes `data` (no delimiter) into `out`; returns the
/// bytes written, or `None` for an invalid encoding (a 0x00, a code that
/// runs past the end) or an `out` too short.
pub fn decode(data: &[u8], out: &mut [u8]) -> Option<usize> {
    let mut r = 0usize;
    let mut w = 0usize;
    while r < data.len() {
        let code = data[r];
        if code == 0 {
            return None;
        }
        r += 1;
        let n = code as usize - 1;
        let block = data.get(r..r + n)?;
        if block.contains(&0) {
            return None;
        }
        out.get_mut(w..w + n)?.copy_from_slice(block);
        w += n;
        r += n;
        if code != 0xFF && r < data.len() {
            *out.get_mut(w)? = 0;
            w += 1;
        }
    }
    Some(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(data: &[u8]) {
        let mut enc = [0u8; 1200];
        let n = encode(data, &mut enc).unwrap();
        assert!(n <= max_encoded_len(data.len()));
        assert!(!enc[..n].contains(&0), "{data:?}");
        let mut dec = [0u8; 1200];
        let m = decode(&enc[..n], &mut dec).unwrap();
        assert_eq!(&dec[..m], data);
    }

    #[test]
    fn known_vectors() {
        // From the COBS paper / Wikipedia.
        let mut out = [0u8; 16];
        let n = encode(&[0x00], &mut out).unwrap();
        assert_eq!(&out[..n], &[0x01, 0x01]);
        let n = encode(&[0x11, 0x22, 0x00, 0x33], &mut out).unwrap();
        assert_eq!(&out[..n], &[0x03, 0x11, 0x22, 0x02, 0x33]);
        let n = encode(&[0x00, 0x00], &mut out).unwrap();
        assert_eq!(&out[..n], &[0x01, 0x01, 0x01]);
    }

    #[test]
    fn round_trips() {
        round_trip(&[]);
        round_trip(&[0]);
        round_trip(&[1, 2, 0, 0, 3]);
        let long: [u8; 600] = core::array::from_fn(|i| (i % 7) as u8);
        round_trip(&long);
        let nonzero: [u8; 600] = core::array::from_fn(|i| (i % 255 + 1) as u8);
        round_trip(&nonzero);
        round_trip(&nonzero[..254]);
        round_trip(&nonzero[..255]);
    }

    #[test]
    fn invalid_encodings_are_refused() {
        let mut out = [0u8; 16];
        assert_eq!(decode(&[0x05, 1, 2], &mut out), None); // runs past the end
        assert_eq!(decode(&[0x03, 1, 0], &mut out), None); // a zero inside
        assert_eq!(decode(&[0x00], &mut out), None);
        let mut tiny = [0u8; 1];
        assert_eq!(decode(&[0x03, 1, 2], &mut tiny), None); // out too short
        assert_eq!(encode(&[1, 2, 3], &mut tiny), None);
    }
}
