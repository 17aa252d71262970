//! Fast Explicit Diffusion time steps (`kaze/fed.cpp`).
//!
//! FED (Grewenig, Weickert and Bruhn, "From box filtering to fast explicit
//! diffusion", DAGM 2010) reaches a diffusion time `T` with a cycle of `n`
//! explicit steps of varying size instead of many small stable ones:
//!
//! - `n = ⌈√(3T/τ_max + 1/4) − 1/2 − 10⁻⁸⌉`, the smallest cycle that reaches
//!   `T` with the stability limit `τ_max = 0.25` of the 2-D explicit scheme;
//! - `τₖ = d / cos²(π(2k+1)/(4n+2))`, `d = s·τ_max/2`, with the scale
//!   `s = 3T/(τ_max·n(n+1))` making `Σ τₖ = T`;
//! - the steps are reordered by the κ-cycle permutation (κ = ⌊n/2⌋, modulo
//!   the smallest prime > n) so that the large unstable steps are spread
//!   out and rounding errors stay bounded.
//!
//! Everything is `f32` as in OpenCV, `cosf` as glibc computes it
//! ([`crate::image::sincosf`]). One deliberate difference: a one-step cycle
//! (`T ≤ 1/6`, only with many layers per octave) has κ = 0, for which
//! OpenCV reads before its step array; here it takes the one step.

/// `tau_max` passed by `Allocate_Memory_Evolution`: the explicit scheme's
/// stability limit.
pub(crate) const TAU_MAX: f32 = 0.25;

/// `fed_tau_by_process_time(T, 1, 0.25f, true, tau)`: the reordered FED
/// step sizes reaching diffusion time `t` in one cycle (empty if `n ≤ 0`).
pub(crate) fn fed_tau_by_process_time(t: f32, tau_max: f32) -> Vec<f32> {
    // fed_tau_by_cycle_time with M = 1: T / (float)M == T.
    let n = (libm::ceil(f64::from(
        libm::sqrtf(3.0f32 * t / tau_max + 0.25f32) - 0.5f32 - 1.0e-8f32,
    ))) as i32;
    let scale = 3.0f32 * t / (tau_max * (n * (n + 1)) as f32);
    fed_tau_internal(n, scale, tau_max)
}

fn fed_tau_internal(n: i32, scale: f32, tau_max: f32) -> Vec<f32> {
    if n <= 0 {
        return Vec::new();
    }
    let nu = n as usize;
    let c = 1.0f32 / (4.0f32 * n as f32 + 2.0f32);
    let d = scale * tau_max / 2.0f32;
    let tauh: Vec<f32> = (0..nu)
        .map(|k| {
            let h = crate::image::sincosf::cosf(
                std::f32::consts::PI * (2.0f32 * k as f32 + 1.0f32) * c,
            );
            d / (h * h)
        })
        .collect();
    let kappa = n / 2;
    let mut prime = n + 1;
    while !fed_is_prime_internal(prime) {
        prime += 1;
    }
    let mut tau = vec![0.0f32; nu];
    let mut k = 0i32;
    for slot in tau.iter_mut() {
        let mut index;
        loop {
            index = ((k + 1) * kappa) % prime - 1;
            if index < n {
                break;
            }
            k += 1;
        }
        // For n = 1, κ = 0 and OpenCV reads tauh[−1] (out of bounds); the
        // one step there is tauh[0], which reaches T exactly.
        *slot = tauh[index.max(0) as usize];
        k += 1;
    }
    tau
}

/// `fed_is_prime_internal`, including its trial-division bound
/// `(int)sqrt(1.0f + number)`.
fn fed_is_prime_internal(number: i32) -> bool {
    if number <= 1 {
        return false;
    }
    if matches!(number, 2 | 3 | 5 | 7) {
        return true;
    }
    if number % 2 == 0 || number % 3 == 0 || number % 5 == 0 || number % 7 == 0 {
        return false;
    }
    let upper = libm::sqrtf(1.0f32 + number as f32) as i32;
    let mut divisor = 11;
    while divisor <= upper {
        if number % divisor == 0 {
            return false;
        }
        divisor += 2;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_sum_to_the_process_time() {
        for &t in &[0.1f32, 0.7, 1.5, 3.2, 12.0] {
            let tau = fed_tau_by_process_time(t, TAU_MAX);
            let sum: f64 = tau.iter().map(|&v| f64::from(v)).sum();
            assert!(
                (sum - f64::from(t)).abs() < 1e-4 * f64::from(t),
                "{t}: {sum}"
            );
        }
    }

    #[test]
    fn primes() {
        let primes: Vec<i32> = (0..60).filter(|&n| fed_is_prime_internal(n)).collect();
        assert_eq!(
            primes,
            [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59]
        );
    }

    #[test]
    fn zero_time_gives_no_steps() {
        assert!(fed_tau_by_process_time(0.0, TAU_MAX).is_empty());
    }
}
