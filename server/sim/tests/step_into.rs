//! `SimVecEnv::step_into`: stepping into caller-owned buffers gives, byte for byte, what the
//! batch's own tensors hold, switching between the two paths included; wrong buffers are a
//! typed error.
#![allow(clippy::unwrap_used)]

use crona_sim::env::{
    Batch, EnvConfig, EnvError, ObservationsMut, SimVecEnv, Tensor, TensorData, TensorMut, VecEnv,
};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::TeamPreset;

/// Caller-owned copies of a batch's tensors (observations, final observations, state).
struct Buffers {
    observations: Vec<Tensor>,
    finals: Vec<Tensor>,
    state: Vec<Tensor>,
}

impl Buffers {
    /// Buffers shaped like `batch`'s, filled with a pattern that no pass writes (so a row the
    /// pass skips shows).
    fn like(batch: &Batch) -> Buffers {
        let filled = |tensors: &[Tensor]| -> Vec<Tensor> {
            tensors
                .iter()
                .map(|t| {
                    let mut t = Tensor::zeros(t.spec.clone());
                    match &mut t.data {
                        TensorData::F32(v) => v.fill(-7.5),
                        TensorData::U8(v) => v.fill(201),
                        TensorData::U32(v) => v.fill(u32::MAX),
                    }
                    t
                })
                .collect()
        };
        Buffers {
            observations: filled(&batch.observations),
            finals: filled(&batch.final_observations),
            state: filled(&batch.state),
        }
    }

    fn out(&mut self) -> ObservationsMut<'_> {
        ObservationsMut {
            observations: self
                .observations
                .iter_mut()
                .map(|t| t.data.as_mut())
                .collect(),
            final_observations: self.finals.iter_mut().map(|t| t.data.as_mut()).collect(),
            state: self
                .state
                .iter_mut()
                .map(|t| match &mut t.data {
                    TensorData::F32(v) => v.as_mut_slice(),
                    _ => panic!("state tensors are f32"),
                })
                .collect(),
        }
    }
}

/// Asserts the buffers hold what `batch` holds: every observation and state element, and
/// the final-observation rows of the envs that are done.
fn assert_same(buffers: &Buffers, batch: &Batch, step: usize) {
    for (mine, theirs) in buffers.observations.iter().zip(&batch.observations) {
        assert_eq!(
            mine.data, theirs.data,
            "step {step}: `{}`",
            theirs.spec.name
        );
    }
    for (mine, theirs) in buffers.state.iter().zip(&batch.state) {
        assert_eq!(
            mine.data, theirs.data,
            "step {step}: state `{}`",
            theirs.spec.name
        );
    }
    let n = batch.reward.len();
    for (mine, theirs) in buffers.finals.iter().zip(&batch.final_observations) {
        let per = theirs.spec.per_env() * theirs.spec.dtype.size();
        for i in (0..n).filter(|&i| batch.done(i)) {
            assert_eq!(
                &mine.as_bytes()[i * per..(i + 1) * per],
                &theirs.as_bytes()[i * per..(i + 1) * per],
                "step {step}: final `{}` of env {i}",
                theirs.spec.name
            );
        }
    }
}

fn config() -> EnvConfig {
    // The CRONA team hears, sees and reads; the state group too: every kind of row.
    let mut config = EnvConfig::new("studio", 5, TeamPreset::Crona.agents());
    config.seed = 9;
    config.state = true;
    config
}

/// The scalar outputs of two batches agree.
fn assert_same_scalars(mine: &Batch, theirs: &Batch, step: usize) {
    assert_eq!(mine.reward, theirs.reward, "step {step}: reward");
    assert_eq!(mine.terminated, theirs.terminated, "step {step}");
    assert_eq!(mine.truncated, theirs.truncated, "step {step}");
    assert_eq!(mine.collided, theirs.collided, "step {step}");
    assert_eq!(mine.episode_id, theirs.episode_id, "step {step}");
    assert_eq!(
        mine.instruction_text, theirs.instruction_text,
        "step {step}"
    );
    for i in (0..mine.reward.len()).filter(|&i| theirs.done(i)) {
        assert_eq!(
            mine.metrics[i], theirs.metrics[i],
            "step {step}: metrics of env {i}"
        );
        assert_eq!(mine.final_episode_id[i], theirs.final_episode_id[i]);
    }
}

#[test]
fn stepping_into_caller_buffers_equals_the_batch_and_paths_can_alternate() {
    let config = config();
    let mut reference = SimVecEnv::new(&config).unwrap();
    let mut env = SimVecEnv::new(&config).unwrap();
    let expected = reference.reset(None).unwrap().clone();
    let mut buffers = Buffers::like(&expected);
    let batch = env.reset_into(None, buffers.out()).unwrap();
    assert_same_scalars(batch, &expected, 0);
    assert_same(&buffers, &expected, 0);
    let mut policy = RandomPolicy::new(4);
    let mut actions = vec![0u8; config.num_envs * config.agents.len()];
    let mut episodes_ended = 0;
    for step in 1..=60 {
        policy.act(&mut actions);
        let expected = reference.step(&actions).unwrap();
        episodes_ended += (0..config.num_envs).filter(|&i| expected.done(i)).count();
        // Two steps into the caller's buffers, then one into the batch's own: its
        // instruction rows must catch up with the resets it did not see.
        if step % 3 == 0 {
            let batch = env.step(&actions).unwrap();
            assert_same_scalars(batch, expected, step);
            for (mine, theirs) in batch.observations.iter().zip(&expected.observations) {
                assert_eq!(
                    mine.data, theirs.data,
                    "step {step}: `{}`",
                    theirs.spec.name
                );
            }
            assert_eq!(batch.state, expected.state, "step {step}");
        } else {
            let batch = env.step_into(&actions, None, buffers.out()).unwrap();
            assert_same_scalars(batch, expected, step);
            assert_same(&buffers, expected, step);
        }
    }
    assert!(
        episodes_ended > 5,
        "random agents end episodes ({episodes_ended})"
    );
}

#[test]
fn buffers_that_do_not_fit_the_spec_are_a_typed_error() {
    let config = config();
    let mut env = SimVecEnv::new(&config).unwrap();
    let mut buffers = Buffers::like(&env.reset(None).unwrap().clone());
    let actions = vec![1u8; config.num_envs * config.agents.len()];
    let message = |e: EnvError| match e {
        EnvError::Buffers(m) => m,
        other => panic!("expected a buffers error, got {other}"),
    };

    let mut out = buffers.out();
    out.observations.pop();
    let m = message(env.step_into(&actions, None, out).unwrap_err());
    assert!(m.contains("observations") && m.contains("expected"), "{m}");

    let mut out = buffers.out();
    if let Some(TensorMut::F32(v)) = out.final_observations.first_mut() {
        let len = v.len();
        *v = &mut std::mem::take(v)[..len - 1];
    }
    let m = message(env.step_into(&actions, None, out).unwrap_err());
    assert!(m.contains("final_observations `"), "{m}");

    let mut bytes = vec![0u8; 4];
    let mut out = buffers.out();
    out.observations[0] = TensorMut::U8(&mut bytes);
    let m = message(env.step_into(&actions, None, out).unwrap_err());
    assert!(m.contains("u8") && m.contains("f32"), "{m}");

    // Refused before anything moved: the env steps on as its twin does.
    let mut twin = SimVecEnv::new(&config).unwrap();
    twin.reset(None).unwrap();
    let expected = twin.step(&actions).unwrap();
    let batch = env.step_into(&actions, None, buffers.out()).unwrap();
    assert_same_scalars(batch, expected, 1);
    assert_same(&buffers, expected, 1);

    let mut fresh = SimVecEnv::new(&config).unwrap();
    assert!(matches!(
        fresh.step_into(&actions, None, buffers.out()),
        Err(EnvError::NotReset)
    ));
}
