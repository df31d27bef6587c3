//! Grammar text -> rules -> every parser (primcore::fuzzing::grammar_text).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| primcore::fuzzing::grammar_text(data));
