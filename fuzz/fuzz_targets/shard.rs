//! A shard spec (`--shard i/N`): an error or 0 ≤ i < N.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok((i, n)) = dexplore::explore::sweep::parse_shard(text) {
        assert!(i < n);
    }
});
