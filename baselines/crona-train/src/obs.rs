//! A batch's observations and state group as tensors on the device, and what the critic and
//! the belief loss read from the state group.

use std::collections::HashMap;

use anyhow::{Context, Result};
use crona_sim::env::{Batch, TensorData};
use tch::{Device, Kind, Tensor};

/// The observation of one step as tensors on the device.
pub(crate) struct StepObs {
    keys: HashMap<String, (Tensor, Vec<usize>)>,
    state: HashMap<String, Tensor>,
}

fn tensor_of(t: &crona_sim::env::Tensor) -> Tensor {
    let shape: Vec<i64> = t.spec.shape.iter().map(|&s| s as i64).collect();
    match &t.data {
        TensorData::F32(v) => Tensor::from_slice(v).view(shape.as_slice()),
        TensorData::U8(v) => Tensor::from_slice(v)
            .view(shape.as_slice())
            .to_kind(Kind::Float),
        TensorData::U32(v) => {
            let w: Vec<i64> = v.iter().map(|&x| x as i64).collect();
            Tensor::from_slice(&w).view(shape.as_slice())
        }
    }
}

impl StepObs {
    pub(crate) fn new(batch: &Batch, device: Device) -> StepObs {
        let keys = batch
            .observations
            .iter()
            .map(|t| {
                let agents = t.spec.agents.clone().unwrap_or_default();
                (
                    t.spec.name.clone(),
                    (tensor_of(t).to_device(device), agents),
                )
            })
            .collect();
        let state = batch
            .state
            .iter()
            .map(|t| (t.spec.name.clone(), tensor_of(t).to_device(device)))
            .collect();
        StepObs { keys, state }
    }

    pub(crate) fn agent(&self, key: &str, agent: usize) -> Option<Tensor> {
        let (t, agents) = self.keys.get(key)?;
        let i = agents.iter().position(|&a| a == agent)?;
        Some(t.select(1, i as i64))
    }

    pub(crate) fn state(&self, key: &str) -> Result<&Tensor> {
        self.state
            .get(key)
            .with_context(|| format!("the env's state group lacks `{key}`"))
    }

    /// No observation yet (before the first reset).
    pub(crate) fn empty() -> StepObs {
        StepObs {
            keys: HashMap::new(),
            state: HashMap::new(),
        }
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// State features for the critic `[N, S]`, positions divided by `s` (`position_scale`).
    pub(crate) fn state_features(&self, s: f64) -> Result<Tensor> {
        let obs = self;
        let ap = obs.state("agent_pose")?; // [N, A, 4]
        let th = ap.select(2, 2);
        let agents = Tensor::cat(
            &[
                ap.narrow(2, 0, 2) / s,
                th.cos().unsqueeze(2),
                th.sin().unsqueeze(2),
            ],
            2,
        )
        .flatten(1, -1);
        let tp = obs.state("target_position")? / s; // [N, 3, 2]
        let tc = obs.state("target_category")?; // [N, 3, 7]
        let tf = obs.state("target_found")?.unsqueeze(2);
        let tm = obs.state("target_mask")?.unsqueeze(2);
        let targets = Tensor::cat(&[tp, tc.shallow_clone(), tf, tm], 2).flatten(1, -1);
        let progress = obs.state("progress")?.shallow_clone();
        Ok(Tensor::cat(&[agents, targets, progress], 1))
    }

    /// The belief labels `(goal [N, A, 2] / s, category [N, A, 7], valid [N, A])` of `n` envs
    /// of `agents` agents.
    pub(crate) fn belief_labels(
        &self,
        s: f64,
        n: usize,
        agents: usize,
    ) -> Result<(Tensor, Tensor, Tensor)> {
        let obs = self;
        let goal = obs.state("belief_goal")? / s;
        let cat = obs.state("belief_category")?.shallow_clone();
        let found = obs.state("target_found")?;
        let mask = obs.state("target_mask")?;
        // Valid while some target is unfound (the goal label is the closest unfound one).
        let unfound = (mask * (found.ones_like() - found))
            .sum_dim_intlist(1, false, Kind::Float)
            .gt(0.0);
        let valid = unfound
            .to_kind(Kind::Float)
            .unsqueeze(1)
            .expand([n as i64, agents as i64], false);
        Ok((goal, cat, valid))
    }
}
