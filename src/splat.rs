//! Splat analytics (placeholder; being written).
