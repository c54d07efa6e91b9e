//! Stage implementations: each turns its inputs' store entries plus its parameters into output tables.
pub mod dem;
pub mod import;
pub mod report;
pub mod s2_study;
pub mod test_values;
