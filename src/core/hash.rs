//! Content hashes for cache keys (blake3 over a canonical byte stream; never `DefaultHasher`, which is not
//! stable across Rust releases).
use serde::Serialize;
use std::fmt;

/// A 256-bit content hash shown as 64 hex digits (the store uses the first 32 as directory names).
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ContentHash(pub [u8; 32]);

impl ContentHash {
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }
    /// The short form used for store directory names and messages.
    pub fn short(&self) -> String {
        self.to_hex()[..32].to_string()
    }
}

impl fmt::Debug for ContentHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ContentHash({})", self.short())
    }
}
impl fmt::Display for ContentHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.short())
    }
}

/// Builds a cache key field by field. Each field is written as `name=canonical-json;` so that reordering or
/// renaming fields changes the key; values serialise through serde_json, whose map output for structs follows
/// field declaration order (deterministic).
pub struct KeyHasher {
    inner: blake3::Hasher,
}

impl Default for KeyHasher {
    fn default() -> Self {
        Self::new()
    }
}

impl KeyHasher {
    pub fn new() -> Self {
        Self {
            inner: blake3::Hasher::new(),
        }
    }
    /// Adds one named field. Floats are written by serde_json's shortest round-trip form, so equal values give
    /// equal keys and any change of value changes the key.
    pub fn field<T: Serialize + ?Sized>(&mut self, name: &str, value: &T) -> &mut Self {
        let json = serde_json::to_string(value).expect("cache key fields serialise");
        self.inner.update(name.as_bytes());
        self.inner.update(b"=");
        self.inner.update(json.as_bytes());
        self.inner.update(b";");
        self
    }
    pub fn bytes(&mut self, name: &str, bytes: &[u8]) -> &mut Self {
        self.inner.update(name.as_bytes());
        self.inner.update(b"=");
        self.inner.update(&(bytes.len() as u64).to_le_bytes());
        self.inner.update(bytes);
        self.inner.update(b";");
        self
    }
    pub fn finish(&self) -> ContentHash {
        ContentHash(*self.inner.finalize().as_bytes())
    }
}

/// Implemented by every stage's parameter struct. Implementations destructure `self` exhaustively (no `..`), so a
/// field added later cannot be left out of the key without a compile error.
pub trait CacheKey {
    fn hash_into(&self, h: &mut KeyHasher);
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn field_order_and_values_matter() {
        let a = KeyHasher::new().field("x", &1.0).field("y", &2.0).finish();
        let b = KeyHasher::new().field("y", &2.0).field("x", &1.0).finish();
        let c = KeyHasher::new().field("x", &1.0).field("y", &2.000000001).finish();
        let a2 = KeyHasher::new().field("x", &1.0).field("y", &2.0).finish();
        assert_ne!(a, b);
        assert_ne!(a, c);
        assert_eq!(a, a2);
        assert_eq!(a.to_hex().len(), 64);
    }
}
