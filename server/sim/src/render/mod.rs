//! Pictures of scenes, episodes and sensors (PNG).
