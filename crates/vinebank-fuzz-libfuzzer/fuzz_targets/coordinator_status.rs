//! libFuzzer entry point: `vinebank_fuzz::Target::CoordinatorStatus`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vinebank_fuzz::Target::CoordinatorStatus.check(data));
