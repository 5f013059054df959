//! PPO pieces as the paper's Method: GAE, the clipped surrogate (per agent, shared advantage),
//! the clipped value loss, the belief loss.

use tch::{Kind, Tensor};

/// GAE over `[T, N]` rewards / dones / values with the bootstrap value `[N]` after the last
/// step. `done[t]` ends the episode after step t (no bootstrap across it; truncation is
/// treated as termination, the pose carries t / horizon). Returns (advantages, returns).
pub fn gae(
    rewards: &[f32],
    dones: &[f32],
    values: &[f32],
    last_value: &[f32],
    n: usize,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let t_len = rewards.len() / n;
    let mut adv = vec![0.0f32; rewards.len()];
    let mut next_adv = vec![0.0f32; n];
    for t in (0..t_len).rev() {
        for i in 0..n {
            let k = t * n + i;
            let next_v = if t + 1 == t_len {
                last_value[i]
            } else {
                values[k + n]
            };
            let keep = 1.0 - dones[k];
            let delta = rewards[k] + gamma * keep * next_v - values[k];
            next_adv[i] = delta + gamma * lambda * keep * next_adv[i];
            adv[k] = next_adv[i];
        }
    }
    let ret = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, ret)
}

/// Clipped surrogate J without entropy: mean of min(ρA, clip(ρ, 1 ± ε)A).
pub fn surrogate(logp: &Tensor, old_logp: &Tensor, adv: &Tensor, clip: f64) -> Tensor {
    let ratio = (logp - old_logp).exp();
    let unclipped = &ratio * adv;
    let clipped = ratio.clamp(1.0 - clip, 1.0 + clip) * adv;
    unclipped.minimum(&clipped).mean(Kind::Float)
}

/// Clipped value loss: mean of max((V − R)², (clip(V, V_old ± ξ) − R)²).
pub fn value_loss(value: &Tensor, old_value: &Tensor, ret: &Tensor, clip: f64) -> Tensor {
    let clipped = old_value + (value - old_value).clamp(-clip, clip);
    let a = (value - ret).square();
    let b = (clipped - ret).square();
    a.maximum(&b).mean(Kind::Float)
}

/// Entropy of categorical logits `[.., A]` → `[..]`.
pub fn entropy(logits: &Tensor) -> Tensor {
    let logp = logits.log_softmax(-1, Kind::Float);
    -(logp.exp() * &logp).sum_dim_intlist(-1, false, Kind::Float)
}

/// The paper's belief loss per sample, averaged over valid samples:
/// ‖ĝ − g*‖² (when `goal` given) + Σ_c BCE(sigmoid(cat), y) (when `cat` given).
pub fn belief_loss(
    goal: Option<(&Tensor, &Tensor)>,
    cat: Option<(&Tensor, &Tensor)>,
    valid: &Tensor,
) -> Tensor {
    let mut per = Tensor::zeros(valid.size(), (Kind::Float, valid.device()));
    if let Some((pred, label)) = goal {
        per += (pred - label)
            .square()
            .sum_dim_intlist(-1, false, Kind::Float);
    }
    if let Some((logits, label)) = cat {
        // −[y log σ(x) + (1 − y) log(1 − σ(x))], in the stable form.
        let bce = logits.clamp_min(0.0) - logits * label + (-logits.abs()).exp().log1p();
        per += bce.sum_dim_intlist(-1, false, Kind::Float);
    }
    let denom = valid.sum(Kind::Float).clamp_min(1.0);
    (per * valid).sum(Kind::Float) / denom
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn naive_gae(r: &[f32], d: &[f32], v: &[f32], last: f32, g: f32, l: f32) -> Vec<f32> {
        // A_t = Σ_l (γλ)^l δ_{t+l}, stopping at episode ends.
        let t_len = r.len();
        let mut out = vec![0.0; t_len];
        #[allow(clippy::needless_range_loop)] // the formula's indices, as written
        for t in 0..t_len {
            let mut acc = 0.0f32;
            let mut coef = 1.0f32;
            for k in t..t_len {
                let next_v = if k + 1 == t_len { last } else { v[k + 1] };
                let delta = r[k] + g * (1.0 - d[k]) * next_v - v[k];
                acc += coef * delta;
                if d[k] != 0.0 {
                    break;
                }
                coef *= g * l;
            }
            out[t] = acc;
        }
        out
    }

    #[test]
    fn gae_equals_naive_loop() {
        let n = 3;
        let t_len = 17;
        let mut r = vec![0.0; n * t_len];
        let mut d = vec![0.0; n * t_len];
        let mut v = vec![0.0; n * t_len];
        for k in 0..n * t_len {
            r[k] = ((k * 37 % 11) as f32 - 5.0) * 0.1;
            v[k] = ((k * 13 % 7) as f32 - 3.0) * 0.2;
            d[k] = if k * 29 % 9 == 0 { 1.0 } else { 0.0 };
        }
        let last = [0.3, -0.2, 1.0];
        let (adv, ret) = gae(&r, &d, &v, &last, n, 0.99, 0.95);
        for i in 0..n {
            let col = |x: &[f32]| (0..t_len).map(|t| x[t * n + i]).collect::<Vec<_>>();
            let want = naive_gae(&col(&r), &col(&d), &col(&v), last[i], 0.99, 0.95);
            for t in 0..t_len {
                assert!((adv[t * n + i] - want[t]).abs() < 1e-5, "env {i} t {t}");
                assert!((ret[t * n + i] - (want[t] + v[t * n + i])).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn surrogate_clips_at_the_bounds() {
        let old = Tensor::from_slice(&[0.0f32, 0.0, 0.0, 0.0]);
        // ratios 1.5, 0.5, 1.1, 0.9
        let logp = Tensor::from_slice(&[1.5f32.ln(), 0.5f32.ln(), 1.1f32.ln(), 0.9f32.ln()])
            .set_requires_grad(true);
        let adv = Tensor::from_slice(&[1.0f32, -1.0, 1.0, -1.0]);
        let j = surrogate(&logp, &old, &adv, 0.2);
        // min(1.5, 1.2) = 1.2; min(-0.5, -0.8) = -0.8; 1.1; -0.9.
        let want = (1.2 - 0.8 + 1.1 - 0.9) / 4.0;
        assert!((f64::try_from(&j).unwrap() - want).abs() < 1e-6);
        j.backward();
        let g: Vec<f32> = Vec::try_from(logp.grad()).unwrap();
        // Clipped samples have zero gradient; the others ρA/4.
        assert_eq!(g[0], 0.0);
        assert_eq!(g[1], 0.0);
        assert!((g[2] - 1.1 / 4.0).abs() < 1e-6);
        assert!((g[3] + 0.9 / 4.0).abs() < 1e-6);
        // Exactly at the bound: still the same value from both branches.
        let at = Tensor::from_slice(&[1.2f32.ln()]);
        let j = surrogate(
            &at,
            &Tensor::from_slice(&[0.0f32]),
            &Tensor::from_slice(&[2.0f32]),
            0.2,
        );
        assert!((f64::try_from(&j).unwrap() - 2.4).abs() < 1e-5);
    }

    #[test]
    fn value_loss_clips_at_the_bounds() {
        let old = Tensor::from_slice(&[0.0f32, 0.0, 0.0]);
        let v = Tensor::from_slice(&[1.0f32, 0.1, -1.0]).set_requires_grad(true);
        let ret = Tensor::from_slice(&[2.0f32, 0.0, 0.0]);
        let l = value_loss(&v, &old, &ret, 0.25);
        // 1: max((1-2)², (0.25-2)²) = 3.0625; 2: max(0.01, 0.01) = 0.01; 3: max(1, 0.0625) = 1.
        let want = (3.0625 + 0.01 + 1.0) / 3.0;
        assert!((f64::try_from(&l).unwrap() - want).abs() < 1e-5);
        l.backward();
        let g: Vec<f32> = Vec::try_from(v.grad()).unwrap();
        assert_eq!(g[0], 0.0, "the clipped branch wins: no gradient");
        assert!((g[2] - (-2.0 / 3.0)).abs() < 1e-6);
    }

    #[test]
    fn belief_loss_matches_formula() {
        let pred = Tensor::from_slice(&[1.0f32, 2.0, 0.0, 0.0]).view([2, 2]);
        let label = Tensor::from_slice(&[0.0f32, 0.0, 1.0, 1.0]).view([2, 2]);
        let logits = Tensor::from_slice(&[0.0f32, 3.0]).view([2, 1]);
        let y = Tensor::from_slice(&[1.0f32, 0.0]).view([2, 1]);
        let valid = Tensor::from_slice(&[1.0f32, 0.0]);
        let l = belief_loss(Some((&pred, &label)), Some((&logits, &y)), &valid);
        let want = 5.0 + 2f64.ln();
        assert!((f64::try_from(&l).unwrap() - want).abs() < 1e-5);
    }
}
