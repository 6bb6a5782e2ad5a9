//! One policy, one encoding: overlong varints and non-canonical padding are
//! refused (`Malformed`), even with a correct CRC and aligned parameters.

mod common;

use common::EXAMPLE_BYTES;
use policy_runtime::*;

/// The example with `bytes[at..at + len]` replaced by `with`, and the pad
/// field (offset 81 + shift) replaced by `pad` zero bytes; the CRC is
/// recomputed.
fn patched(at: usize, len: usize, with: &[u8], pad: usize) -> AlignedBytes {
    let mut b = EXAMPLE_BYTES.to_vec();
    b.splice(at..at + len, with.iter().copied());
    let shift = with.len() as isize - len as isize;
    let pad_at = (81 + shift) as usize;
    // The original pad field is `01 00`.
    let mut field = vec![pad as u8];
    field.extend(std::iter::repeat(0).take(pad));
    b.splice(pad_at..pad_at + 2, field);
    let n = b.len() - 4;
    let crc = crc32(&b[..n]);
    b[n..].copy_from_slice(&crc.to_le_bytes());
    AlignedBytes::new(&b)
}

fn decode(b: &AlignedBytes) -> Result<(), DecodeError> {
    PolicyView::from_bytes(b.as_bytes()).map(|_| ())
}

#[test]
fn the_canonical_example_decodes() {
    // The helper itself, with no change, gives back the example.
    let same = patched(37, 1, &[0x07], 1);
    assert_eq!(same.as_bytes(), &EXAMPLE_BYTES[..]);
    assert_eq!(decode(&same), Ok(()));
}

#[test]
fn an_overlong_varint_is_malformed() {
    // seed 7 as `87 80 80 00` (4 bytes for 1): the header grows by 3, so a
    // 2-byte pad keeps the parameters at a multiple of 4 (offset 88) and
    // everything else of the file is consistent.
    let b = patched(37, 1, &[0x87, 0x80, 0x80, 0x00], 2);
    assert_eq!(b.as_bytes()[88..92], 1.0f32.to_le_bytes());
    assert_eq!(decode(&b), Err(DecodeError::Malformed));
    // training steps 1000 = `e8 07` as `e8 87 00`, inputs 2 as `82 00`,
    // the name length 7 as `87 00`, the version 1 as `81 00`.
    for (at, len, with) in [
        (38, 2, &[0xe8, 0x87, 0x00][..]),
        (5, 1, &[0x82, 0x00][..]),
        (73, 1, &[0x87, 0x00][..]),
        (4, 1, &[0x81, 0x00][..]),
    ] {
        for pad in 0..4 {
            assert_eq!(
                decode(&patched(at, len, with, pad)),
                Err(DecodeError::Malformed),
                "at {at}, pad {pad}"
            );
        }
    }
}

#[test]
fn an_overlong_parameter_length_is_malformed() {
    // params length 76 = `4c` as `cc 00`, with no padding so that the
    // parameters still start at offset 84.
    let mut b = EXAMPLE_BYTES.to_vec();
    b.splice(81..84, [0x00, 0xcc, 0x00]);
    assert_eq!(b.len(), EXAMPLE_BYTES.len());
    let n = b.len() - 4;
    let crc = crc32(&b[..n]);
    b[n..].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(decode(&AlignedBytes::new(&b)), Err(DecodeError::Malformed));
}

#[test]
fn padding_other_than_the_rules_is_malformed() {
    for pad in [0, 2, 3] {
        assert_eq!(
            decode(&patched(37, 1, &[0x07], pad)),
            Err(DecodeError::Malformed),
            "pad {pad}"
        );
    }
}
