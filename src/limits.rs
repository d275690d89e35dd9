//! Resource limits checked before large allocations, so that a request that cannot fit is an
//! error naming the argument instead of an aborted process.

use crate::error::{GimbalError, Result};

/// Refuse an allocation of about `bytes` that the machine cannot hold (more than 90% of the
/// memory the kernel reports available, where it reports it), or that the process may not make
/// (an address-space limit, `ulimit -v`, or a failed reservation: [`probe`]), naming `field`: a
/// batch or a training that does not fit would otherwise abort the process when an allocation
/// fails.
pub fn check_memory(field: &str, bytes: f64, what: &str) -> Result<()> {
    probe(field, bytes, what)?;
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

/// Reserve `bytes` of address space and give it back at once (`try_reserve`: nothing is
/// touched, so this costs no memory): an error naming `field` when the allocator refuses, which
/// is what an address-space limit does to the allocations that follow.
pub fn probe(field: &str, bytes: f64, what: &str) -> Result<()> {
    if !(bytes.is_finite() && bytes >= 0.0) || bytes > isize::MAX as f64 {
        return Err(GimbalError::config(field, format!("{what}: too large to allocate")));
    }
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = bytes as usize;
    let mut v: Vec<u8> = Vec::new();
    v.try_reserve_exact(n).map_err(|_| {
        GimbalError::config(
            field,
            format!(
                "{what}: about {:.1} GiB needed, and the allocation failed (a memory or address-space limit)",
                bytes / 2f64.powi(30)
            ),
        )
    })
}

/// [`probe`] for an allocation of `bytes` of at least 64 MiB (smaller ones are not probed: a
/// hot path may call this, and a process that cannot find 64 MiB fails anyway).
pub fn probe_large(field: &str, bytes: usize, what: &str) -> Result<()> {
    if bytes < 64 << 20 {
        return Ok(());
    }
    #[allow(clippy::cast_precision_loss)]
    probe(field, bytes as f64, what)
}

/// A vector of `len` copies of `value`, or an error naming `field` when it cannot be allocated
/// (the fallible `vec![value; len]` of a size the caller controls).
pub fn try_filled<T: Clone>(field: &str, len: usize, value: T) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| {
        GimbalError::config(
            field,
            format!(
                "{len} elements of {} bytes: the allocation failed (a memory or address-space limit)",
                std::mem::size_of::<T>()
            ),
        )
    })?;
    v.resize(len, value);
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn impossible_allocations_are_errors_naming_the_field() {
        let e = probe("num_envs", 1e30, "1e30 bytes").unwrap_err();
        assert!(e.to_string().contains("num_envs"), "{e}");
        let e = try_filled::<u64>("num_envs", usize::MAX / 4, 0).unwrap_err();
        assert!(
            e.to_string().contains("num_envs") && e.to_string().contains("allocation failed"),
            "{e}"
        );
        assert_eq!(try_filled("n", 3, 7u8).unwrap(), vec![7, 7, 7]);
        probe("n", 1024.0, "1 kB").unwrap();
    }
}
