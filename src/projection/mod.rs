//! Stage 3a: colour projection (being written).
