//! reconstruct (to be written).
