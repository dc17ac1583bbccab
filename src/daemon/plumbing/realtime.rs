//! Optional real-time scheduling and CPU pinning for the calling thread only (the filter
//! thread). Not being permitted is a warning, not a failure: the daemon runs without it.

/// Why the calling thread could not be given real-time scheduling or pinned.
#[derive(Debug, thiserror::Error)]
pub enum RealtimeError {
    /// The kernel refused the call (typically EPERM without CAP_SYS_NICE).
    #[error("{0}")]
    Os(#[from] std::io::Error),
    /// The CPU index is past what a `cpu_set_t` can name.
    #[error("cpu {cpu} out of range (at most {max})")]
    CpuOutOfRange { cpu: usize, max: usize },
}

/// Applies SCHED_FIFO at `priority` to the calling thread.
pub fn set_fifo_priority(priority: i32) -> Result<(), RealtimeError> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pid 0 is the calling thread; `param` is a valid sched_param for the call.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error().into())
    }
}

/// Pins the calling thread to `cpu`.
pub fn pin_to_cpu(cpu: usize) -> Result<(), RealtimeError> {
    let max = libc::CPU_SETSIZE as usize - 1;
    if cpu > max {
        return Err(RealtimeError::CpuOutOfRange { cpu, max });
    }
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes inside it (index checked
    // above); pid 0 is the calling thread.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error().into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cpu_past_the_set_is_a_typed_error_naming_it() {
        let err = pin_to_cpu(100_000).unwrap_err();
        assert!(
            matches!(err, RealtimeError::CpuOutOfRange { cpu: 100_000, .. }),
            "{err:?}"
        );
        assert!(
            err.to_string().starts_with("cpu 100000 out of range"),
            "{err}"
        );
    }

    #[test]
    fn a_refused_priority_carries_the_os_error() {
        // Priority 100 is outside SCHED_FIFO's 1..=99 for anyone, root included: EINVAL.
        let err = set_fifo_priority(100).unwrap_err();
        let RealtimeError::Os(e) = &err else {
            panic!("{err:?}")
        };
        assert_eq!(e.raw_os_error(), Some(libc::EINVAL), "{err}");
    }
}
