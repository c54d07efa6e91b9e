//! cargo-fuzz target `parquet_table`: see `granflow_fuzz::parquet_table`.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = granflow_fuzz::parquet_table(data);
});
