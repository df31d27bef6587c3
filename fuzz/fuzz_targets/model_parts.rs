//! Hostile model and chain parts -> the loader (primcore::fuzzing::model_parts).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| primcore::fuzzing::model_parts(data));
