//! Shared vocabulary with no heavy dependencies: table schemas, content hashes, atomic file commits and
//! deterministic parallel reductions, a spinning thread team. May import nothing else from the crate.
pub mod atomic;
pub mod code;
pub mod hash;
pub mod par;
pub mod schema;
pub mod team;
pub mod validate;

pub use hash::{ContentHash, KeyHasher};
pub use schema::{ColumnDef, DType, TableSchema};
pub use validate::{ConfigIssue, Validator};
