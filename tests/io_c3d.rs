//! Integration tests: io_c3d.
