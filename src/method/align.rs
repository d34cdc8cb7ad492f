//! align (to be written).
