//! libFuzzer entry point: `vinebank_fuzz::Target::ArmStatus`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vinebank_fuzz::Target::ArmStatus.check(data));
