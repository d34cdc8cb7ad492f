//! Integration tests: method.
