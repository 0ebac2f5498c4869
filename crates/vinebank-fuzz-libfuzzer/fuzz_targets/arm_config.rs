//! libFuzzer entry point: `vinebank_fuzz::Target::ArmConfig`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vinebank_fuzz::Target::ArmConfig.check(data));
