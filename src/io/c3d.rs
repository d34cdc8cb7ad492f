//! c3d importer (to be written).
