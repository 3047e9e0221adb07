//! Asking the kernel to back a big, freshly reserved buffer with huge pages.
//!
//! A projection writes its hits into memory it has just reserved, so each 4 KiB page is faulted
//! in and zeroed as the cast reaches it: on this project's machine about 1.5 µs a page, 16–21 ns
//! of a 56-byte hit. Backed by 2 MiB pages the same writes were measured at 11 ns a hit against 21.
//! Linux's transparent huge pages are commonly set to `madvise`, given only where asked for.

/// Advises huge pages for the spare capacity of `buffer` (the part not yet written), where that
/// spans whole huge pages. It changes nothing but how the memory is backed, and is skipped
/// silently where the kernel, or the platform, has no such pages.
#[cfg_attr(not(target_os = "linux"), allow(unused_variables))]
pub(crate) fn advise_spare<T>(buffer: &mut Vec<T>) {
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let spare = buffer.spare_capacity_mut();
        let start = spare.as_mut_ptr() as usize;
        let end = start + std::mem::size_of_val(spare);
        let (first, last) = (start.next_multiple_of(HUGE), end / HUGE * HUGE);
        if last > first {
            // SAFETY: the range lies within this buffer's own allocation, and the advice only
            // changes how its pages are backed, never their contents or their mapping.
            unsafe {
                libc::madvise(first as *mut libc::c_void, last - first, libc::MADV_HUGEPAGE);
            }
        }
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    /// The flags the kernel lists for the mapping that holds `address`.
    fn flags_of_mapping_at(address: usize) -> String {
        let maps = std::fs::read_to_string("/proc/self/smaps").unwrap();
        let mut inside = false;
        for line in maps.lines() {
            if let Some((range, _)) = line.split_once(' ')
                && let Some((lo, hi)) = range.split_once('-')
                && let (Ok(lo), Ok(hi)) = (usize::from_str_radix(lo, 16), usize::from_str_radix(hi, 16))
            {
                inside = (lo..hi).contains(&address);
            } else if inside && let Some(flags) = line.strip_prefix("VmFlags:") {
                return flags.to_string();
            }
        }
        panic!("no mapping holds {address:#x}");
    }

    #[test]
    fn a_big_reservation_is_marked_for_huge_pages_and_a_small_one_is_left_alone() {
        let mut big: Vec<u64> = Vec::with_capacity(1 << 21);
        advise_spare(&mut big);
        let inside = (big.as_ptr() as usize).next_multiple_of(2 << 20);
        assert!(flags_of_mapping_at(inside).split_whitespace().any(|f| f == "hg"));
        // Less than a huge page: nothing to advise, and nothing else in its mapping is touched.
        let mut small: Vec<u64> = Vec::with_capacity(1000);
        advise_spare(&mut small);
        assert!(!flags_of_mapping_at(small.as_ptr() as usize).split_whitespace().any(|f| f == "hg"));
    }
}
