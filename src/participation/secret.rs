//! Tokens, codes and their hashes.

use rand::Rng;
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// sha256 of `s`, hex.
pub fn sha256_hex(s: &str) -> String {
    hex(&Sha256::digest(s.as_bytes()))
}

fn random_string(n: usize, alphabet: &[u8]) -> String {
    let mut rng = rand::rng();
    (0..n)
        .map(|_| alphabet[rng.random_range(0..alphabet.len())] as char)
        .collect()
}

/// A random secret of `n` letters and digits.
pub fn new_secret(n: usize) -> String {
    random_string(
        n,
        b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789",
    )
}

pub(super) fn new_token() -> String {
    new_secret(40)
}

pub(super) fn new_code() -> String {
    format!(
        "p{}",
        random_string(12, b"abcdefghijkmnpqrstuvwxyz23456789")
    )
}

pub(super) fn completion_code() -> String {
    random_string(8, b"ABCDEFGHJKLMNPQRSTUVWXYZ23456789")
}

/// True when `token` hashes to `hash` (sha256, hex), compared in constant time.
pub fn token_matches(token: &str, hash: &str) -> bool {
    bool::from(sha256_hex(token.trim()).as_bytes().ct_eq(hash.as_bytes()))
}
