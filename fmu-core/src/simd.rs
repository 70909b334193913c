//! The one numeric kernel of the model crates that gains from vector instructions beyond the
//! x86-64 baseline: the gridded LPV controller update of auv.fmu, `sum_i w_i M_i z`.
//!
//! FMU binaries are built for the baseline (SSE2) so that they load on any x86-64 machine. This
//! kernel is compiled twice, for the baseline and for AVX, and chosen at run time; AVX halves
//! the loads of its load-bound loop (auv.fmu: about 20 % less per vehicle-second, `cargo bench
//! -p fmu-auv --bench vehicle_second`). It lives here because calling a function compiled for
//! a CPU feature that the caller does not assume is `unsafe`, and all of shoal's `unsafe` is in
//! fmu-core. No FMA: both versions do the same IEEE multiplications and additions in the same
//! order, so they give the same bits (tested) and an FMU's results do not depend on the CPU.

/// `sum_i w_i M_i z` over `weights = [(i, w_i)]`, where `M_i` is the column-major block
/// `packed[i * block..(i + 1) * block]` of columns of `R` rows, one column per entry of `z`.
/// The sum runs vertex by vertex and, within a vertex, column by column.
pub fn blend_columns<const R: usize>(
    packed: &[f64],
    block: usize,
    weights: &[(usize, f64)],
    z: &[f64],
) -> [f64; R] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, checked just above.
        return unsafe { blend_columns_avx::<R>(packed, block, weights, z) };
    }
    blend_columns_baseline::<R>(packed, block, weights, z)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn blend_columns_avx<const R: usize>(
    packed: &[f64],
    block: usize,
    weights: &[(usize, f64)],
    z: &[f64],
) -> [f64; R] {
    blend_columns_baseline::<R>(packed, block, weights, z)
}

#[inline(always)]
fn blend_columns_baseline<const R: usize>(
    packed: &[f64],
    block: usize,
    weights: &[(usize, f64)],
    z: &[f64],
) -> [f64; R] {
    let mut acc = [0.0; R];
    for &(pt, w) in weights {
        let mat = &packed[pt * block..(pt + 1) * block];
        for (col, &zj) in mat.chunks_exact(R).zip(z) {
            let wz = w * zj;
            for (a, c) in acc.iter_mut().zip(col) {
                *a += wz * c;
            }
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic values spread over many magnitudes (no test-only dependency needed).
    fn values(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let unit = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                unit * 10f64.powi(((s >> 5) % 9) as i32 - 4)
            })
            .collect()
    }

    #[test]
    fn every_version_gives_the_same_bits_as_the_plain_sum() {
        let (rows, cols, points) = (16, 15, 16);
        let block = rows * cols;
        let packed = values(block * points, 1);
        let z = values(cols, 2);
        let weights: Vec<(usize, f64)> = values(points, 3)
            .into_iter()
            .enumerate()
            .map(|(i, w)| (i, w.abs()))
            .collect();
        // The plain sum, written out in the documented order.
        let mut plain = [0.0; 16];
        for &(pt, w) in &weights {
            for j in 0..cols {
                for (k, a) in plain.iter_mut().enumerate() {
                    *a += (w * z[j]) * packed[pt * block + j * rows + k];
                }
            }
        }
        let bits = |v: &[f64; 16]| v.map(f64::to_bits);
        let dispatched = blend_columns::<16>(&packed, block, &weights, &z);
        assert_eq!(bits(&dispatched), bits(&plain));
        assert_eq!(
            bits(&blend_columns_baseline::<16>(&packed, block, &weights, &z)),
            bits(&plain)
        );
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX, checked just above.
            let avx = unsafe { blend_columns_avx::<16>(&packed, block, &weights, &z) };
            assert_eq!(bits(&avx), bits(&plain));
        } else {
            eprintln!("this CPU has no AVX: only the baseline version was compared");
        }
    }
}
