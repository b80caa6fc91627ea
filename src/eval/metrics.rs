//! The text-to-motion metrics of Guo et al. 2022 (as the paper reports them), on evaluator
//! embeddings: R-precision, FID, MM-Dist, Diversity, MModality; and means with 95 % intervals.

use serde::Serialize;

use crate::rng::Rng;

/// A column of the evaluation tables. The variants are declared in the byte order of their
/// names, so a `BTreeMap<Metric, _>` lists them in the order reports have always had.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub enum Metric {
    /// Mean distance of random pairs of motions (closer to real motion's is better).
    #[serde(rename = "Diversity")]
    Diversity,
    /// Fréchet distance to real animal motion.
    #[serde(rename = "FID")]
    Fid,
    /// Mean distance of a motion to its prompt.
    #[serde(rename = "MM-Dist")]
    MmDist,
    /// Mean distance among one prompt's generations under different seeds.
    #[serde(rename = "MModality")]
    MModality,
    /// R-precision top 1.
    #[serde(rename = "R@1")]
    R1,
    /// R-precision top 2.
    #[serde(rename = "R@2")]
    R2,
    /// R-precision top 3.
    #[serde(rename = "R@3")]
    R3,
    /// Largest relative change of a bone's length.
    #[serde(rename = "bone error")]
    BoneError,
    /// Mean jerk, body heights per s³.
    #[serde(rename = "jitter")]
    Jitter,
    /// Mean depth of the lowest paw under the floor, cm.
    #[serde(rename = "penetration cm")]
    PenetrationCm,
    /// Horizontal speed of paws in contact, body heights per second.
    #[serde(rename = "skate")]
    Skate,
    /// Prompts that fell back to the text-only rollout, percent.
    #[serde(rename = "text-only %")]
    TextOnlyPercent,
}

/// Which way a metric is better.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Better {
    /// Higher values are better.
    Higher,
    /// Lower values are better.
    Lower,
    /// Closer to real motion's value is better.
    CloserToReal,
    /// A diagnostic, neither.
    Neither,
}

impl Metric {
    /// The table columns, in the order the reports show them.
    pub const COLUMNS: [Metric; 12] = [
        Metric::R1,
        Metric::R2,
        Metric::R3,
        Metric::Fid,
        Metric::MmDist,
        Metric::Diversity,
        Metric::MModality,
        Metric::Skate,
        Metric::PenetrationCm,
        Metric::Jitter,
        Metric::BoneError,
        Metric::TextOnlyPercent,
    ];

    /// The name in reports and JSON (`"R@3"`, `"MM-Dist"`).
    pub fn name(self) -> &'static str {
        match self {
            Metric::Diversity => "Diversity",
            Metric::Fid => "FID",
            Metric::MmDist => "MM-Dist",
            Metric::MModality => "MModality",
            Metric::R1 => "R@1",
            Metric::R2 => "R@2",
            Metric::R3 => "R@3",
            Metric::BoneError => "bone error",
            Metric::Jitter => "jitter",
            Metric::PenetrationCm => "penetration cm",
            Metric::Skate => "skate",
            Metric::TextOnlyPercent => "text-only %",
        }
    }

    /// Which way it is better.
    pub fn better(self) -> Better {
        match self {
            Metric::R1 | Metric::R2 | Metric::R3 | Metric::MModality => Better::Higher,
            Metric::Fid
            | Metric::MmDist
            | Metric::Skate
            | Metric::PenetrationCm
            | Metric::Jitter
            | Metric::BoneError => Better::Lower,
            Metric::Diversity => Better::CloserToReal,
            Metric::TextOnlyPercent => Better::Neither,
        }
    }

    /// The arrow of a table heading: ↑, ↓, → (towards real motion) or nothing.
    pub fn arrow(self) -> &'static str {
        match self.better() {
            Better::Higher => "↑",
            Better::Lower => "↓",
            Better::CloserToReal => "→",
            Better::Neither => "",
        }
    }
}

/// Euclidean distance.
pub fn distance(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| ((x - y) as f64).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// R-precision top-1, 2, 3: motions and their texts are shuffled into batches of `batch`; each
/// motion's own text is ranked among the batch's texts by distance. Incomplete last batches are
/// left out (as in Guo et al.). Returns fractions.
pub fn r_precision(
    motions: &[Vec<f32>],
    texts: &[Vec<f32>],
    batch: usize,
    rng: &mut Rng,
) -> [f64; 3] {
    let n = motions.len();
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        order.swap(i, rng.below(i + 1));
    }
    let (mut hits, mut count) = ([0usize; 3], 0usize);
    for chunk in order.chunks(batch).filter(|c| c.len() == batch) {
        for &i in chunk {
            let own = distance(&motions[i], &texts[i]);
            let better = chunk
                .iter()
                .filter(|&&j| j != i && distance(&motions[i], &texts[j]) < own)
                .count();
            for (k, h) in hits.iter_mut().enumerate() {
                if better <= k {
                    *h += 1;
                }
            }
            count += 1;
        }
    }
    hits.map(|h| h as f64 / count.max(1) as f64)
}

/// Mean distance between each motion and its text.
pub fn mm_dist(motions: &[Vec<f32>], texts: &[Vec<f32>]) -> f64 {
    let n = motions.len().max(1) as f64;
    motions
        .iter()
        .zip(texts)
        .map(|(m, t)| distance(m, t))
        .sum::<f64>()
        / n
}

/// Mean distance of `pairs` random pairs of motions.
pub fn diversity(motions: &[Vec<f32>], pairs: usize, rng: &mut Rng) -> f64 {
    let n = motions.len();
    if n < 2 {
        return 0.0;
    }
    let mut sum = 0.0;
    for _ in 0..pairs {
        let a = rng.below(n);
        let mut b = rng.below(n - 1);
        if b >= a {
            b += 1;
        }
        sum += distance(&motions[a], &motions[b]);
    }
    sum / pairs as f64
}

/// Mean pairwise distance among the generations of each text, averaged over texts (each group
/// holds the embeddings of one text's generations under different seeds).
pub fn multimodality(groups: &[Vec<Vec<f32>>]) -> f64 {
    let mut per_text = Vec::new();
    for g in groups.iter().filter(|g| g.len() >= 2) {
        let mut sum = 0.0;
        let mut count = 0;
        for i in 0..g.len() {
            for j in i + 1..g.len() {
                sum += distance(&g[i], &g[j]);
                count += 1;
            }
        }
        per_text.push(sum / count as f64);
    }
    per_text.iter().sum::<f64>() / per_text.len().max(1) as f64
}

/// Mean and covariance (row-major `d × d`) of `x`.
fn moments(x: &[Vec<f32>]) -> (Vec<f64>, Vec<f64>) {
    let d = x.first().map_or(0, Vec::len);
    let n = x.len().max(1) as f64;
    let mut mean = vec![0.0; d];
    for v in x {
        for (m, a) in mean.iter_mut().zip(v) {
            *m += *a as f64 / n;
        }
    }
    let mut cov = vec![0.0; d * d];
    for v in x {
        for i in 0..d {
            let a = v[i] as f64 - mean[i];
            for j in 0..d {
                cov[i * d + j] += a * (v[j] as f64 - mean[j]) / (n - 1.0).max(1.0);
            }
        }
    }
    (mean, cov)
}

/// Eigenvalues and eigenvectors (columns, row-major) of a symmetric `d × d` matrix by cyclic
/// Jacobi rotations.
pub fn symmetric_eigen(a: &[f64], d: usize) -> (Vec<f64>, Vec<f64>) {
    let mut a = a.to_vec();
    let mut v = vec![0.0; d * d];
    for i in 0..d {
        v[i * d + i] = 1.0;
    }
    for _ in 0..100 {
        let off: f64 = (0..d)
            .flat_map(|i| (0..d).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * d + j].powi(2))
            .sum();
        if off < 1e-22 {
            break;
        }
        for p in 0..d {
            for q in p + 1..d {
                let apq = a[p * d + q];
                if apq.abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q * d + q] - a[p * d + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..d {
                    let (akp, akq) = (a[k * d + p], a[k * d + q]);
                    a[k * d + p] = c * akp - s * akq;
                    a[k * d + q] = s * akp + c * akq;
                }
                for k in 0..d {
                    let (apk, aqk) = (a[p * d + k], a[q * d + k]);
                    a[p * d + k] = c * apk - s * aqk;
                    a[q * d + k] = s * apk + c * aqk;
                }
                for k in 0..d {
                    let (vkp, vkq) = (v[k * d + p], v[k * d + q]);
                    v[k * d + p] = c * vkp - s * vkq;
                    v[k * d + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..d).map(|i| a[i * d + i]).collect(), v)
}

fn matmul(a: &[f64], b: &[f64], d: usize) -> Vec<f64> {
    let mut out = vec![0.0; d * d];
    for i in 0..d {
        for k in 0..d {
            let x = a[i * d + k];
            for j in 0..d {
                out[i * d + j] += x * b[k * d + j];
            }
        }
    }
    out
}

/// Fréchet distance between Gaussians fitted to `a` and `b`:
/// `|μa − μb|² + tr(Σa + Σb − 2 (Σa^½ Σb Σa^½)^½)`.
pub fn fid(a: &[Vec<f32>], b: &[Vec<f32>]) -> f64 {
    let (ma, ca) = moments(a);
    let (mb, cb) = moments(b);
    let d = ma.len();
    let (vals, vecs) = symmetric_eigen(&ca, d);
    let mut root = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..d {
            root[i * d + j] = (0..d)
                .map(|k| vecs[i * d + k] * vals[k].max(0.0).sqrt() * vecs[j * d + k])
                .sum();
        }
    }
    let m = matmul(&matmul(&root, &cb, d), &root, d);
    let (ev, _) = symmetric_eigen(&m, d);
    let cross: f64 = ev.iter().map(|l| l.max(0.0).sqrt()).sum();
    let mean: f64 = ma.iter().zip(&mb).map(|(x, y)| (x - y).powi(2)).sum();
    let trace: f64 = (0..d).map(|i| ca[i * d + i] + cb[i * d + i]).sum();
    (mean + trace - 2.0 * cross).max(0.0)
}

/// Mean and half-width of the 95 % confidence interval (1.96 σ / √n) of `values`.
pub fn mean_ci(values: &[f64]) -> (f64, f64) {
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (mean, 1.96 * var.sqrt() / n.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_sort_as_their_names() {
        let mut by_name = Metric::COLUMNS;
        by_name.sort_by_key(|m| m.name());
        let mut by_variant = Metric::COLUMNS;
        by_variant.sort();
        assert_eq!(by_name, by_variant);
        for m in Metric::COLUMNS {
            assert_eq!(serde_json::to_value(m).unwrap(), m.name());
        }
    }

    #[test]
    fn fid_is_zero_for_equal_sets_and_grows_with_a_shift() {
        let mut rng = Rng(3);
        let x: Vec<Vec<f32>> = (0..200)
            .map(|_| {
                (0..4)
                    .map(|_| (rng.next_u64() % 1000) as f32 / 1000.0)
                    .collect()
            })
            .collect();
        assert!(fid(&x, &x) < 1e-9);
        let shifted: Vec<Vec<f32>> = x
            .iter()
            .map(|v| v.iter().map(|a| a + 1.0).collect())
            .collect();
        assert!((fid(&x, &shifted) - 4.0).abs() < 1e-6);
        let (vals, _) = symmetric_eigen(&[2.0, 1.0, 1.0, 2.0], 2);
        let mut v = vals.clone();
        v.sort_by(f64::total_cmp);
        assert!((v[0] - 1.0).abs() < 1e-12 && (v[1] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn r_precision_finds_matched_pairs() {
        let m: Vec<Vec<f32>> = (0..64).map(|i| vec![i as f32, 0.0]).collect();
        let mut rng = Rng(1);
        assert_eq!(r_precision(&m, &m, 32, &mut rng), [1.0, 1.0, 1.0]);
        let shuffled: Vec<Vec<f32>> = m.iter().rev().cloned().collect();
        assert!(r_precision(&m, &shuffled, 32, &mut rng)[0] < 0.5);
    }
}
