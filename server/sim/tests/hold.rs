//! `VecEnv::step_holding`: a held env stands still (its rows, audio streams and episode as
//! they were, reward and flags zero) and then goes on exactly as if that step had not
//! happened; the other envs step as without the hold.
#![allow(clippy::unwrap_used)]

use crona_sim::env::{Batch, EnvConfig, EnvError, SimVecEnv, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::TeamPreset;

/// What env `i` shows in a batch.
#[derive(Clone, Debug, PartialEq)]
struct Row {
    observations: Vec<u8>,
    reward: f32,
    flags: [u8; 2],
    collided: Vec<u8>,
    episode_id: u32,
}

fn row(batch: &Batch, i: usize) -> Row {
    let a = batch.collided.len() / batch.reward.len();
    let mut observations = Vec::new();
    for t in &batch.observations {
        let per = t.spec.per_env() * t.spec.dtype.size();
        observations.extend_from_slice(&t.as_bytes()[i * per..(i + 1) * per]);
    }
    Row {
        observations,
        reward: batch.reward[i],
        flags: [batch.terminated[i], batch.truncated[i]],
        collided: batch.collided[i * a..(i + 1) * a].to_vec(),
        episode_id: batch.episode_id[i],
    }
}

fn config(envs: usize) -> EnvConfig {
    // Hearing, seeing and reading agents: every kind of row and the audio streams.
    let mut config = EnvConfig::new("studio", envs, TeamPreset::Crona.agents());
    config.seed = 21;
    // Short episodes: holds land on the step after an episode ended too (NEXT_STEP's case).
    config.horizon = Some(6);
    config
}

#[test]
fn a_held_env_stands_still_and_then_goes_on_as_if_unheld() {
    let (n, a) = (3, 2);
    let mut held = SimVecEnv::new(&config(n)).unwrap();
    let mut free = SimVecEnv::new(&config(n)).unwrap();
    // Env 0 of three plays what a one-env env with the same seed plays (its own stream).
    let mut alone = SimVecEnv::new(&config(1)).unwrap();
    held.reset(None).unwrap();
    free.reset(None).unwrap();
    let mut shown = row(alone.reset(None).unwrap(), 0);
    let mut policy = RandomPolicy::new(8);
    let mut actions = vec![0u8; n * a];
    let (mut holds, mut ended) = (0, 0);
    for step in 0..60 {
        policy.act(&mut actions);
        let hold = [step % 4 == 2, false, false];
        let batch = held.step_holding(&actions, &hold).unwrap().clone();
        if hold[0] {
            holds += 1;
            // Standing still: what it showed, with reward, flags and collisions zero.
            let expected = Row {
                reward: 0.0,
                flags: [0, 0],
                collided: vec![0; a],
                ..shown.clone()
            };
            assert_eq!(row(&batch, 0), expected, "step {step}: the held env moved");
        } else {
            shown = row(alone.step(&actions[..a]).unwrap(), 0);
            ended += usize::from(shown.flags != [0, 0]);
            assert_eq!(row(&batch, 0), shown, "step {step}: env 0 after its holds");
        }
        let free_batch = free.step(&actions).unwrap();
        for i in 1..n {
            assert_eq!(row(&batch, i), row(free_batch, i), "step {step}: env {i}");
        }
    }
    assert!(
        holds >= 10 && ended >= 3,
        "{holds} holds, {ended} episodes ended"
    );
}

#[test]
fn a_hold_mask_of_the_wrong_length_is_a_typed_error() {
    let mut env = SimVecEnv::new(&config(3)).unwrap();
    let actions = vec![1u8; 6];
    assert!(matches!(
        env.step_holding(&actions, &[false; 3]),
        Err(EnvError::NotReset)
    ));
    env.reset(None).unwrap();
    let e = env.step_holding(&actions, &[false; 2]).unwrap_err();
    assert!(
        e.to_string().contains("hold") && e.to_string().contains("3"),
        "{e}"
    );
}

/// A wrapper that has not said what holding means gets the trait's refusal, before anything
/// moves.
#[test]
fn a_backend_without_holding_refuses_it() {
    struct Plain(SimVecEnv);
    impl VecEnv for Plain {
        fn spec(&self) -> &crona_sim::env::EnvSpec {
            self.0.spec()
        }
        fn reset(&mut self, seed: Option<u64>) -> Result<&Batch, EnvError> {
            self.0.reset(seed)
        }
        fn step(&mut self, actions: &[u8]) -> Result<&Batch, EnvError> {
            self.0.step(actions)
        }
    }
    let mut env = Plain(SimVecEnv::new(&config(2)).unwrap());
    env.reset(None).unwrap();
    let dynamic: &mut dyn VecEnv = &mut env;
    let e = dynamic.step_holding(&[1; 4], &[false; 2]).unwrap_err();
    assert!(matches!(e, EnvError::Forbidden(_)), "{e}");
    assert_eq!(env.0.runner(0).t(), 0, "nothing moved");
}
