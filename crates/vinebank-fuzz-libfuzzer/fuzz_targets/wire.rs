//! libFuzzer entry point: `vinebank_fuzz::Target::Wire`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vinebank_fuzz::Target::Wire.check(data));
