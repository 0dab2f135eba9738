//! Which instruction set the numeric kernels (matrix products, Adam, soft updates) are
//! compiled for, chosen at run time for the CPU in hand.
//!
//! Every kernel computes the same bits: each product's output element is summed in one
//! order fixed by the shapes (`nn::gemm`) with fused multiply-adds whatever the tile or vector
//! width, and the element-wise passes are IEEE operations lane by lane. The choice changes speed only, so a run may be resumed on another machine.

use std::cell::Cell;
use std::sync::OnceLock;

/// The environment variable that forces a kernel (`avx512`, `avx2` or `portable`).
pub const ENV: &str = "WALKER_KERNEL";

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// x86-64-v4: 512-bit vectors (AVX-512 F/BW/CD/DQ/VL) with FMA.
    Avx512,
    /// x86-64-v3: 256-bit vectors, AVX2 and FMA.
    Avx2,
    /// The target's baseline instruction set (SSE2 on x86-64, NEON on aarch64). Fused
    /// multiply-adds stay fused, in software where the CPU has none: slow but the same bits.
    Portable,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KernelError {
    #[error("{ENV}={0:?} is not a kernel; expected avx512, avx2 or portable")]
    Unknown(String),
    #[error("{ENV}={kernel:?}: this CPU cannot run it (it can run: {supported})")]
    Unsupported {
        kernel: &'static str,
        supported: String,
    },
}

impl Kernel {
    /// Fastest first.
    pub const ALL: [Kernel; 3] = [Kernel::Avx512, Kernel::Avx2, Kernel::Portable];

    pub fn name(self) -> &'static str {
        match self {
            Kernel::Avx512 => "avx512",
            Kernel::Avx2 => "avx2",
            Kernel::Portable => "portable",
        }
    }

    pub fn parse(name: &str) -> Option<Kernel> {
        Kernel::ALL.into_iter().find(|k| k.name() == name)
    }

    pub fn is_supported(self) -> bool {
        match self {
            Kernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => pulp::x86::V4::try_new().is_some(),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => pulp::x86::V3::try_new().is_some(),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The kernels this CPU can run, fastest first.
    pub fn supported() -> impl Iterator<Item = Kernel> {
        Kernel::ALL.into_iter().filter(|k| k.is_supported())
    }

    pub fn best() -> Kernel {
        Kernel::supported().next().unwrap_or(Kernel::Portable)
    }

    /// `name` if this CPU can run it, else why not.
    pub fn require(name: &str) -> Result<Kernel, KernelError> {
        let kernel = Kernel::parse(name).ok_or_else(|| KernelError::Unknown(name.to_owned()))?;
        if kernel.is_supported() {
            Ok(kernel)
        } else {
            Err(KernelError::Unsupported {
                kernel: kernel.name(),
                supported: Kernel::supported()
                    .map(Kernel::name)
                    .collect::<Vec<_>>()
                    .join(", "),
            })
        }
    }

    /// Runs `op` compiled for this kernel's instruction set.
    ///
    /// # Panics
    /// When the CPU lacks it (every caller gets its kernel from [`active`], which only
    /// ever holds a supported one).
    #[inline(always)]
    pub fn dispatch<Op: pulp::WithSimd>(self, op: Op) -> Op::Output {
        match self {
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => pulp::Simd::vectorize(
                pulp::x86::V4::try_new().expect("AVX-512 kernel on a CPU without it"),
                op,
            ),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => pulp::Simd::vectorize(
                pulp::x86::V3::try_new().expect("AVX2 kernel on a CPU without it"),
                op,
            ),
            #[cfg(target_arch = "x86_64")]
            Kernel::Portable => pulp::Simd::vectorize(pulp::Scalar::new(), op),
            // Elsewhere the baseline (NEON on aarch64) is what pulp detects.
            #[cfg(not(target_arch = "x86_64"))]
            _ => pulp::Arch::new().dispatch(op),
        }
    }
}

impl std::fmt::Display for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The kernel [`ENV`] asks for (unset or empty: the fastest this CPU has).
pub fn from_env() -> Result<Kernel, KernelError> {
    match std::env::var_os(ENV) {
        None => Ok(Kernel::best()),
        Some(name) if name.is_empty() => Ok(Kernel::best()),
        Some(name) => match name.to_str() {
            Some(name) => Kernel::require(name),
            None => Err(KernelError::Unknown(name.to_string_lossy().into_owned())),
        },
    }
}

static PROCESS: OnceLock<Kernel> = OnceLock::new();

thread_local! {
    static OVERRIDE: Cell<Option<Kernel>> = const { Cell::new(None) };
}

/// The kernel this thread's numeric code runs: the one [`with_kernel`] set, else the
/// process's (from [`ENV`] on first use).
///
/// # Panics
/// On first use when [`ENV`] names a kernel this CPU lacks or no kernel at all; the
/// command line checks it first ([`from_env`]) and refuses with exit code 2.
pub fn active() -> Kernel {
    OVERRIDE
        .with(Cell::get)
        .unwrap_or_else(|| *PROCESS.get_or_init(|| from_env().unwrap_or_else(|e| panic!("{e}"))))
}

/// Runs `f` with this thread's numeric code on `kernel` (the tests run every path).
///
/// # Panics
/// When the CPU lacks `kernel`.
pub fn with_kernel<R>(kernel: Kernel, f: impl FnOnce() -> R) -> R {
    assert!(kernel.is_supported(), "this CPU cannot run {kernel}");
    struct Restore(Option<Kernel>);
    impl Drop for Restore {
        fn drop(&mut self) {
            OVERRIDE.with(|o| o.set(self.0));
        }
    }
    let _restore = Restore(OVERRIDE.with(|o| o.replace(Some(kernel))));
    f()
}

/// The CPU's model name (Linux's /proc/cpuinfo), for benchmarks and run records.
pub fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, name)| name.trim().to_owned())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_names_are_refused() {
        for k in Kernel::ALL {
            assert_eq!(Kernel::parse(k.name()), Some(k));
        }
        assert_eq!(
            Kernel::require("sse9"),
            Err(KernelError::Unknown("sse9".into()))
        );
        assert!(Kernel::require("portable").is_ok());
        let msg = KernelError::Unsupported {
            kernel: "avx512",
            supported: "avx2, portable".into(),
        }
        .to_string();
        assert_eq!(
            msg,
            "WALKER_KERNEL=\"avx512\": this CPU cannot run it (it can run: avx2, portable)"
        );
    }

    #[test]
    fn with_kernel_sets_and_restores() {
        let before = active();
        with_kernel(Kernel::Portable, || {
            assert_eq!(active(), Kernel::Portable);
        });
        assert_eq!(active(), before);
    }
}
