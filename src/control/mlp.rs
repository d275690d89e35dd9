//! A small dense network (by default 2 hidden layers of 20 tanh neurons and a linear output, as
//! in the paper's compensator) with input and output normalization, serde JSON weights, and
//! allocation-free inference (widths up to [`MAX_WIDTH`]).

use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};

/// The widest layer inference supports without allocating.
pub const MAX_WIDTH: usize = 128;

/// One dense layer `y = W x + b` (`W` row-major, `outputs x inputs`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// Inputs.
    pub inputs: usize,
    /// Outputs.
    pub outputs: usize,
    /// Weights, row-major `outputs x inputs`.
    pub weights: Vec<f64>,
    /// Biases.
    pub biases: Vec<f64>,
}

/// The network: tanh hidden layers, a linear output layer, and affine normalization of the
/// inputs (`(x - in_mean) / in_std`) and outputs (`y = out_mean + out_std * net`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mlp {
    /// The layers, input to output.
    pub layers: Vec<Layer>,
    /// Input means.
    pub in_mean: Vec<f64>,
    /// Input standard deviations.
    pub in_std: Vec<f64>,
    /// Output means.
    pub out_mean: Vec<f64>,
    /// Output standard deviations.
    pub out_std: Vec<f64>,
}

/// The largest weight or bias a network may have (trained ones on normalized data stay far below;
/// a file beyond it is corrupt or hostile, and its outputs would overflow).
pub const MAX_WEIGHT: f64 = 1e6;
/// The smallest standard deviation of the normalization (a smaller one divides inputs by
/// almost nothing: an input scaled by 1/5e-324 is infinite).
pub const MIN_STD: f64 = 1e-12;
/// The largest normalization mean or standard deviation, in the units of the data.
pub const MAX_SCALE: f64 = 1e12;

impl Mlp {
    /// A network with `sizes = [inputs, hidden..., outputs]`, weights drawn by Xavier-uniform
    /// initialization from `seed`, identity normalization.
    pub fn new(sizes: &[usize], seed: u64) -> Result<Self> {
        use rand::{RngExt, SeedableRng};
        if sizes.len() < 2 || sizes.iter().any(|s| *s == 0 || *s > MAX_WIDTH) {
            return Err(GimbalError::config(
                "sizes",
                format!("need at least [inputs, outputs], each in 1..={MAX_WIDTH}"),
            ));
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let layers = sizes
            .windows(2)
            .map(|w| {
                let lim = (6.0 / (w[0] + w[1]) as f64).sqrt();
                Layer {
                    inputs: w[0],
                    outputs: w[1],
                    weights: (0..w[0] * w[1])
                        .map(|_| lim * (2.0 * rng.random::<f64>() - 1.0))
                        .collect(),
                    biases: vec![0.0; w[1]],
                }
            })
            .collect();
        let (n_in, n_out) = (sizes[0], sizes[sizes.len() - 1]);
        Ok(Self {
            layers,
            in_mean: vec![0.0; n_in],
            in_std: vec![1.0; n_in],
            out_mean: vec![0.0; n_out],
            out_std: vec![1.0; n_out],
        })
    }

    /// Number of inputs.
    pub fn inputs(&self) -> usize {
        self.layers.first().map_or(0, |l| l.inputs)
    }
    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        self.layers.last().map_or(0, |l| l.outputs)
    }
    /// Number of trainable parameters.
    pub fn n_params(&self) -> usize {
        self.layers.iter().map(|l| l.weights.len() + l.biases.len()).sum()
    }

    /// Validate shapes and finiteness.
    pub fn validate(&self) -> Result<()> {
        if self.layers.is_empty() {
            return Err(GimbalError::config("layers", "at least one layer"));
        }
        for (i, l) in self.layers.iter().enumerate() {
            if l.weights.len() != l.inputs * l.outputs
                || l.biases.len() != l.outputs
                || l.inputs == 0
                || l.outputs == 0
                || l.inputs > MAX_WIDTH
                || l.outputs > MAX_WIDTH
            {
                return Err(GimbalError::config(
                    format!("layers[{i}]"),
                    "weights must be outputs x inputs, biases outputs long, widths within 1..=128",
                ));
            }
            if i > 0 && self.layers[i - 1].outputs != l.inputs {
                return Err(GimbalError::config(
                    format!("layers[{i}].inputs"),
                    "must equal the previous layer's outputs",
                ));
            }
            if !l
                .weights
                .iter()
                .chain(&l.biases)
                .all(|v| v.is_finite() && v.abs() <= MAX_WEIGHT)
            {
                return Err(GimbalError::config(
                    format!("layers[{i}]"),
                    format!("weights and biases must be finite and at most {MAX_WEIGHT:e} in magnitude"),
                ));
            }
        }
        let (ni, no) = (self.inputs(), self.outputs());
        for (name, v, n) in [
            ("in_mean", &self.in_mean, ni),
            ("in_std", &self.in_std, ni),
            ("out_mean", &self.out_mean, no),
            ("out_std", &self.out_std, no),
        ] {
            if v.len() != n || !v.iter().all(|x| x.is_finite()) {
                return Err(GimbalError::config(name, format!("needs {n} finite values")));
            }
        }
        for (name, v) in [("in_std", &self.in_std), ("out_std", &self.out_std)] {
            if v.iter().any(|s| !(MIN_STD..=MAX_SCALE).contains(s)) {
                return Err(GimbalError::config(
                    name,
                    format!("standard deviations must be in [{MIN_STD:e}, {MAX_SCALE:e}]"),
                ));
            }
        }
        for (name, v) in [("in_mean", &self.in_mean), ("out_mean", &self.out_mean)] {
            if v.iter().any(|m| m.abs() > MAX_SCALE) {
                return Err(GimbalError::config(
                    name,
                    format!("means must be at most {MAX_SCALE:e} in magnitude"),
                ));
            }
        }
        Ok(())
    }

    /// From JSON (validated).
    pub fn from_json(s: &str) -> Result<Self> {
        let m: Self = crate::config::from_json_named(s)?;
        m.validate()?;
        Ok(m)
    }

    /// To JSON (floats round-trip exactly).
    pub fn to_json(&self) -> String {
        crate::config::to_string(self)
    }

    /// The raw network on normalized inputs `x` (no normalization), writing `out`.
    pub fn forward_normalized(&self, x: &[f64], out: &mut [f64]) {
        let mut a = [0.0; MAX_WIDTH];
        let mut b = [0.0; MAX_WIDTH];
        a[..x.len()].copy_from_slice(x);
        let last = self.layers.len() - 1;
        for (li, l) in self.layers.iter().enumerate() {
            for (o, bo) in b.iter_mut().enumerate().take(l.outputs) {
                let row = &l.weights[o * l.inputs..(o + 1) * l.inputs];
                let mut s = l.biases[o];
                for (w, v) in row.iter().zip(&a[..l.inputs]) {
                    s += w * v;
                }
                *bo = if li == last { s } else { s.tanh() };
            }
            std::mem::swap(&mut a, &mut b);
        }
        out.copy_from_slice(&a[..self.outputs()]);
    }

    /// Predict `y` for raw inputs `x` (normalization applied), allocation-free.
    pub fn predict(&self, x: &[f64], y: &mut [f64]) {
        let mut xn = [0.0; MAX_WIDTH];
        for i in 0..x.len() {
            xn[i] = (x[i] - self.in_mean[i]) / self.in_std[i];
        }
        self.forward_normalized(&xn[..x.len()], y);
        for (k, v) in y.iter_mut().enumerate() {
            *v = self.out_mean[k] + self.out_std[k] * *v;
        }
    }

    /// All parameters as one vector (layer by layer: weights, then biases).
    pub fn params(&self) -> Vec<f64> {
        self.layers
            .iter()
            .flat_map(|l| l.weights.iter().chain(&l.biases).copied())
            .collect()
    }

    /// Set all parameters from one vector (the layout of [`Mlp::params`]).
    pub fn set_params(&mut self, p: &[f64]) {
        let mut k = 0;
        for l in &mut self.layers {
            let (nw, nb) = (l.weights.len(), l.biases.len());
            l.weights.copy_from_slice(&p[k..k + nw]);
            k += nw;
            l.biases.copy_from_slice(&p[k..k + nb]);
            k += nb;
        }
    }

    /// The normalized outputs at normalized input `x` and their Jacobian with respect to the
    /// parameters: `jac[o * n_params + p] = d out_o / d param_p` (backpropagation).
    pub fn jacobian(&self, x: &[f64], out: &mut [f64], jac: &mut [f64]) {
        let n_params = self.n_params();
        // forward, keeping activations
        let mut acts: Vec<Vec<f64>> = Vec::with_capacity(self.layers.len() + 1);
        acts.push(x.to_vec());
        let last = self.layers.len() - 1;
        for (li, l) in self.layers.iter().enumerate() {
            let prev = &acts[li];
            let a: Vec<f64> = (0..l.outputs)
                .map(|o| {
                    let row = &l.weights[o * l.inputs..(o + 1) * l.inputs];
                    let s = row
                        .iter()
                        .zip(&prev[..l.inputs])
                        .fold(l.biases[o], |s, (w, v)| s + w * v);
                    if li == last {
                        s
                    } else {
                        s.tanh()
                    }
                })
                .collect();
            acts.push(a);
        }
        out.copy_from_slice(&acts[self.layers.len()]);
        // parameter offsets per layer
        let mut offsets = Vec::with_capacity(self.layers.len());
        let mut k = 0;
        for l in &self.layers {
            offsets.push(k);
            k += l.weights.len() + l.biases.len();
        }
        jac[..self.outputs() * n_params].fill(0.0);
        for o in 0..self.outputs() {
            // delta = d out_o / d (pre-activation) of the current layer
            let mut delta: Vec<f64> = (0..self.outputs()).map(|j| if j == o { 1.0 } else { 0.0 }).collect();
            for li in (0..self.layers.len()).rev() {
                let l = &self.layers[li];
                let input = &acts[li];
                let row = &mut jac[o * n_params..(o + 1) * n_params];
                let off = offsets[li];
                for (j, &dj) in delta.iter().enumerate().take(l.outputs) {
                    for (i, &xi) in input.iter().enumerate().take(l.inputs) {
                        row[off + j * l.inputs + i] = dj * xi;
                    }
                    row[off + l.weights.len() + j] = dj;
                }
                if li > 0 {
                    let mut next = vec![0.0; l.inputs];
                    for i in 0..l.inputs {
                        let s = delta
                            .iter()
                            .take(l.outputs)
                            .enumerate()
                            .fold(0.0, |s, (j, dj)| s + l.weights[j * l.inputs + i] * dj);
                        let a = input[i]; // tanh output of the previous layer
                        next[i] = s * (1.0 - a * a);
                    }
                    delta = next;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut m = Mlp::new(&[3, 5, 4, 2], 1).unwrap();
        let p0 = m.params();
        let x = [0.3, -0.7, 1.1];
        let np = m.n_params();
        let mut out = [0.0; 2];
        let mut jac = vec![0.0; 2 * np];
        m.jacobian(&x, &mut out, &mut jac);
        let mut fwd = [0.0; 2];
        m.forward_normalized(&x, &mut fwd);
        assert_eq!(out, fwd);
        let h = 1e-6;
        for p in 0..np {
            let mut q = p0.clone();
            q[p] += h;
            m.set_params(&q);
            let mut a = [0.0; 2];
            m.forward_normalized(&x, &mut a);
            q[p] -= 2.0 * h;
            m.set_params(&q);
            let mut b = [0.0; 2];
            m.forward_normalized(&x, &mut b);
            for o in 0..2 {
                let fd = (a[o] - b[o]) / (2.0 * h);
                assert!(
                    (fd - jac[o * np + p]).abs() < 1e-7,
                    "param {p} output {o}: {fd} vs {}",
                    jac[o * np + p]
                );
            }
        }
    }

    #[test]
    fn json_round_trip_is_bitwise() {
        let mut m = Mlp::new(&[6, 20, 20, 2], 3).unwrap();
        m.in_mean = vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
        m.in_std = vec![1.5; 6];
        m.out_std = vec![0.01, 0.02];
        let back = Mlp::from_json(&m.to_json()).unwrap();
        assert_eq!(back, m);
        let x = [0.1, -0.3, 0.02, 0.5, 0.01, -0.2];
        let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
        m.predict(&x, &mut a);
        back.predict(&x, &mut b);
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
}
