//! bvh importer (to be written).
