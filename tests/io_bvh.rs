//! Integration tests: io_bvh.
