//! wgpu drawing for the app (to be written).
