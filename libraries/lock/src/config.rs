//! The two leases of the lock and the one relation between them that the protocol relies on.

use thiserror::Error;

/// How long a grant is good for and how long a granter stays frozen, in µs of the caller's
/// monotonic clock.
///
/// A requester commits only while every grant is valid: before `grant_validity_us` has passed
/// since it sent its requests. A granter keeps its setpoint frozen until it hears the attempt's
/// outcome or `freeze_lease_us` has passed since it received the request. A request is received
/// after it is sent, so `freeze_lease_us > grant_validity_us` makes every freeze outlast, in real
/// time, the validity of the grant it backs, provided both clocks run at the same rate; the
/// difference is the margin for their rate error (see the crate README).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LockConfig {
    /// How long after sending its requests a requester may commit on the grants, µs.
    pub grant_validity_us: u64,
    /// How long after receiving a request a granter stays frozen without an outcome, µs.
    pub freeze_lease_us: u64,
}

/// Why a [`LockConfig`] is unusable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum ConfigError {
    /// A zero validity would let no attempt ever commit.
    #[error("grant validity must be positive")]
    ZeroValidity,
    /// The freeze must outlast the grant it backs, or a requester could commit against a granter
    /// that has already moved on.
    #[error("freeze lease ({lease_us} µs) must be longer than grant validity ({validity_us} µs)")]
    LeaseNotLonger {
        /// The configured grant validity, µs.
        validity_us: u64,
        /// The configured freeze lease, µs.
        lease_us: u64,
    },
}

impl LockConfig {
    /// Checks the relation the protocol's safety argument needs.
    pub fn validate(self) -> Result<Self, ConfigError> {
        if self.grant_validity_us == 0 {
            return Err(ConfigError::ZeroValidity);
        }
        if self.freeze_lease_us <= self.grant_validity_us {
            return Err(ConfigError::LeaseNotLonger {
                validity_us: self.grant_validity_us,
                lease_us: self.freeze_lease_us,
            });
        }
        Ok(self)
    }
}
