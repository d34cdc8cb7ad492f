//! The built-in demo: a procedural hand corpus and a skinned mannequin (to be written).
