//! One policy, one encoding: the check that a decoded file is byte for byte
//! the file the encoder writes for its contents (shortest varints, the
//! padding the alignment rule asks for). See "Canonical encoding" in
//! `docs/policy-format.md`.

use postcard::ser_flavors::Flavor;

/// A postcard flavour that stores nothing: it compares every serialised
/// byte with the next byte of `expected` and fails at the first difference
/// (or when `expected` ends). `finalize` gives the number of bytes matched.
pub(crate) struct Compare<'a> {
    expected: &'a [u8],
    at: usize,
}

impl<'a> Compare<'a> {
    pub(crate) fn new(expected: &'a [u8]) -> Self {
        Self { expected, at: 0 }
    }
}

impl Flavor for Compare<'_> {
    type Output = usize;

    fn try_push(&mut self, data: u8) -> postcard::Result<()> {
        match self.expected.get(self.at) {
            Some(&b) if b == data => {
                self.at += 1;
                Ok(())
            }
            _ => Err(postcard::Error::SerializeBufferFull),
        }
    }

    fn finalize(self) -> postcard::Result<usize> {
        Ok(self.at)
    }
}

/// Length in bytes of postcard's (shortest) varint encoding of `n`.
pub(crate) fn varint_len(mut n: usize) -> usize {
    let mut len = 1;
    while n >= 0x80 {
        n >>= 7;
        len += 1;
    }
    len
}

/// The padding the encoder writes after a header of `header` bytes for a
/// parameter block of `params_bytes` bytes: 0–3 bytes, so that the block
/// starts at a file offset that is a multiple of 4.
pub(crate) fn pad_len(header: usize, params_bytes: usize) -> usize {
    let unpadded = header + 1 + varint_len(params_bytes);
    (4 - unpadded % 4) % 4
}
