//! Cache hints for the batch's stepping loop (ARCHITECTURE.md §6).
//!
//! An env holds about 2.8 kB inline (`Env`, its plant included; what a step does not read is
//! boxed apart or shared), plus a few small heap buffers, and a batch steps its envs one after
//! the other. Beyond about 2048 envs per core the batch no longer fits the
//! caches, and each env's step then waits on its cache lines. Hinting the next env's lines while
//! the current one steps hides part of that wait: at 4096 envs × 1 thread, 0.61x → about 0.72x
//! of the rate at 256 envs (`benches/throughput.rs`). The hints change no value.

/// Ask for every cache line of `v` (its inline bytes, not what it points to) to be brought
/// towards the core (to L2), without waiting.
#[inline(always)]
pub(crate) fn prefetch<T: ?Sized>(v: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        let p = v as *const T as *const i8;
        let len = std::mem::size_of_val(v);
        let mut off = 0;
        while off < len {
            // SAFETY: a prefetch is a hint that never faults, and `p + off` lies inside `v`.
            unsafe { std::arch::x86_64::_mm_prefetch(p.add(off), std::arch::x86_64::_MM_HINT_T1) };
            off += 64;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = v;
}
