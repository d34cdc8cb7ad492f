//! Integration tests: beyond.
