//! The status word every pass may write (atomic bits and counters), turned into typed errors or counted warnings
//! on each readback.

use super::layout::{status_flag, status_slot};

/// A decoded status word.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Status {
    pub flags: u32,
    /// Particles on the plain-kernel fallback path (summed over correction passes since the last reset).
    pub fallback: u32,
    /// Particles whose neighbour list overflowed.
    pub overflow: u32,
    /// Non-finite values produced or met.
    pub nan: u32,
    /// Largest neighbour count seen before truncation.
    pub max_neighbours: u32,
    /// Particles with non-finite positions.
    pub bad_positions: u32,
}

/// Conditions that stop a computation: its numbers would be wrong.
#[derive(Debug, Clone, thiserror::Error, PartialEq, Eq)]
pub enum StatusError {
    #[error(
        "neighbour list overflow: {count} particles had more than {capacity} neighbours (largest {max_seen}); \
         raise neighbours.max_neighbours or lower h (discretisation.h_over_dx)"
    )]
    NeighbourOverflow {
        count: u32,
        capacity: u32,
        max_seen: u32,
    },
    #[error("non-finite values (NaN/Inf) produced in {count} evaluations")]
    NonFinite { count: u32 },
    #[error("{count} particles have non-finite positions")]
    BadPositions { count: u32 },
}

impl Status {
    pub fn from_words(w: &[u32]) -> Self {
        Self {
            flags: w[status_slot::FLAGS],
            fallback: w[status_slot::FALLBACK],
            overflow: w[status_slot::OVERFLOW],
            nan: w[status_slot::NAN],
            max_neighbours: w[status_slot::MAX_NBR],
            bad_positions: w[status_slot::BAD_POS],
        }
    }

    /// The typed error for the first fatal condition, if any. Fallbacks are warnings, counted, not errors.
    pub fn check(&self, capacity: u32) -> Result<(), StatusError> {
        if self.flags & status_flag::BAD_POS != 0 {
            return Err(StatusError::BadPositions {
                count: self.bad_positions,
            });
        }
        if self.flags & status_flag::NBR_OVERFLOW != 0 {
            return Err(StatusError::NeighbourOverflow {
                count: self.overflow,
                capacity,
                max_seen: self.max_neighbours,
            });
        }
        if self.flags & status_flag::NAN != 0 {
            return Err(StatusError::NonFinite { count: self.nan });
        }
        Ok(())
    }
}
