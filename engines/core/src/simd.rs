//! Which vector instructions the engines' hot loops use: chosen once per
//! engine at set-up, from what the CPU has (the widest path), or forced by
//! the environment variable `HARDSOFT_SIMD`. Every path does the same
//! arithmetic in the same order and none fuses a multiply with an add, so
//! all give the same numbers to the last bit; they differ only in speed.
//!
//! The detection is `std`'s `is_x86_feature_detected!` (CPUID, cached by
//! `std`): no dependency, and the engines need nothing more than "may this
//! path run here", since each path is a few kernels written by hand for
//! bit-identity rather than code generated for many targets.

use std::fmt;

/// The environment variable that forces a path.
pub const SIMD_ENV: &str = "HARDSOFT_SIMD";

/// A set of kernels, narrowest first (so `max` is the widest).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SimdPath {
    /// One pair or particle at a time in scalar registers: every CPU
    /// (and what aarch64 gets).
    Portable,
    /// Four `f64` lanes (x86-64 AVX2).
    Avx2,
    /// Eight `f64` lanes (x86-64 AVX-512F).
    Avx512,
}

impl SimdPath {
    /// Every path, narrowest first.
    pub const ALL: [SimdPath; 3] = [SimdPath::Portable, SimdPath::Avx2, SimdPath::Avx512];

    /// The name used in `HARDSOFT_SIMD` and in the `simd` fields of the
    /// output files.
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Portable => "portable",
            SimdPath::Avx2 => "avx2",
            SimdPath::Avx512 => "avx512",
        }
    }

    /// The path of a name ([`SimdPath::name`]).
    pub fn parse(name: &str) -> Option<SimdPath> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Whether this CPU can run the path.
    pub fn supported(self) -> bool {
        match self {
            SimdPath::Portable => true,
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The paths this CPU can run, narrowest first (the portable one
    /// always).
    pub fn available() -> Vec<SimdPath> {
        Self::ALL.into_iter().filter(|p| p.supported()).collect()
    }

    /// The widest path this CPU can run.
    pub fn widest() -> SimdPath {
        Self::available().into_iter().max().unwrap_or(SimdPath::Portable)
    }

    /// The path to use: `HARDSOFT_SIMD` if set (refused when unknown or
    /// beyond this CPU), else the widest this CPU can run.
    pub fn chosen() -> Result<SimdPath, SimdError> {
        match std::env::var(SIMD_ENV) {
            Err(std::env::VarError::NotPresent) => Ok(Self::widest()),
            Err(std::env::VarError::NotUnicode(v)) => Err(SimdError::Unknown(v.to_string_lossy().into_owned())),
            Ok(v) if v.is_empty() => Ok(Self::widest()),
            Ok(v) => Self::forced(&v),
        }
    }

    /// The path `name` names, if this CPU can run it.
    pub fn forced(name: &str) -> Result<SimdPath, SimdError> {
        let path = Self::parse(name).ok_or_else(|| SimdError::Unknown(name.to_string()))?;
        if path.supported() {
            Ok(path)
        } else {
            Err(SimdError::Unsupported(path))
        }
    }
}

impl SimdPath {
    /// Runs `f` inside a function compiled for this path's instructions,
    /// so that `f` and what it inlines (loops the compiler vectorizes,
    /// `#[inline(always)]` kernels) are built for them. The same bits on
    /// every path: Rust neither fuses nor reorders floating-point
    /// operations. The path must be one this CPU has
    /// ([`SimdPath::supported`]); a path it lacks runs `f` as portable
    /// code instead of faulting.
    #[inline(always)]
    pub fn run<R>(self, f: impl FnOnce() -> R) -> R {
        match self {
            // SAFETY: checked just before, on a cached CPUID.
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx512 if self.supported() => unsafe { run_avx512(f) },
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx2 if self.supported() => unsafe { run_avx2(f) },
            _ => f(),
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2")]
unsafe fn run_avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

impl fmt::Display for SimdPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why `HARDSOFT_SIMD` cannot be honoured.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SimdError {
    #[error(
        "{SIMD_ENV} = {0:?} is not a SIMD path; allowed: portable, avx2, avx512 (or unset: the widest this CPU has)"
    )]
    Unknown(String),
    #[error("{SIMD_ENV} = {:?}: this CPU ({}) cannot run it; it can run: {}", .0.name(), cpu_description(), available_names())]
    Unsupported(SimdPath),
}

fn available_names() -> String {
    SimdPath::available().iter().map(|p| p.name()).collect::<Vec<_>>().join(", ")
}

/// The CPU, as `/proc/cpuinfo` names it, with vendor, family, model and
/// stepping (the model name alone can be as bare as "AMD EPYC"): e.g.
/// `AMD EPYC (AuthenticAMD family 25 model 1 stepping 1)`. Without
/// `/proc/cpuinfo`, the architecture.
pub fn cpu_description() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| describe_cpuinfo(&s))
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// [`cpu_description`] of the text of a `/proc/cpuinfo` (its first
/// processor).
pub fn describe_cpuinfo(text: &str) -> Option<String> {
    let field = |key: &str| {
        text.lines()
            .take_while(|l| !l.trim().is_empty())
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == key))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
            .filter(|v| !v.is_empty())
    };
    let name = field("model name")?;
    let ids: Vec<String> =
        [("vendor_id", ""), ("cpu family", "family "), ("model", "model "), ("stepping", "stepping ")]
            .iter()
            .filter_map(|(key, label)| field(key).map(|v| format!("{label}{v}")))
            .collect();
    Some(if ids.is_empty() { name } else { format!("{name} ({})", ids.join(" ")) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_portable_always_runs() {
        for p in SimdPath::ALL {
            assert_eq!(SimdPath::parse(p.name()), Some(p));
        }
        assert!(SimdPath::available().contains(&SimdPath::Portable));
        assert!(SimdPath::widest().supported());
        assert_eq!(SimdPath::forced("portable"), Ok(SimdPath::Portable));
        let e = SimdPath::forced("sse9").unwrap_err().to_string();
        assert!(e.contains("HARDSOFT_SIMD") && e.contains("\"sse9\"") && e.contains("portable, avx2, avx512"), "{e}");
        for p in SimdPath::ALL.into_iter().filter(|p| !p.supported()) {
            let e = SimdPath::forced(p.name()).unwrap_err().to_string();
            assert!(e.contains("cannot run it") && e.contains("portable"), "{e}");
        }
    }

    #[test]
    fn cpu_description_names_vendor_family_model_stepping() {
        let text = "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\nmodel\t\t: 1\n\
                    model name\t: AMD EPYC\nstepping\t: 1\n\nprocessor\t: 1\nmodel name\t: other\n";
        assert_eq!(describe_cpuinfo(text).as_deref(), Some("AMD EPYC (AuthenticAMD family 25 model 1 stepping 1)"));
        assert_eq!(describe_cpuinfo("processor : 0\n"), None);
    }
}
