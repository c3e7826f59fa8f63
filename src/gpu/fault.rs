//! Fault injection: make the Nth GPU memory allocation fail, or the device be lost at the Nth
//! queue submission or fence wait, so the error paths can be tested on a driver that never fails.
//!
//! Owns: [`FaultPlan`] (what to break, parsed from `CRUSHER_INJECT_FAULT`) and [`FaultInjector`]
//! (the per-context counters that decide when).
//!
//! Invariants: an injected fault never leaves the real device busy with work crusher has
//! forgotten. A failed allocation happens before anything is bound; an injected loss at submit
//! replaces the submission (nothing is queued); an injected loss at a wait comes after the real
//! wait has finished. Once lost, the context stays lost: every later submit and wait fails too,
//! as on a real device, while teardown (which waits for real) stays clean and leak-free.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use ash::vk;

use crate::{Error, Result};

/// The environment variable that arms a [`FaultPlan`] in the command-line tool.
pub const FAULT_ENV: &str = "CRUSHER_INJECT_FAULT";

/// Where a fault is injected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultPoint {
    /// A GPU memory allocation reports that the device is out of memory.
    Allocation,
    /// `vkQueueSubmit2` reports `VK_ERROR_DEVICE_LOST`.
    Submit,
    /// `vkWaitForFences` reports `VK_ERROR_DEVICE_LOST`.
    Wait,
}

/// One fault: at the `nth` (1-based) event of a kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultPlan {
    /// Where the fault strikes.
    pub point: FaultPoint,
    /// At which occurrence of that point (1-based).
    pub nth: u64,
}

impl FaultPlan {
    /// Parses `allocation`, `submit` or `wait`, optionally followed by `:N` (default 1).
    pub fn parse(text: &str) -> Result<Self> {
        let invalid = |reason: &str| Error::Field {
            source_name: FAULT_ENV.into(),
            field: text.into(),
            reason: reason.into(),
        };
        let (name, nth) = match text.split_once(':') {
            Some((name, nth)) => {
                let nth = nth
                    .trim()
                    .parse::<u64>()
                    .ok()
                    .filter(|&n| n >= 1)
                    .ok_or_else(|| invalid("the count after `:` must be a whole number >= 1"))?;
                (name, nth)
            }
            None => (text, 1),
        };
        let point = match name.trim() {
            "allocation" => FaultPoint::Allocation,
            "submit" => FaultPoint::Submit,
            "wait" => FaultPoint::Wait,
            _ => {
                return Err(invalid(
                    "expected `allocation`, `submit` or `wait`, optionally with `:N`",
                ));
            }
        };
        Ok(Self { point, nth })
    }

    /// The plan `CRUSHER_INJECT_FAULT` asks for, if it is set and not empty.
    pub fn from_env() -> Result<Option<Self>> {
        match std::env::var(FAULT_ENV) {
            Ok(text) if !text.trim().is_empty() => Self::parse(&text).map(Some),
            _ => Ok(None),
        }
    }
}

/// Counts allocations, submissions and waits on one context and fires its plan once.
#[derive(Debug, Default)]
pub struct FaultInjector {
    plan: Option<FaultPlan>,
    allocations: AtomicU64,
    submits: AtomicU64,
    waits: AtomicU64,
    lost: AtomicBool,
}

impl FaultInjector {
    /// Injects `plan`, or nothing.
    #[must_use]
    pub fn new(plan: Option<FaultPlan>) -> Self {
        Self {
            plan,
            ..Self::default()
        }
    }

    /// Before an allocation: the injected failure's reason, if this is the one to fail.
    pub fn allocation(&self) -> Option<String> {
        self.fires(FaultPoint::Allocation, &self.allocations)
            .then(|| "out of device memory (injected by CRUSHER_INJECT_FAULT)".to_string())
    }

    /// Before a submission: `Err(DEVICE_LOST)` when it is injected here or the device is lost.
    pub fn submit(&self) -> std::result::Result<(), vk::Result> {
        if self.fires(FaultPoint::Submit, &self.submits) {
            self.lost.store(true, Ordering::SeqCst);
        }
        self.check_lost()
    }

    /// After a successful wait: `Err(DEVICE_LOST)` when it is injected here or the device is lost.
    pub fn wait(&self) -> std::result::Result<(), vk::Result> {
        if self.fires(FaultPoint::Wait, &self.waits) {
            self.lost.store(true, Ordering::SeqCst);
        }
        self.check_lost()
    }

    /// Whether an injected device loss has happened.
    pub fn is_lost(&self) -> bool {
        self.lost.load(Ordering::SeqCst)
    }

    fn check_lost(&self) -> std::result::Result<(), vk::Result> {
        if self.is_lost() {
            Err(vk::Result::ERROR_DEVICE_LOST)
        } else {
            Ok(())
        }
    }

    fn fires(&self, point: FaultPoint, counter: &AtomicU64) -> bool {
        match self.plan {
            Some(plan) if plan.point == point => {
                counter.fetch_add(1, Ordering::SeqCst) + 1 == plan.nth
            }
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_parse_and_bad_ones_name_the_variable() {
        assert_eq!(
            FaultPlan::parse("wait").unwrap(),
            FaultPlan {
                point: FaultPoint::Wait,
                nth: 1
            }
        );
        assert_eq!(
            FaultPlan::parse("allocation:3").unwrap(),
            FaultPlan {
                point: FaultPoint::Allocation,
                nth: 3
            }
        );
        for bad in ["explode", "submit:0", "wait:x", ":2"] {
            let error = FaultPlan::parse(bad).unwrap_err().to_string();
            assert!(error.contains(FAULT_ENV), "{bad}: {error}");
        }
    }

    #[test]
    fn the_nth_event_fires_once_and_a_loss_sticks() {
        let injector = FaultInjector::new(Some(FaultPlan::parse("submit:2").unwrap()));
        assert!(injector.allocation().is_none());
        assert_eq!(injector.submit(), Ok(()));
        assert_eq!(injector.wait(), Ok(()));
        assert_eq!(injector.submit(), Err(vk::Result::ERROR_DEVICE_LOST));
        assert_eq!(injector.wait(), Err(vk::Result::ERROR_DEVICE_LOST));
        assert_eq!(injector.submit(), Err(vk::Result::ERROR_DEVICE_LOST));

        let injector = FaultInjector::new(Some(FaultPlan::parse("allocation:2").unwrap()));
        assert!(injector.allocation().is_none());
        assert!(injector.allocation().is_some());
        assert!(injector.allocation().is_none());
        assert_eq!(injector.submit(), Ok(()));
    }
}
