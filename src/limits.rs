//! Resource limits checked before large allocations, so that a request that cannot fit is an
//! error naming the argument instead of an aborted process.

use crate::error::{GimbalError, Result};

/// Refuse an allocation of about `bytes` that the machine cannot hold (more than 90% of the
/// memory the kernel reports available, where it reports it), naming `field`: a batch or a
/// training that does not fit would otherwise abort the process when an allocation fails.
pub fn check_memory(field: &str, bytes: f64, what: &str) -> Result<()> {
    let available = std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
        m.lines()
            .find(|l| l.starts_with("MemAvailable:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map(|kb| kb * 1024.0)
    });
    match available {
        Some(a) if bytes > 0.9 * a => Err(GimbalError::config(
            field,
            format!(
                "{what}: about {:.1} GiB needed, {:.1} GiB of memory available",
                bytes / 2f64.powi(30),
                a / 2f64.powi(30)
            ),
        )),
        _ => Ok(()),
    }
}
