//! text importer (to be written).
