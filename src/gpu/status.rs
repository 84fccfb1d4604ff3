//! The status word every pass may write (atomic bits and counters), turned into typed errors or counted warnings
//! on each readback.

use super::layout::{status_flag, status_slot, BAD_FIELDS};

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
    /// Particle-steps with a non-finite position since the last reset (a particle counts at every step).
    pub bad_positions: u32,
    /// Smallest id of a particle with a non-finite state (u32::MAX: none).
    pub bad_id: u32,
    /// Which fields were non-finite (`BAD_FIELDS` bits).
    pub bad_fields: u32,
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
    #[error("non-finite values (NaN/Inf) produced in {count} evaluations{detail}")]
    NonFinite { count: u32, detail: String },
    #[error(
        "non-finite particle positions: {count} particle-steps over the last batch (each particle counts once per \
         step it is bad, so this can exceed the particle count)"
    )]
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
            bad_id: w[status_slot::BAD_ID],
            bad_fields: w[status_slot::BAD_FIELD],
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
            let names: Vec<&str> = BAD_FIELDS
                .iter()
                .filter(|(b, _)| self.bad_fields & b != 0)
                .map(|(_, n)| *n)
                .collect();
            let mut detail = String::new();
            if !names.is_empty() {
                detail.push_str(&format!(", field(s) {}", names.join(", ")));
            }
            if self.bad_id != u32::MAX {
                detail.push_str(&format!(", first particle id {}", self.bad_id));
            }
            return Err(StatusError::NonFinite {
                count: self.nan,
                detail,
            });
        }
        Ok(())
    }
}
