//! Line plots rendered to PNG for `splat study` (placeholder; being written).
