//! Limits on one model's meshing: a deadline and a triangle budget (the `mesh` command's
//! `--timeout` and `--max-triangles`).
//!
//! Contract: [`Budget::exhausted`] is cheap enough for the packing loops; once it has
//! returned true it keeps doing so, and [`Budget::reason`] says why (the first limit hit).
//! The mesher checks it before each edge and face and in every packing iteration, so a model
//! that would run too long or grow too large stops within about one iteration of one face,
//! with a message, instead of being killed for its memory.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Why meshing stopped early.
#[derive(Debug, Clone, PartialEq)]
pub enum Stop {
    /// The deadline passed.
    Timeout {
        /// The wall time allowed.
        seconds: f64,
    },
    /// The mesh would have more triangles than allowed: `triangles` is the estimate made
    /// from the metric before meshing (`estimated`) or the count reached while meshing.
    TooManyTriangles {
        /// The estimate or the count.
        triangles: usize,
        /// The limit.
        limit: usize,
        /// Whether `triangles` is the metric's estimate.
        estimated: bool,
    },
    /// The caller asked it to stop (the Python module's Ctrl-C).
    Cancelled,
}

impl std::fmt::Display for Stop {
    /// The limit, in the mesher's terms; the command that set it names its option
    /// (`batch::stop_message`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::Timeout { seconds } => write!(f, "timed out after {seconds} s"),
            Stop::TooManyTriangles {
                triangles,
                limit,
                estimated: true,
            } => write!(
                f,
                "the metric asks for about {triangles} triangles, more than the limit of {limit}"
            ),
            Stop::TooManyTriangles {
                triangles, limit, ..
            } => write!(
                f,
                "the mesh reached {triangles} triangles, more than the limit of {limit}"
            ),
            Stop::Cancelled => write!(f, "cancelled"),
        }
    }
}

/// The limits of one model's meshing and what has been spent of them.
#[derive(Debug)]
pub struct Budget {
    deadline: Option<(Instant, Duration)>,
    max_triangles: Option<usize>,
    triangles: AtomicUsize,
    spent: AtomicBool,
    reason: Mutex<Option<Stop>>,
    /// Set from outside to stop the meshing ([`Budget::cancelled_by`]).
    cancel: Option<std::sync::Arc<AtomicBool>>,
}

impl Budget {
    /// A budget running from now: `timeout` of wall time and at most `max_triangles`.
    pub fn new(timeout: Option<Duration>, max_triangles: Option<usize>) -> Budget {
        Budget {
            deadline: timeout.map(|d| (Instant::now() + d, d)),
            max_triangles,
            triangles: AtomicUsize::new(0),
            spent: AtomicBool::new(false),
            reason: Mutex::new(None),
            cancel: None,
        }
    }

    /// This budget, also spent (as [`Stop::Cancelled`]) once `flag` is set.
    pub fn cancelled_by(mut self, flag: Option<std::sync::Arc<AtomicBool>>) -> Budget {
        self.cancel = flag;
        self
    }

    /// No limits.
    pub fn unlimited() -> Budget {
        Budget::new(None, None)
    }

    /// The triangle limit, if any.
    pub fn max_triangles(&self) -> Option<usize> {
        self.max_triangles
    }

    /// True once a limit has been hit (the deadline is read here).
    pub fn exhausted(&self) -> bool {
        if self.spent.load(Ordering::Relaxed) {
            return true;
        }
        if self
            .cancel
            .as_ref()
            .is_some_and(|c| c.load(Ordering::Relaxed))
        {
            self.stop(Stop::Cancelled);
            return true;
        }
        match self.deadline {
            Some((at, d)) if Instant::now() >= at => {
                self.stop(Stop::Timeout {
                    seconds: d.as_secs_f64(),
                });
                true
            }
            _ => false,
        }
    }

    /// Records `n` more triangles; true while the total stays within the limit.
    pub fn add_triangles(&self, n: usize) -> bool {
        let total = self.triangles.fetch_add(n, Ordering::Relaxed) + n;
        match self.max_triangles {
            Some(limit) if total > limit => {
                self.stop(Stop::TooManyTriangles {
                    triangles: total,
                    limit,
                    estimated: false,
                });
                false
            }
            _ => true,
        }
    }

    /// Spends the budget with `why` (kept only if it is the first reason).
    pub fn stop(&self, why: Stop) {
        let mut r = self.reason.lock().unwrap_or_else(|p| p.into_inner());
        if r.is_none() {
            *r = Some(why);
        }
        self.spent.store(true, Ordering::Relaxed);
    }

    /// Why the budget was spent, if it was.
    pub fn reason(&self) -> Option<Stop> {
        self.reason
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An unlimited budget never runs out, however much is spent.
    #[test]
    fn unlimited_never_runs_out() {
        let b = Budget::unlimited();
        assert!(b.add_triangles(usize::MAX / 2));
        assert!(!b.exhausted());
        assert_eq!(b.reason(), None);
    }

    /// The triangle limit is hit by the count that passes it, not the one that reaches it.
    #[test]
    fn triangle_limit_is_hit_past_the_limit() {
        let b = Budget::new(None, Some(10));
        assert!(b.add_triangles(6));
        assert!(b.add_triangles(4));
        assert!(!b.exhausted());
        assert!(!b.add_triangles(1));
        assert!(b.exhausted());
        assert_eq!(
            b.reason(),
            Some(Stop::TooManyTriangles {
                triangles: 11,
                limit: 10,
                estimated: false
            })
        );
    }

    /// A zero timeout is spent at the first check, and the first reason is the one kept.
    #[test]
    fn deadline_is_spent_and_first_reason_kept() {
        let b = Budget::new(Some(Duration::ZERO), Some(1));
        assert!(b.exhausted());
        assert!(!b.add_triangles(5));
        assert_eq!(b.reason(), Some(Stop::Timeout { seconds: 0.0 }));
        assert_eq!(b.reason().unwrap().to_string(), "timed out after 0 s");
    }
}
