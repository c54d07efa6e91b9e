//! cargo-fuzz target `pipeline_spec`: see `granflow_fuzz::pipeline_spec`.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = granflow_fuzz::pipeline_spec(data);
});
