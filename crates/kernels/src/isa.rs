//! Which instruction set the kernels use: detected at run time, lowered by a switch.
//!
//! Every kernel of this crate gives the same bits on every [`Isa`]; the switch exists so the
//! paths can be compared on one machine, and so a record can say which one made it.
//!
//! The switch is the environment variable [`ENV_VAR`] (`LEGIBLE_ISA=scalar|avx2|avx512|best`),
//! read once, at the first kernel call, or [`force`] called before the first kernel call (by a
//! program that offers its own option; the studies read `LEGIBLE_ISA`). It only lowers: asking
//! for an instruction set the CPU lacks is an [`Error::IsaUnavailable`].

use std::sync::atomic::{AtomicU8, Ordering};

use crate::error::{Error, Result};

/// The environment variable that lowers the instruction set of every kernel.
pub const ENV_VAR: &str = "LEGIBLE_ISA";

/// An instruction-set level of the kernels, lowest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[non_exhaustive]
pub enum Isa {
    /// Portable Rust: one fused multiply-add (`f32::mul_add`) per term, no vector registers.
    Scalar,
    /// x86-64 AVX2 with FMA: 8 lanes.
    Avx2,
    /// x86-64 AVX-512F: 16 lanes.
    Avx512,
}

impl Isa {
    /// Every level, lowest first.
    pub const ALL: [Isa; 3] = [Isa::Scalar, Isa::Avx2, Isa::Avx512];

    /// The name used by the switch and in records.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Whether this CPU can run it.
    pub fn is_available(self) -> bool {
        match self {
            Isa::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The highest level this CPU can run.
    pub fn best_available() -> Isa {
        *Isa::ALL
            .iter()
            .rev()
            .find(|i| i.is_available())
            .unwrap_or(&Isa::Scalar)
    }

    /// Every level this CPU can run, lowest first.
    pub fn available() -> Vec<Isa> {
        Isa::ALL.into_iter().filter(|i| i.is_available()).collect()
    }

    /// Parses a switch value (`scalar`, `avx2`, `avx512`, `best`; case-insensitive; empty =
    /// `best`) and checks this CPU has it. `source_name` names where it came from in the error.
    pub fn parse(value: &str, source_name: &str) -> Result<Isa> {
        let best = Isa::best_available();
        let wanted = match value.trim().to_ascii_lowercase().as_str() {
            "" | "best" => return Ok(best),
            "scalar" | "portable" => Isa::Scalar,
            "avx2" => Isa::Avx2,
            "avx512" | "avx-512" | "avx512f" => Isa::Avx512,
            _ => {
                return Err(Error::UnknownIsa {
                    source_name: source_name.into(),
                    value: value.into(),
                });
            }
        };
        if wanted.is_available() {
            Ok(wanted)
        } else {
            Err(Error::IsaUnavailable {
                source_name: source_name.into(),
                requested: wanted.name(),
                available: best.name(),
            })
        }
    }
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The level [`ENV_VAR`] asks for (the best available when it is unset).
pub fn from_env() -> Result<Isa> {
    match std::env::var(ENV_VAR) {
        Ok(v) => Isa::parse(&v, ENV_VAR),
        Err(std::env::VarError::NotPresent) => Ok(Isa::best_available()),
        Err(std::env::VarError::NotUnicode(v)) => Err(Error::UnknownIsa {
            source_name: ENV_VAR.into(),
            value: v.to_string_lossy().into_owned(),
        }),
    }
}

/// 0 = not chosen yet, else `1 + index in Isa::ALL`.
static ACTIVE: AtomicU8 = AtomicU8::new(0);

fn encode(isa: Isa) -> u8 {
    1 + Isa::ALL.iter().position(|&i| i == isa).unwrap_or(0) as u8
}

/// The level the kernels use in this process: fixed at the first kernel call (or by [`force`])
/// from [`ENV_VAR`]. An invalid `LEGIBLE_ISA` value is reported by [`from_env`] (the studies
/// call it before any work, so they stop with its error); a library caller that never checks it
/// gets the best available level.
pub fn active() -> Isa {
    match ACTIVE.load(Ordering::Relaxed) {
        0 => {
            let isa = from_env().unwrap_or_else(|_| Isa::best_available());
            // First writer wins, so every caller sees one level for the whole process.
            match ACTIVE.compare_exchange(0, encode(isa), Ordering::Relaxed, Ordering::Relaxed) {
                Ok(_) => isa,
                Err(now) => Isa::ALL[(now - 1) as usize],
            }
        }
        v => Isa::ALL[(v - 1) as usize],
    }
}

/// Sets the level of every later kernel call in this process (a program's own option).
/// Errors if this CPU lacks it. Results do not depend on it; call it before the first kernel
/// call so one run uses one level throughout, as its record will say.
pub fn force(isa: Isa) -> Result<()> {
    if !isa.is_available() {
        return Err(Error::IsaUnavailable {
            source_name: "kernels::isa::force".into(),
            requested: isa.name(),
            available: Isa::best_available().name(),
        });
    }
    ACTIVE.store(encode(isa), Ordering::Relaxed);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_names_and_errors() {
        assert_eq!(Isa::parse("scalar", "t").unwrap(), Isa::Scalar);
        assert_eq!(Isa::parse(" BEST ", "t").unwrap(), Isa::best_available());
        assert_eq!(Isa::parse("", "t").unwrap(), Isa::best_available());
        let e = Isa::parse("sse9", "LEGIBLE_ISA").unwrap_err();
        assert!(e.to_string().contains("LEGIBLE_ISA = \"sse9\""), "{e}");
        for isa in Isa::ALL {
            let r = Isa::parse(isa.name(), "t");
            assert_eq!(r.is_ok(), isa.is_available(), "{isa}: {r:?}");
            if let Err(e) = r {
                assert!(matches!(e, Error::IsaUnavailable { .. }));
            }
        }
    }

    #[test]
    fn levels_are_ordered_and_scalar_is_always_there() {
        assert!(Isa::Scalar < Isa::Avx2 && Isa::Avx2 < Isa::Avx512);
        assert!(Isa::available().contains(&Isa::Scalar));
        assert_eq!(*Isa::available().last().unwrap(), Isa::best_available());
        for isa in Isa::ALL {
            assert_eq!(Isa::ALL[(encode(isa) - 1) as usize], isa);
        }
    }
}
