//! cargo-fuzz target `kernel_table`: see `granflow_fuzz::kernel_table`.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = granflow_fuzz::kernel_table(data);
});
