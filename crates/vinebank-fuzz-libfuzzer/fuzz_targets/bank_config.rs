//! libFuzzer entry point: `vinebank_fuzz::Target::BankConfig`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vinebank_fuzz::Target::BankConfig.check(data));
