//! One rollout as the update reads it: per-step records stacked into `[N, T, ...]` tensors with
//! the GAE advantages and returns, and its serialisation as named tensors (the safetensors the
//! PyTorch reference and the benchmark read).

use std::collections::HashMap;

use anyhow::{Context, Result};
use tch::{Device, Tensor};

use crate::actor::AgentStep;
use crate::ppo;

/// One env step of a rollout: every agent's inputs and choice, the critic's inputs and value,
/// the belief labels, and what the env returned.
pub(crate) struct StepRecord {
    pub(crate) agents: Vec<AgentStep>,
    pub(crate) state: Tensor,
    pub(crate) goal_label: Tensor,
    pub(crate) cat_label: Tensor,
    pub(crate) label_valid: Tensor,
    pub(crate) ep: Tensor,
    pub(crate) value: Tensor,
    pub(crate) reward: Vec<f32>,
    pub(crate) done: Vec<f32>,
}

fn stack_t(xs: Vec<Tensor>) -> Tensor {
    // [T][N, ...] → [N, T, ...]
    Tensor::stack(&xs, 0).transpose(0, 1).contiguous()
}

/// A rollout ready for the update, `[N, T, ...]` (per agent where a field is a `Vec`).
pub struct RolloutTensors {
    pub t: i64,
    /// Per agent: (depth, audio, instruction, pose, prev_action, t, belief, action, logp).
    pub depth: Vec<Option<Tensor>>,
    pub audio: Vec<Option<Tensor>>,
    pub instruction: Vec<Option<Tensor>>,
    pub pose: Vec<Tensor>,
    pub prev_action: Vec<Tensor>,
    pub steps: Vec<Tensor>,
    pub belief: Vec<Option<Tensor>>,
    pub action: Vec<Tensor>,
    pub logp: Vec<Tensor>,
    pub state: Tensor,
    pub goal_label: Tensor,
    pub cat_label: Tensor,
    pub label_valid: Tensor,
    pub ep: Tensor,
    pub value: Tensor,
    pub adv: Tensor,
    pub ret: Tensor,
    pub prefix: Vec<Tensor>,
    pub prefix_ep: Tensor,
}

impl RolloutTensors {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        mut recs: Vec<StepRecord>,
        last_value: &Tensor,
        prefix: Vec<Tensor>,
        prefix_ep: Tensor,
        n: usize,
        gamma: f64,
        lambda: f64,
        device: Device,
    ) -> Result<RolloutTensors> {
        let t = recs.len() as i64;
        let agents = recs[0].agents.len();
        let mut rewards = Vec::new();
        let mut dones = Vec::new();
        let mut values = Vec::new();
        for r in &recs {
            rewards.extend_from_slice(&r.reward);
            dones.extend_from_slice(&r.done);
            let v: Vec<f32> = Vec::try_from(r.value.to_device(Device::Cpu))?;
            values.extend(v);
        }
        let last: Vec<f32> = Vec::try_from(last_value.to_device(Device::Cpu))?;
        let (adv, ret) = ppo::gae(
            &rewards,
            &dones,
            &values,
            &last,
            n,
            gamma as f32,
            lambda as f32,
        );
        let tn = |v: Vec<f32>| {
            Tensor::from_slice(&v)
                .view([t, n as i64])
                .transpose(0, 1)
                .contiguous()
                .to_device(device)
        };
        let mut per_agent: Vec<Vec<AgentStep>> = (0..agents).map(|_| Vec::new()).collect();
        let mut state = Vec::new();
        let mut goal = Vec::new();
        let mut cat = Vec::new();
        let mut valid = Vec::new();
        let mut ep = Vec::new();
        let mut value = Vec::new();
        for r in recs.drain(..) {
            for (a, s) in r.agents.into_iter().enumerate() {
                per_agent[a].push(s);
            }
            state.push(r.state);
            goal.push(r.goal_label);
            cat.push(r.cat_label);
            valid.push(r.label_valid);
            ep.push(r.ep);
            value.push(r.value);
        }
        let opt = |xs: Vec<Option<Tensor>>| -> Option<Tensor> {
            if xs.iter().all(|x| x.is_some()) && !xs.is_empty() {
                Some(stack_t(xs.into_iter().flatten().collect()))
            } else {
                None
            }
        };
        let mut ro = RolloutTensors {
            t,
            depth: vec![],
            audio: vec![],
            instruction: vec![],
            pose: vec![],
            prev_action: vec![],
            steps: vec![],
            belief: vec![],
            action: vec![],
            logp: vec![],
            state: stack_t(state),
            goal_label: stack_t(goal),
            cat_label: stack_t(cat),
            label_valid: stack_t(valid),
            ep: stack_t(ep),
            value: stack_t(value),
            adv: tn(adv),
            ret: tn(ret),
            prefix,
            prefix_ep,
        };
        for steps in per_agent {
            let mut d = vec![];
            let mut au = vec![];
            let mut ins = vec![];
            let mut po = vec![];
            let mut pa = vec![];
            let mut ts = vec![];
            let mut b = vec![];
            let mut ac = vec![];
            let mut lp = vec![];
            for s in steps {
                d.push(s.depth);
                au.push(s.audio);
                ins.push(s.instruction);
                po.push(s.pose);
                pa.push(s.prev_action);
                ts.push(s.t);
                b.push(s.belief);
                ac.push(s.action);
                lp.push(s.logp);
            }
            ro.depth.push(opt(d));
            ro.audio.push(opt(au));
            ro.instruction.push(opt(ins));
            ro.pose.push(stack_t(po));
            ro.prev_action.push(stack_t(pa));
            ro.steps.push(stack_t(ts));
            ro.belief.push(opt(b));
            ro.action.push(stack_t(ac));
            ro.logp.push(stack_t(lp));
        }
        Ok(ro)
    }
}

impl RolloutTensors {
    /// The inverse of [`RolloutTensors::named`]: a rollout read back from its tensors.
    pub fn from_named(
        named: Vec<(String, Tensor)>,
        agents: usize,
        device: Device,
    ) -> Result<RolloutTensors> {
        let mut map: HashMap<String, Tensor> = named
            .into_iter()
            .map(|(k, v)| (k, v.to_device(device)))
            .collect();
        let mut take = |k: &str| {
            map.remove(k)
                .with_context(|| format!("rollout lacks `{k}`"))
        };
        let mut ro = RolloutTensors {
            t: 0,
            depth: vec![],
            audio: vec![],
            instruction: vec![],
            pose: vec![],
            prev_action: vec![],
            steps: vec![],
            belief: vec![],
            action: vec![],
            logp: vec![],
            state: take("state")?,
            goal_label: take("goal_label")?,
            cat_label: take("cat_label")?,
            label_valid: take("label_valid")?,
            ep: take("ep")?,
            value: take("value")?,
            adv: take("adv")?,
            ret: take("ret")?,
            prefix: vec![],
            prefix_ep: take("prefix_ep")?,
        };
        ro.t = ro.adv.size()[1];
        for a in 0..agents {
            ro.depth.push(take(&format!("a{a}.depth")).ok());
            ro.audio.push(take(&format!("a{a}.audio")).ok());
            ro.instruction.push(take(&format!("a{a}.instruction")).ok());
            ro.belief.push(take(&format!("a{a}.belief")).ok());
            ro.pose.push(take(&format!("a{a}.pose"))?);
            ro.prev_action.push(take(&format!("a{a}.prev_action"))?);
            ro.steps.push(take(&format!("a{a}.steps"))?);
            ro.action.push(take(&format!("a{a}.action"))?);
            ro.logp.push(take(&format!("a{a}.logp"))?);
            ro.prefix.push(take(&format!("a{a}.prefix"))?);
        }
        Ok(ro)
    }

    /// The rollout's tensors by name (for the PyTorch reference and benchmark).
    pub fn named(&self) -> Vec<(String, Tensor)> {
        let mut out: Vec<(String, Tensor)> = Vec::new();
        let mut put = |k: String, t: &Tensor| out.push((k, t.to_device(Device::Cpu).contiguous()));
        for a in 0..self.pose.len() {
            for (name, t) in [
                ("depth", &self.depth[a]),
                ("audio", &self.audio[a]),
                ("instruction", &self.instruction[a]),
                ("belief", &self.belief[a]),
            ] {
                if let Some(t) = t {
                    put(format!("a{a}.{name}"), t);
                }
            }
            put(format!("a{a}.pose"), &self.pose[a]);
            put(format!("a{a}.prev_action"), &self.prev_action[a]);
            put(format!("a{a}.steps"), &self.steps[a]);
            put(format!("a{a}.action"), &self.action[a]);
            put(format!("a{a}.logp"), &self.logp[a]);
            put(format!("a{a}.prefix"), &self.prefix[a]);
        }
        for (name, t) in [
            ("state", &self.state),
            ("goal_label", &self.goal_label),
            ("cat_label", &self.cat_label),
            ("label_valid", &self.label_valid),
            ("ep", &self.ep),
            ("value", &self.value),
            ("adv", &self.adv),
            ("ret", &self.ret),
            ("prefix_ep", &self.prefix_ep),
        ] {
            put(name.to_string(), t);
        }
        out
    }
}
