//! Integration tests: io_text.
