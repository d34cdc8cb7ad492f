//! character (to be written).
