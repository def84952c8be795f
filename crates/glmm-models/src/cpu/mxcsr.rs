//! The x86-64 MXCSR control register: flush subnormal floats to zero around a training step
//! (the crate's only `asm!` outside [`crate::bf16`]).

/// While alive, the calling thread's MXCSR has flush-to-zero and denormals-are-zero set; the
/// previous value is restored on drop (also on an early return or a panic).
pub(crate) struct FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    saved: Option<u32>,
}

impl FlushDenormals {
    /// FTZ (bit 15) and DAZ (bit 6) of MXCSR.
    #[cfg(target_arch = "x86_64")]
    const BITS: u32 = 0x8040;

    pub(crate) fn new(on: bool) -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if !on {
                return Self { saved: None };
            }
            let saved = read_mxcsr();
            write_mxcsr(saved | Self::BITS);
            Self { saved: Some(saved) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = on;
            Self {}
        }
    }
}

impl Drop for FlushDenormals {
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if let Some(v) = self.saved {
            write_mxcsr(v);
        }
    }
}

#[cfg(target_arch = "x86_64")]
fn read_mxcsr() -> u32 {
    let mut v: u32 = 0;
    // SAFETY: `stmxcsr` stores the 4-byte MXCSR (SSE, baseline on x86-64) into `v`, a valid,
    // writable u32 on this stack frame; it changes no flags.
    unsafe {
        std::arch::asm!("stmxcsr [{}]", in(reg) &mut v, options(nostack, preserves_flags));
    }
    v
}

#[cfg(target_arch = "x86_64")]
fn write_mxcsr(v: u32) {
    // SAFETY: `ldmxcsr` loads MXCSR from the valid u32 `v`; callers only set or restore the FTZ/DAZ
    // bits of a value read with `stmxcsr`, so no reserved bit is set (which would fault).
    unsafe {
        std::arch::asm!("ldmxcsr [{}]", in(reg) &v, options(nostack, readonly, preserves_flags));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hint::black_box;

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn flush_denormals_sets_ftz_daz_for_its_lifetime_and_restores() {
        let before = read_mxcsr();
        let tiny = black_box(1.0e-39_f32); // subnormal in f32
        assert!(
            tiny * black_box(1.0_f32) != 0.0,
            "IEEE subnormals outside the guard"
        );
        {
            let _g = FlushDenormals::new(true);
            assert_eq!(read_mxcsr() & FlushDenormals::BITS, FlushDenormals::BITS);
            // DAZ: a subnormal operand reads as zero; FTZ: a subnormal result is flushed.
            assert_eq!(black_box(tiny) * black_box(1.0_f32), 0.0);
            assert_eq!(black_box(1.0e-30_f32) * black_box(1.0e-10_f32), 0.0);
        }
        // Compare the control bits only: bits 0–5 are sticky exception flags (the subnormal
        // arithmetic above sets DE).
        let control = |v: u32| v & !0x3f;
        assert_eq!(control(read_mxcsr()), control(before));
        {
            let _g = FlushDenormals::new(false);
            assert_eq!(control(read_mxcsr()), control(before));
        }
        assert!(black_box(tiny) * black_box(1.0_f32) != 0.0);
    }
}
