//! posedb (to be written).
