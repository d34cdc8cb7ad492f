//! The character: glTF loading and hand-bone naming, finger fitting (IK), glTF export.

pub mod character;
pub mod export;
pub mod fit;
