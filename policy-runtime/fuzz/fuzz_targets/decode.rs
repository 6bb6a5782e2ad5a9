//! Any bytes: the decoder returns an error or a policy, never panics, and a
//! policy it accepts re-encodes to the same bytes and runs.
#![no_main]

use libfuzzer_sys::fuzz_target;
use policy_runtime::{encode, AlignedBytes, PolicySpec, PolicyView};

fuzz_target!(|data: &[u8]| {
    let buf = AlignedBytes::new(data);
    if let Ok(view) = PolicyView::from_bytes(buf.as_bytes()) {
        // What was decoded re-encodes, and decodes to the same contents.
        let spec = PolicySpec::from_view(&view);
        let bytes = encode(&spec).expect("a decoded policy re-encodes");
        let again = AlignedBytes::new(&bytes);
        let back = PolicyView::from_bytes(again.as_bytes()).expect("a re-encoded policy decodes");
        // Compared as bytes: metadata may hold NaN, which `==` would reject.
        assert_eq!(encode(&PolicySpec::from_view(&back)).unwrap(), bytes);
        let mut scratch = vec![0.0; view.arch().scratch_len()];
        let mut out = vec![0.0; view.arch().outputs()];
        let input = vec![0.5; view.arch().inputs()];
        view.forward(&input, &mut scratch, &mut out)
            .expect("shapes come from the architecture");
    }
});
