//! Asking memory ahead, for the loops that walk more data than the caches hold.

/// A hint to bring `value`'s cache line in; it never faults, and changes nothing but timing.
#[inline]
pub(crate) fn prefetch<T>(value: &T) {
    prefetch_at(value);
}

/// [`prefetch`] for an address that need not hold a value: a prefetch reads nothing and cannot
/// fault, so one worked out past the end of a slice, skipping its bounds check, is harmless.
#[inline]
pub(crate) fn prefetch_at<T>(address: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing and cannot fault, whatever the address.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(address.cast());
    }
}

/// How far ahead of a loop reading through a file its bytes are asked for. Without it the
/// reader waited on each cache line in turn: a run of plain moves was measured at 1.6 GB/s out of
/// memory against 5.3 from the caches, and at 4.9 with this.
const STREAM_AHEAD: usize = 1024;

/// Asks for the bytes [`STREAM_AHEAD`] past `at`, if `bytes` goes that far.
#[inline]
pub(crate) fn stream(bytes: &[u8], at: usize) {
    if let Some(ahead) = bytes.get(at + STREAM_AHEAD) {
        prefetch(ahead);
    }
}
