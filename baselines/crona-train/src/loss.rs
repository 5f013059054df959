//! The PPO loss of one mini-batch of a rollout with the current weights: every agent's clipped
//! surrogate and entropy, the centralized critic's clipped value loss and the belief loss,
//! combined as the paper's total (the formulas are in [`crate::ppo`]).

use tch::{Kind, Tensor};

use crate::config::TrainConfig;
use crate::model::{self, AgentObs, TeamNet};
use crate::ppo;
use crate::rollout::RolloutTensors;

/// Losses of one mini-batch.
pub struct Losses {
    pub total: Tensor,
    pub policy: Tensor,
    pub value: Tensor,
    pub belief: Tensor,
    pub entropy: Tensor,
    pub approx_kl: Tensor,
}

fn flat2(x: &Tensor) -> Tensor {
    x.flatten(0, 1)
}

/// Losses of `team` on envs `idx` of the rollout (the mini-batch's envs; `idx` on the device
/// the rollout is on).
// `a = a + b` keeps the loss sums out-of-place (autograd graph as written).
#[allow(clippy::assign_op_pattern)]
pub fn losses(team: &TeamNet, config: &TrainConfig, ro: &RolloutTensors, idx: &Tensor) -> Losses {
    let m = &config.model;
    let p = &config.ppo;
    let device = idx.device();
    let agents = ro.pose.len();
    let window = m.cache_len;
    let sel = |x: &Tensor| x.index_select(0, idx);
    let nb = idx.size()[0];
    let t = ro.t;
    let adv = sel(&ro.adv);
    let adv = if p.normalize_advantage {
        (&adv - adv.mean(Kind::Float)) / (adv.std(true) + 1e-8)
    } else {
        adv
    };
    let mut zhs = Vec::new();
    let mut bs = Vec::new();
    let mut j_sum = Tensor::zeros([], (Kind::Float, device));
    let mut ent_sum = Tensor::zeros([], (Kind::Float, device));
    let mut kl_sum = Tensor::zeros([], (Kind::Float, device));
    let mut bel_sum = Tensor::zeros([], (Kind::Float, device));
    for a in 0..agents {
        let net = team.agent(a);
        let depth = ro.depth[a].as_ref().map(|x| flat2(&sel(x)));
        let audio = ro.audio[a].as_ref().map(|x| flat2(&sel(x)));
        let instruction = ro.instruction[a].as_ref().map(|x| flat2(&sel(x)));
        let pose = flat2(&sel(&ro.pose[a]));
        let prev = flat2(&sel(&ro.prev_action[a]));
        let steps = flat2(&sel(&ro.steps[a]));
        let o = AgentObs {
            depth: depth.as_ref(),
            audio: audio.as_ref(),
            instruction: instruction.as_ref(),
            pose: &pose,
            prev_action: &prev,
        };
        let tok =
            (net.embed_obs(&o) + model::step_encoding(&steps, m.d_model)).view([nb, t, m.d_model]);
        let prefix = sel(&ro.prefix[a]);
        let seq = Tensor::cat(&[prefix, tok], 1);
        let ep = Tensor::cat(&[sel(&ro.prefix_ep), sel(&ro.ep)], 1);
        let zh = model::history_sequence(net, &seq, &ep, t, window);
        let belief = ro.belief[a].as_ref().map(&sel);
        let logits = net.logits(&zh, belief.as_ref());
        let logp_all = logits.log_softmax(-1, Kind::Float);
        let action = sel(&ro.action[a]);
        let logp = logp_all
            .gather(-1, &action.unsqueeze(-1), false)
            .squeeze_dim(-1);
        let old = sel(&ro.logp[a]);
        let ent = ppo::entropy(&logits).mean(Kind::Float);
        j_sum = j_sum + ppo::surrogate(&logp, &old, &adv, p.clip) + &ent * p.entropy;
        ent_sum = ent_sum + ent;
        kl_sum = kl_sum + (&old - &logp).mean(Kind::Float).detach();
        if let (Some(bp), Some(au)) = (&net.belief, audio.as_ref()) {
            let (goal, cat) = bp.forward(au);
            let gl = flat2(&sel(&ro.goal_label)).select(1, a as i64);
            let cl = flat2(&sel(&ro.cat_label)).select(1, a as i64);
            let valid = flat2(&sel(&ro.label_valid)).select(1, a as i64);
            let l = ppo::belief_loss(
                m.location_belief.then_some((&goal, &gl)),
                m.category_belief.then_some((&cat, &cl)),
                &valid,
            );
            bel_sum = bel_sum + l;
        }
        zhs.push(zh);
        bs.push(belief);
    }
    let value = team.value(&zhs, &bs, &sel(&ro.state));
    let lv = ppo::value_loss(&value, &sel(&ro.value), &sel(&ro.ret), p.value_clip);
    let n_agents = agents as f64;
    let total = -(&j_sum * p.mu) + &lv * ((1.0 - p.mu) / n_agents) + &bel_sum * m.belief_coef;
    Losses {
        total,
        policy: -j_sum.detach(),
        value: lv.detach(),
        belief: bel_sum.detach(),
        entropy: ent_sum.detach() / n_agents,
        approx_kl: kl_sum / n_agents,
    }
}
