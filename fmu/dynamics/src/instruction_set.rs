//! Which compilation of the hot kernels runs: the plant's internal LGVI step (one joint step,
//! `JointStep` in `plant.rs`) is compiled twice, for the target's baseline and for x86-64-v3,
//! and the processor picks (once per process).
//!
//! Both compilations compute the same bits: Rust never fuses a multiplication and an addition
//! unless asked (`mul_add`, which rounds once in either compilation) and never reorders
//! floating-point operations, so AVX2's wider registers and VEX's three-operand encodings change
//! only the speed (tests `every_instruction_set_steps_the_same_bits` in
//! `fmu/dynamics/tests/plant_api.rs` and `bench/tests/instruction_sets.rs`, the shipped FMUs'
//! flips byte for byte). "The same bits" is on one processor: the libm functions the kernel
//! calls are glibc's choice of variant for the processor, in either compilation. A processor
//! without x86-64-v3 (before Intel Haswell, AMD Excavator) runs the baseline. What it gains:
//! BENCHMARKS.md, "Ninth pass".

use std::sync::OnceLock;

/// The environment variable that forces the baseline compilation (`baseline`, in any case), e.g.
/// to compare the two; any other value, or none, lets the processor pick. Read once, at the
/// first kernel run (in an FMU: its first step).
pub const OVERRIDE_VARIABLE: &str = "HARPOON_INSTRUCTION_SET";

/// An instruction set the hot kernels are compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InstructionSet {
    /// What the target is built for (SSE2 on x86-64): runs on every processor of the target.
    Baseline,
    /// x86-64-v3: AVX2, FMA, BMI1, BMI2, LZCNT and MOVBE.
    X86_64V3,
}

impl InstructionSet {
    /// Whether this processor can run code compiled for `self` (detected once per process).
    #[inline]
    pub fn available(self) -> bool {
        match self {
            Self::Baseline => true,
            Self::X86_64V3 => {
                static FOUND: OnceLock<bool> = OnceLock::new();
                *FOUND.get_or_init(|| {
                    #[cfg(target_arch = "x86_64")]
                    return std::is_x86_feature_detected!("avx2")
                        && std::is_x86_feature_detected!("fma")
                        && std::is_x86_feature_detected!("bmi1")
                        && std::is_x86_feature_detected!("bmi2")
                        && std::is_x86_feature_detected!("lzcnt")
                        && std::is_x86_feature_detected!("movbe");
                    #[cfg(not(target_arch = "x86_64"))]
                    false
                })
            }
        }
    }

    /// The compilation the kernels run by default: the widest available, unless
    /// [`OVERRIDE_VARIABLE`] is `baseline`. Decided once per process.
    #[inline]
    pub fn selected() -> Self {
        static SELECTED: OnceLock<InstructionSet> = OnceLock::new();
        *SELECTED.get_or_init(|| {
            let forced = std::env::var_os(OVERRIDE_VARIABLE)
                .is_some_and(|v| v.eq_ignore_ascii_case("baseline"));
            if !forced && Self::X86_64V3.available() {
                Self::X86_64V3
            } else {
                Self::Baseline
            }
        })
    }
}

/// A hot computation to run in the compilation of an [`InstructionSet`]: `run` must be
/// `#[inline(always)]`, and so must the hot functions it calls, because only code inlined into
/// [`run_on`]'s x86-64-v3 body is compiled for x86-64-v3; a function it calls out of line runs
/// its baseline compilation.
pub(crate) trait Kernel {
    /// What the computation returns.
    type Output;
    /// The computation.
    fn run(self) -> Self::Output;
}

/// Runs `kernel` compiled for `set` when the processor has it, else as the baseline.
#[inline]
pub(crate) fn run_on<K: Kernel>(set: InstructionSet, kernel: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    if set == InstructionSet::X86_64V3 && set.available() {
        // SAFETY: `run_x86_64_v3` is compiled for the features that `available` has just found
        // on this processor; that is its only requirement.
        return unsafe { run_x86_64_v3(kernel) };
    }
    let _ = set;
    kernel.run()
}

/// `kernel.run()` compiled with x86-64-v3's features.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe")]
fn run_x86_64_v3<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_baseline_is_always_available_and_the_selection_is_available() {
        assert!(InstructionSet::Baseline.available());
        assert!(InstructionSet::selected().available());
        struct Sum(u32, u32);
        impl Kernel for Sum {
            type Output = u32;
            #[inline(always)]
            fn run(self) -> u32 {
                self.0 + self.1
            }
        }
        assert_eq!(run_on(InstructionSet::X86_64V3, Sum(2, 2)), 4);
        assert_eq!(run_on(InstructionSet::Baseline, Sum(2, 3)), 5);
    }
}
